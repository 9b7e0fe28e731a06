"""Statistics of a finished result directory and the `hpfcan plot DIR` job.

Reads a `hpfcan montecarlo` or a `hpfcan solve` directory (told apart by ``manifest.json``,
which both write last). Only paths that **reached** the goal are results: a path with any
other status (``stagnated``, ``max_steps``, ``blocked``, ``solver_error``, ...) is counted by
status beside the statistics and never pooled, and non-finite SNR samples are ignored.

Pooled, per method, over every SNR sample of every reached path (samples are equally spaced
in arc length, so pooling weights each path by its length, as the paper's Fig. 5 does):

- ``mean_snr_db``, ``median_snr_db``, ``p10_snr_db``: mean, median and 10th percentile [dB],
- ``dcz_share``: share of samples with SNR <= the DCZ threshold (the paper's "share of the
  instantaneous SNR in a DCZ"), with a 95 % percentile-bootstrap interval
  (``dcz_low``, ``dcz_high``) that resamples whole trajectories (samples of one path are
  correlated, trajectories are independent); all methods share the resamples (a paired
  bootstrap), drawn from ``SeedSequence(seed, spawn_key=(BOOTSTRAP_STREAM,))``,
- ``mean_path_dcz``: the mean over reached paths of each path's own DCZ fraction,
- ``trajectories``, ``reached``, ``reached_share`` and ``status_counts``
  (``"reached 38, stagnated 2"``),
- ``mean_length_m``: mean length of the reached paths [m].

Paired, per trajectory (:mod:`hpfcan.study.paired`): for each method against its blind
baseline, the share of pairs where it is better (DCZ fraction, mean SNR, Upsilon) with
bootstrap intervals, the length-ratio distribution and its tail, and the worst pairs by id,
with the command that re-solves them.

Outputs: ``DIR/figures/snr_distribution.*`` (PDF and CDF of the SNR per method with the DCZ
threshold, the paper's Fig. 5), ``DIR/figures/paired.*`` (per-pair DCZ fractions and the
length ratios; Monte-Carlo runs) and ``DIR/report.md``. The report compares the methods of
this run with each other only: the paper's own numbers belong to the paper's study
(``experiments/fig5-montecarlo``), not to a user's room.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan.errors import ResultsError
from hpfcan.study.paired import (
    REACHED,
    comparisons,
    paired_statistics,
    paired_table,
    status_counts,
    worst_pairs,
)
from hpfcan.study.paired import (
    RESAMPLES as PAIRED_RESAMPLES,
)

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_STREAM",
    "CONFIDENCE",
    "ResultDir",
    "load_result_dir",
    "bootstrap_share_interval",
    "method_statistics",
    "pooled_from_trajectories",
    "format_table",
    "paired_lines",
    "resolve_command",
    "report_markdown",
    "run_plot",
]

#: Bootstrap resamples: the Monte-Carlo error of a 95 % percentile bound is then about
#: 0.1 of the interval's half width, well below the digits reported.
BOOTSTRAP_RESAMPLES = 2000
#: Spawn key of the bootstrap draws under the scenario seed (the pair draws use 1).
BOOTSTRAP_STREAM = 2
CONFIDENCE = 0.95
_BLOCK = 250  # resamples per vectorised block (bounds memory at 250 x trajectories)

#: Worst pairs listed per comparison and ranking.
WORST_PAIRS = 5

STAT_COLUMNS = {
    "method": "method",
    "status_counts": "paths by status",
    "mean_snr_db": "mean SNR [dB]",
    "median_snr_db": "median SNR [dB]",
    "p10_snr_db": "10th pct SNR [dB]",
    "dcz_share": "DCZ share",
    "dcz_interval": "95 % interval",
    "mean_path_dcz": "mean per-path DCZ",
    "mean_length_m": "mean length [m]",
}


@dataclass(frozen=True, eq=False)
class ResultDir:
    """The parts of a result directory the report needs."""

    root: Path
    kind: str
    manifest: dict[str, Any]
    trajectories: pd.DataFrame
    samples: pd.DataFrame

    @property
    def threshold_db(self) -> float:
        """DCZ threshold of the scenario [dB]."""
        return float(self.manifest["config"]["planner"]["dcz_threshold_db"])

    @property
    def seed(self) -> int:
        """Scenario seed."""
        return int(self.manifest["seed"])


def load_result_dir(path: str | Path) -> ResultDir:
    """Read a finished `solve` or `montecarlo` directory."""
    root = Path(path)
    manifest_path = root / "manifest.json"
    if not root.is_dir():
        raise ResultsError(
            f"{root}: no such directory; pass the --out of a solve or montecarlo run"
        )
    if not manifest_path.is_file():
        hint = (
            " (a Monte-Carlo run that was interrupted: finish it with `hpfcan montecarlo ... "
            "--resume`)"
            if (root / "chunks").is_dir()
            else ""
        )
        raise ResultsError(
            f"{root}: has no manifest.json, so it is not a finished hpfcan solve or montecarlo "
            f"output{hint}"
        )
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        kind = manifest["job"]
    except (OSError, ValueError, KeyError) as err:
        raise ResultsError(f"{manifest_path}: not an hpfcan manifest ({err})") from None
    table_name = {"montecarlo": "trajectories.parquet", "solve": "summary.parquet"}.get(kind)
    if table_name is None:
        raise ResultsError(
            f"{root}: `hpfcan plot` reads solve and montecarlo outputs, not {kind!r}"
        )
    _check_seal(root, kind)
    try:
        trajectories = pd.read_parquet(root / table_name)
        samples = pd.read_parquet(
            root / "samples.parquet",
            columns=[
                c
                for c in ("trajectory_id", "method", "snr_db", "in_dcz")
                if kind == "montecarlo" or c != "trajectory_id"
            ],
        )
    except (OSError, ValueError) as err:
        raise ResultsError(f"{root}: cannot read its tables ({err})") from None
    if kind == "solve":
        trajectories = trajectories.assign(trajectory_id=0)
        samples = samples.assign(trajectory_id=0)
    # samples of the paths that reached the goal only (older outputs kept those of failures)
    arrived = trajectories.loc[trajectories["status"] == "reached", ["trajectory_id", "method"]]
    samples = samples.merge(arrived, on=["trajectory_id", "method"])
    return ResultDir(root, kind, manifest, trajectories, samples)


def _check_seal(root: Path, kind: str) -> None:
    """Refuse a result directory whose files do not verify against the seal of its marker."""
    from hpfcan.output.marker import verify_seal

    problems = verify_seal(root, strict_folders=("samples.parquet",) * (kind == "montecarlo"))
    if problems:
        redo = (
            f"recompute it with `hpfcan montecarlo CONFIG --out {root} --resume`"
            if kind == "montecarlo"
            else "write it again with `hpfcan solve CONFIG --out DIR --overwrite`"
        )
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ResultsError(f"{problems[0]}{more}; the results do not verify, so {redo}")


def bootstrap_share_interval(
    hits: np.ndarray,
    counts: np.ndarray,
    rng: np.random.Generator,
    resamples: int = BOOTSTRAP_RESAMPLES,
    confidence: float = CONFIDENCE,
) -> np.ndarray:
    """Percentile-bootstrap interval of the pooled share ``sum(hits) / sum(counts)``.

    Parameters
    ----------
    hits, counts : (T, M) ndarray
        Per trajectory (rows, resampled with replacement) and method (columns): samples in
        the DCZ and samples in total.

    Returns
    -------
    (M, 2) ndarray
        Lower and upper bounds per method; NaN with fewer than two trajectories or for a
        method without samples.
    """
    hits = np.asarray(hits, dtype=float)
    counts = np.asarray(counts, dtype=float)
    n_traj, n_methods = counts.shape
    if n_traj < 2:
        return np.full((n_methods, 2), np.nan)
    shares = np.empty((resamples, n_methods))
    for first in range(0, resamples, _BLOCK):
        size = min(_BLOCK, resamples - first)
        index = rng.integers(n_traj, size=(size, n_traj))
        with np.errstate(invalid="ignore"):
            shares[first : first + size] = hits[index].sum(axis=1) / counts[index].sum(axis=1)
    tail = 50.0 * (1.0 - confidence)
    bounds = np.full((n_methods, 2), np.nan)
    counted = counts.sum(axis=0) > 0  # a method without any sample has no interval
    if counted.any():
        bounds[counted] = np.nanpercentile(shares[:, counted], [tail, 100.0 - tail], axis=0).T
    return bounds


def _is_reached(trajectories: pd.DataFrame) -> pd.Series:
    """Rows of a per-path table that are results: status reached and a finite DCZ fraction."""
    finite = np.isfinite(trajectories["dcz_fraction"].to_numpy(dtype=float))
    return (trajectories["status"] == REACHED) & finite


def pooled_from_trajectories(trajectories: pd.DataFrame) -> pd.Series:
    """Pooled DCZ share per method over the reached paths: sum(f_i n_i) / sum(n_i).

    Every method of the table is in the index; one without a reached path has NaN.
    """
    methods = list(dict.fromkeys(trajectories["method"]))
    rows = trajectories[_is_reached(trajectories)]
    weighted = (rows["dcz_fraction"] * rows["n_samples"]).groupby(rows["method"]).sum()
    counts = rows.groupby("method")["n_samples"].sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        return (weighted / counts.where(counts > 0)).reindex(methods)


def _reached_samples(result: ResultDir) -> pd.DataFrame:
    """The SNR samples of reached paths with a finite SNR."""
    keys = result.trajectories.loc[
        result.trajectories["status"] == REACHED, ["trajectory_id", "method"]
    ].drop_duplicates()
    samples = result.samples.merge(keys, on=["trajectory_id", "method"], how="inner")
    return samples[np.isfinite(samples["snr_db"].to_numpy(dtype=float))]


def method_statistics(result: ResultDir) -> pd.DataFrame:
    """One row per method: the statistics listed in the module docstring."""
    samples = _reached_samples(result)
    traj = result.trajectories
    methods = list(dict.fromkeys(traj["method"]))
    ids = np.sort(traj["trajectory_id"].unique())
    grouped = samples.groupby(["trajectory_id", "method"], sort=False)["in_dcz"]
    per_traj = grouped.agg(["sum", "size"])
    full = pd.MultiIndex.from_product([ids, methods], names=["trajectory_id", "method"])
    per_traj = per_traj.reindex(full, fill_value=0)
    hits = per_traj["sum"].to_numpy().reshape(len(ids), len(methods))
    counts = per_traj["size"].to_numpy().reshape(len(ids), len(methods))
    rng = np.random.default_rng(np.random.SeedSequence(result.seed, spawn_key=(BOOTSTRAP_STREAM,)))
    intervals = bootstrap_share_interval(hits, counts, rng)
    rows = []
    for column, method in enumerate(methods):
        snr = samples.loc[samples["method"] == method, "snr_db"].to_numpy()
        paths = traj[traj["method"] == method]
        reached = _is_reached(paths)
        total = counts[:, column].sum()
        rows.append(
            {
                "method": method,
                "trajectories": len(paths),
                "reached": int(reached.sum()),
                "reached_share": float(reached.mean()) if len(paths) else np.nan,
                "status_counts": status_counts(paths["status"]),
                "mean_snr_db": float(np.mean(snr)) if snr.size else np.nan,
                "median_snr_db": float(np.median(snr)) if snr.size else np.nan,
                "p10_snr_db": float(np.percentile(snr, 10)) if snr.size else np.nan,
                "dcz_share": float(hits[:, column].sum() / total) if total else np.nan,
                "dcz_low": intervals[column, 0],
                "dcz_high": intervals[column, 1],
                "mean_path_dcz": float(paths.loc[reached, "dcz_fraction"].mean()),
                "mean_length_m": float(paths.loc[reached, "length_m"].mean()),
                "samples": int(snr.size),
            }
        )
    return pd.DataFrame(rows)


def _pct(value: float) -> str:
    return "n/a" if not np.isfinite(value) else f"{100 * value:.1f} %"


def _interval(low: float, high: float) -> str:
    if not (np.isfinite(low) and np.isfinite(high)):
        return "n/a (one trajectory)"
    return f"[{100 * low:.1f}, {100 * high:.1f}] %"


def _display(stats: pd.DataFrame) -> pd.DataFrame:
    shown = stats.assign(
        reached_share=stats["reached_share"].map(_pct),
        dcz_share=stats["dcz_share"].map(_pct),
        dcz_interval=[
            _interval(lo, hi) for lo, hi in zip(stats["dcz_low"], stats["dcz_high"], strict=True)
        ],
        mean_path_dcz=stats["mean_path_dcz"].map(_pct),
    )
    for column in ("mean_snr_db", "median_snr_db", "p10_snr_db", "mean_length_m"):
        shown[column] = stats[column].map(lambda v: "n/a" if not np.isfinite(v) else f"{v:.2f}")
    return shown[list(STAT_COLUMNS)].rename(columns=STAT_COLUMNS)


#: Console columns of :func:`format_table` (report.md has every column of STAT_COLUMNS).
CONSOLE_COLUMNS = (
    ("method", "method", "", "{}"),
    ("reached_of", "reached", "", "{}"),
    ("mean_snr_db", "mean SNR", "[dB]", "{:.2f}"),
    ("p10_snr_db", "10th pct", "SNR [dB]", "{:.2f}"),
    ("dcz_percent", "DCZ", "[%]", "{:.1f}"),
    ("dcz_interval", "95 % interval", "[%]", "{}"),
    ("mean_length_m", "mean length", "[m]", "{:.2f}"),
)


def format_table(stats: pd.DataFrame) -> str:
    """The per-method table as aligned text for an 80-column terminal (DCZ share in %)."""
    from hpfcan.output.console import text_table

    rows = [
        {
            **row,
            "reached_of": f"{row['reached']}/{row['trajectories']}",
            "dcz_percent": 100 * row["dcz_share"],
            "dcz_interval": _interval(row["dcz_low"], row["dcz_high"]).removesuffix(" %"),
        }
        for row in stats.to_dict("records")
    ]
    return text_table(rows, CONSOLE_COLUMNS)


def _markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _ratio(value: float) -> str:
    return "n/a" if not np.isfinite(value) else f"{value:.2f}"


def _share_with_interval(row: pd.Series, name: str) -> str:
    low, high = row[f"{name}_low"], row[f"{name}_high"]
    if not (np.isfinite(low) and np.isfinite(high)):
        return _pct(row[name])
    return f"{_pct(row[name])} [{100 * low:.1f}, {100 * high:.1f}]"


def resolve_command(result: ResultDir, trajectory_id: int) -> str:
    """The command that re-solves pair `trajectory_id` of a Monte-Carlo run with every figure."""
    scenario = result.manifest["scenario"]
    return (
        f"hpfcan solve {result.root / 'config.yaml'} --trajectory {trajectory_id} "
        f"--out results/{scenario}-pair-{trajectory_id}"
    )


def paired_lines(result: ResultDir, paired: pd.DataFrame) -> list[str]:
    """One terminal line per comparison, and where a Monte-Carlo run's worst pairs are."""
    lines = []
    for _, row in paired.iterrows():
        lines.append(
            f"{row['method']} vs {row['baseline']}: {row['compared']} of {row['pairs']} pairs "
            f"compared (both reached); lower DCZ fraction in "
            f"{_share_with_interval(row, 'better_dcz')} of them (equal "
            f"{_pct(row['tied_dcz'])}, higher {_pct(row['worse_dcz'])}), higher mean SNR in "
            f"{_share_with_interval(row, 'better_snr')}, lower Upsilon in "
            f"{_share_with_interval(row, 'better_upsilon')}; length ratio median "
            f"{_ratio(row['length_ratio_median'])}, p90 {_ratio(row['length_ratio_p90'])}, "
            f"p99 {_ratio(row['length_ratio_p99'])}, max {_ratio(row['length_ratio_max'])}"
            + (
                f" (pair {row['length_ratio_argmax']})"
                if result.kind == "montecarlo" and row["length_ratio_argmax"] >= 0
                else ""
            )
        )
    if result.kind == "montecarlo" and len(paired) and paired["compared"].iloc[0]:
        first = paired.iloc[0]
        lines.append(
            f"worst pairs ({first['method']} vs {first['baseline']}) are listed in report.md; "
            f"re-solve one with: {resolve_command(result, int(first['length_ratio_argmax']))}"
        )
    return lines


