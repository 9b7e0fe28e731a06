"""Statistics of a finished result directory and the `hpfcan plot DIR` job.

Reads a `hpfcan montecarlo` or a `hpfcan solve` directory (told apart by ``manifest.json``,
which both write last) and computes, per method, over every SNR sample of every path that
reached the goal (samples are equally spaced in arc length, so pooling them weights each path
by its length, as the paper's Fig. 5 does; a path that did not arrive is a failure, counted in
``paths_by_status`` and never pooled):

- ``mean_snr_db``, ``median_snr_db``, ``p10_snr_db``: mean, median and 10th percentile [dB],
- ``dcz_share``: share of samples with SNR <= the DCZ threshold (the paper's "share of the
  instantaneous SNR in a DCZ"), with a 95 % percentile-bootstrap interval
  (``dcz_low``, ``dcz_high``) that resamples whole trajectories (samples of one path are
  correlated, trajectories are independent); all methods share the resamples (a paired
  bootstrap), drawn from ``SeedSequence(seed, spawn_key=(BOOTSTRAP_STREAM,))``,
- ``mean_path_dcz``: the mean over trajectories of each path's own DCZ fraction,
- ``reached_share``: share of trajectories whose path reached the goal, and
  ``paths_by_status``: the count of paths by status (e.g. ``998 reached, 2 stagnated``),
- ``mean_length_m``: mean length of the paths that reached the goal [m].

Outputs: ``DIR/figures/snr_distribution.{pdf,png}`` (PDF and CDF of the SNR per method with
the DCZ threshold, the paper's Fig. 5) and ``DIR/report.md`` (the table and the comparison
with the DCZ shares the paper reports).
"""

from __future__ import annotations

import json
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan.errors import ResultsError

__all__ = [
    "PAPER_DCZ_SHARE",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_STREAM",
    "CONFIDENCE",
    "ResultDir",
    "load_result_dir",
    "bootstrap_share_interval",
    "method_statistics",
    "pooled_from_trajectories",
    "paper_comparison",
    "format_table",
    "report_markdown",
    "run_plot",
]

#: DCZ shares of the instantaneous SNR stated in the paper (sec. VI, discussion of Fig. 5:
#: "nearly 30 %" blind, "nearly 12 %" aware, "9 %" aware with ZF beamforming).
PAPER_DCZ_SHARE = {"blind": 0.30, "aware": 0.12, "aware_zf": 0.09}
#: Bootstrap resamples: the Monte-Carlo error of a 95 % percentile bound is then about
#: 0.1 of the interval's half width, well below the digits reported.
BOOTSTRAP_RESAMPLES = 2000
#: Spawn key of the bootstrap draws under the scenario seed (the pair draws use 1).
BOOTSTRAP_STREAM = 2
CONFIDENCE = 0.95
_BLOCK = 250  # resamples per vectorised block (bounds memory at 250 x trajectories)