def _paired_table(paired: pd.DataFrame) -> pd.DataFrame:
    """The paired statistics as display strings for report.md."""
    return pd.DataFrame(
        {
            "method vs baseline": paired["method"] + " vs " + paired["baseline"],
            "pairs compared": paired["compared"].astype(str) + " of " + paired["pairs"].astype(str),
            "not compared (method / baseline)": paired["not_compared"].replace("", "none"),
            "lower DCZ fraction": [
                _share_with_interval(r, "better_dcz") for _, r in paired.iterrows()
            ],
            "equal": paired["tied_dcz"].map(_pct),
            "higher": paired["worse_dcz"].map(_pct),
            "higher mean SNR": [
                _share_with_interval(r, "better_snr") for _, r in paired.iterrows()
            ],
            "lower Upsilon": [
                _share_with_interval(r, "better_upsilon") for _, r in paired.iterrows()
            ],
            "length ratio median": paired["length_ratio_median"].map(_ratio),
            "p90": paired["length_ratio_p90"].map(_ratio),
            "p99": paired["length_ratio_p99"].map(_ratio),
            "max": paired["length_ratio_max"].map(_ratio),
        }
    )


def _worst_table(table: pd.DataFrame, method: str, baseline: str) -> pd.DataFrame:
    def point(x, y):
        return [f"({a:.2f}, {b:.2f})" for a, b in zip(x, y, strict=True)]

    shown = {"pair": table["trajectory_id"].astype(str)}
    if "start_x_m" in table:
        shown["start [m]"] = point(table["start_x_m"], table["start_y_m"])
        shown["goal [m]"] = point(table["goal_x_m"], table["goal_y_m"])
    shown.update(
        {
            "length ratio": table["length_ratio"].map(_ratio),
            f"length {method} / {baseline} [m]": [
                f"{a:.2f} / {b:.2f}"
                for a, b in zip(table["length_m_m"], table["length_m_b"], strict=True)
            ],
            f"DCZ {method} / {baseline}": [
                f"{_pct(a)} / {_pct(b)}"
                for a, b in zip(table["dcz_fraction_m"], table["dcz_fraction_b"], strict=True)
            ],
            f"Upsilon {method} / {baseline}": [
                f"{a:.4g} / {b:.4g}"
                for a, b in zip(table["upsilon_m"], table["upsilon_b"], strict=True)
            ],
        }
    )
    return pd.DataFrame(shown)