STAT_COLUMNS = {
    "method": "method",
    "trajectories": "trajectories",
    "reached_share": "reached",
    "paths_by_status": "paths by status",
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
        Lower and upper bounds per method; NaN with fewer than two trajectories.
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
    return np.nanpercentile(shares, [tail, 100.0 - tail], axis=0).T


def pooled_from_trajectories(trajectories: pd.DataFrame) -> pd.Series:
    """Pooled DCZ share per method from the per-path table: sum(f_i n_i) / sum(n_i)."""
    weighted = trajectories["dcz_fraction"].fillna(0) * trajectories["n_samples"]
    grouped = weighted.groupby(trajectories["method"], sort=False).sum()
    return grouped / trajectories.groupby("method", sort=False)["n_samples"].sum()


def method_statistics(result: ResultDir) -> pd.DataFrame:
    """One row per method: the statistics listed in the module docstring."""
    traj = result.trajectories
    samples = result.samples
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
        reached = paths["status"] == "reached"
        rows.append(
            {
                "method": method,
                "trajectories": len(paths),
                "reached_share": float(reached.mean()),
                "paths_by_status": ", ".join(
                    f"{n} {status}" for status, n in paths["status"].value_counts().items()
                ),
                "mean_snr_db": float(np.mean(snr)) if snr.size else np.nan,
                "median_snr_db": float(np.median(snr)) if snr.size else np.nan,
                "p10_snr_db": float(np.percentile(snr, 10)) if snr.size else np.nan,
                "dcz_share": float(hits[:, column].sum() / max(counts[:, column].sum(), 1)),
                "dcz_low": intervals[column, 0],
                "dcz_high": intervals[column, 1],
                "mean_path_dcz": float(paths.loc[reached, "dcz_fraction"].mean()),
                "mean_length_m": float(paths.loc[reached, "length_m"].mean()),
                "samples": int(snr.size),
            }
        )
    return pd.DataFrame(rows)


def paper_comparison(stats: pd.DataFrame) -> pd.DataFrame:
    """This run's DCZ shares next to the paper's, for the methods the paper reports."""
    rows = []
    for _, row in stats.iterrows():
        if row["method"] in PAPER_DCZ_SHARE:
            paper = PAPER_DCZ_SHARE[row["method"]]
            rows.append(
                {
                    "method": row["method"],
                    "paper_dcz_share": paper,
                    "dcz_share": row["dcz_share"],
                    "dcz_low": row["dcz_low"],
                    "dcz_high": row["dcz_high"],
                    "difference_pp": 100 * (row["dcz_share"] - paper),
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


def format_table(stats: pd.DataFrame) -> str:
    """The per-method table as aligned text for the terminal."""
    return _display(stats).to_string(index=False)


def _markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _comparison_lines(comparison: pd.DataFrame) -> list[str]:
    lines = []
    for _, row in comparison.iterrows():
        interval = _interval(row["dcz_low"], row["dcz_high"])
        lines.append(
            f"- {row['method']}: paper about {100 * row['paper_dcz_share']:.0f} %, this run "
            f"{_pct(row['dcz_share'])} (95 % interval {interval}), "
            f"difference {row['difference_pp']:+.1f} percentage points"
        )
    return lines


def report_markdown(result: ResultDir, stats: pd.DataFrame, figures: list[Path]) -> str:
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
        "- statistics pool every sample of every path that reached the goal (equally spaced in "
        "arc length; the paths by status are counted beside them); the "
        f"interval is a {100 * CONFIDENCE:.0f} % percentile bootstrap over trajectories "
        f"({BOOTSTRAP_RESAMPLES} resamples, seeded from the scenario seed); mean length over "
        "the paths that reached the goal",
        "",
        _markdown_table(_display(stats)),
        "",
        "## Comparison with the paper",
        "",
        "DCZ shares of the instantaneous SNR reported by Afzal & Masoud (discussion of Fig. 5, "
        "4000 random trajectories in their cluttered room) and measured here:",
        "",
        *_comparison_lines(paper_comparison(stats)),
        "",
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
    figures: list[Path]
    report_path: Path
    table: str
    comparison: list[str]


def run_plot(path: str | Path) -> PlotOutcome:
    """Figures into DIR/figures/, the report into DIR/report.md; return the table."""
    from hpfcan.output.figures import save_figure, snr_distribution_figure
    from hpfcan.output.marker import add_to_seal, directory_lock

    root = Path(path)
    with directory_lock(root, "plot", remove=True) if root.is_dir() else nullcontext():
        outcome = _plot(path, save_figure, snr_distribution_figure)
        add_to_seal(path, [*outcome.figures, outcome.report_path])
    return outcome


def _plot(path, save_figure, snr_distribution_figure) -> PlotOutcome:
    result = load_result_dir(path)
    stats = method_statistics(result)
    by_method = {
        method: result.samples.loc[result.samples["method"] == method, "snr_db"].to_numpy()
        for method in stats["method"]
    }
    shares = dict(zip(stats["method"], stats["dcz_share"], strict=True))
    n_traj = result.trajectories["trajectory_id"].nunique()
    what = f"{n_traj} random start/goal pairs" if result.kind == "montecarlo" else "one pair"
    title = f"{result.manifest['scenario']}: SNR along the paths, {what}"
    fig = snr_distribution_figure(by_method, result.threshold_db, shares, title)
    figures = save_figure(fig, result.root / "figures" / "snr_distribution")
    report_path = result.root / "report.md"
    tmp = report_path.with_name(".report.md.tmp")
    tmp.write_text(report_markdown(result, stats, figures), encoding="utf-8")
    tmp.replace(report_path)
    return PlotOutcome(
        stats, figures, report_path, format_table(stats), _comparison_lines(paper_comparison(stats))
    )