def _paired_section(result: ResultDir, paired: pd.DataFrame) -> list[str]:
    if paired.empty:
        return []
    lines = [
        "## Pair by pair",
        "",
        "Every trajectory id is one start/goal pair planned by every method; a method is "
        "compared with its blind baseline (reference antenna or ZF) on the pairs where both "
        "paths reached the goal. Shares of those pairs, with "
        f"{100 * CONFIDENCE:.0f} % percentile-bootstrap intervals over the pairs "
        f"({PAIRED_RESAMPLES} resamples, seeded from the scenario seed); length ratio = "
        "method path / baseline path.",
        "",
        _markdown_table(_paired_table(paired)),
        "",
    ]
    if result.kind != "montecarlo":
        return lines
    for _, row in paired.iterrows():
        method, baseline = row["method"], row["baseline"]
        worst = worst_pairs(result.trajectories, method, baseline, WORST_PAIRS)
        lines += [f"### Worst pairs of {method} against {baseline}", ""]
        for ranking, what in (
            ("length_ratio", "longest detours (length ratio)"),
            ("dcz_excess", "largest DCZ excess (method DCZ fraction above the baseline's)"),
        ):
            table = worst[ranking]
            lines += [f"{what}:", ""]
            lines += (
                [_markdown_table(_worst_table(table, method, baseline)), ""]
                if len(table)
                else ["none", ""]
            )
    if paired["compared"].any():
        example = int(paired.iloc[0]["length_ratio_argmax"])
        lines += [
            "Re-solve a pair (every figure of `hpfcan solve`, the same start and goal as in "
            "this run):",
            "",
            f"    {resolve_command(result, example)}",
            "",
        ]
    return lines


def report_markdown(
    result: ResultDir, stats: pd.DataFrame, figures: list[Path], paired: pd.DataFrame
) -> str:
    """The text of ``report.md``."""
    m = result.manifest
    n_traj = int(result.trajectories["trajectory_id"].nunique())
    lines = [
        f"# {m['scenario']}: SNR along the paths ({result.kind})",
        "",
        f"- scenario `{m['scenario']}`, seed {m['seed']}, "
        f"config sha256 `{m['config_sha256'][:12]}`, hpfcan {m['versions']['hpfcan']}",
        f"- {n_traj} trajector{'y' if n_traj == 1 else 'ies'}, "
        f"{len(result.samples):,} SNR samples in total, DCZ threshold "
        f"{result.threshold_db:g} dB (a sample is in the DCZ when SNR <= threshold)",
        "- only paths that reached the goal are results: the SNR statistics pool every sample "
        "of every reached path (equally spaced in arc length, so longer paths weigh more), "
        "the other paths are counted by status; the interval is a "
        f"{100 * CONFIDENCE:.0f} % percentile bootstrap over trajectories "
        f"({BOOTSTRAP_RESAMPLES} resamples, seeded from the scenario seed)",
        "",
        _markdown_table(_display(stats)),
        "",
        *_paired_section(result, paired),
        "## Figures",
        "",
        *[f"- `{p.relative_to(result.root)}`" for p in figures],
        "",
    ]
    return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class PlotOutcome:
    """What `run_plot` wrote."""

    stats: pd.DataFrame
    paired: pd.DataFrame
    figures: list[Path]
    report_path: Path
    table: str
    paired_lines: list[str]


def run_plot(path: str | Path, formats: Sequence[str] = ("pdf", "png")) -> PlotOutcome:
    """Figures into DIR/figures/ (in `formats`, none if empty), the report into DIR/report.md.

    The directory is verified against its seal first and locked while the plot writes; the
    new files are added to the seal.
    """
    from hpfcan.output.marker import add_to_seal, directory_lock

    root = Path(path)
    with directory_lock(root, "plot", remove=True) if root.is_dir() else nullcontext():
        outcome = _plot(path, formats)
        add_to_seal(path, [*outcome.figures, outcome.report_path])
    return outcome


def _plot(path: str | Path, formats: Sequence[str]) -> PlotOutcome:
    result = load_result_dir(path)
    stats = method_statistics(result)
    paired = paired_statistics(result.trajectories, result.seed)
    figures: list[Path] = []
    if formats:
        figures = _plot_figures(result, stats, formats)
    report_path = result.root / "report.md"
    tmp = report_path.with_name(".report.md.tmp")
    tmp.write_text(report_markdown(result, stats, figures, paired), encoding="utf-8")
    tmp.replace(report_path)
    return PlotOutcome(
        stats, paired, figures, report_path, format_table(stats), paired_lines(result, paired)
    )


def _plot_figures(result: ResultDir, stats: pd.DataFrame, formats: Sequence[str]) -> list[Path]:
    from hpfcan.output.figures import paired_figure, save_figure, snr_distribution_figure

    samples = _reached_samples(result)
    by_method = {
        method: samples.loc[samples["method"] == method, "snr_db"].to_numpy()
        for method in stats["method"]
    }
    shares = dict(zip(stats["method"], stats["dcz_share"], strict=True))
    n_traj = result.trajectories["trajectory_id"].nunique()
    what = f"{n_traj} random start/goal pairs" if result.kind == "montecarlo" else "one pair"
    scenario = result.manifest["scenario"]
    title = f"{scenario}: SNR along the reached paths, {what}"
    fig = snr_distribution_figure(by_method, result.threshold_db, shares, title)
    figures = save_figure(fig, result.root / "figures" / "snr_distribution", formats)
    methods = list(dict.fromkeys(result.trajectories["method"]))
    pairs = comparisons(methods)
    if result.kind == "montecarlo" and pairs:
        tables = {pair: paired_table(result.trajectories, *pair) for pair in pairs}
        fig = paired_figure(tables, f"{scenario}: {what}, pair by pair (both paths reached)")
        figures += save_figure(fig, result.root / "figures" / "paired", formats)
    return figures
