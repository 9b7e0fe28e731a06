"""`hpfcan plot` for a multi-robot Monte-Carlo study: SINR, sum rate, worst robot, coupling.

Per team method (``<planner>_<precoder>``): the SINR samples of every robot pooled (mean,
median, 10th percentile, DCZ share with a bootstrap interval over draws); per draw, the sum
over robots of their mean rate ``mean log2(1 + SINR)`` and the worst robot's mean rate (draws
where every robot reached its goal), each with a bootstrap interval of its mean. The price of
ignoring the others: ``coupled`` against ``aware`` paired per draw (same robots, same
precoder), the mean differences with intervals and the share of draws where coupled wins.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from hpfcan.study.report import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_STREAM,
    CONFIDENCE,
    PlotOutcome,
    ResultDir,
    bootstrap_share_interval,
    load_result_dir,
)

__all__ = [
    "is_team_result",
    "per_draw_rates",
    "price_of_ignoring",
    "run_team_plot",
    "team_statistics",
]


def _rng(result: ResultDir) -> np.random.Generator:
    seed = np.random.SeedSequence(result.seed, spawn_key=(BOOTSTRAP_STREAM,))
    return np.random.default_rng(seed)


def _mean_interval(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """Bootstrap interval of the mean (the share of ``values`` over counts of one)."""
    values = np.asarray(values, dtype=float)[:, None]
    low, high = bootstrap_share_interval(values, np.ones_like(values), rng)[0]
    return float(low), float(high)


def per_draw_rates(trajectories: pd.DataFrame) -> pd.DataFrame:
    """Per draw and method: sum rate and worst robot's rate (NaN unless every robot reached)."""
    grouped = trajectories.groupby(["trajectory_id", "method"], sort=False)
    frame = grouped.agg(
        sum_rate_bps_hz=("mean_rate_bps_hz", "sum"),
        worst_rate_bps_hz=("mean_rate_bps_hz", "min"),
        all_reached=("status", lambda s: bool((s == "reached").all())),
        last_arrival_s=("arrival_s", "max"),
    ).reset_index()
    for column in ("sum_rate_bps_hz", "worst_rate_bps_hz", "last_arrival_s"):
        frame.loc[~frame["all_reached"], column] = np.nan
    return frame


def team_statistics(result: ResultDir) -> pd.DataFrame:
    """One row per team method: pooled SINR, DCZ share, sum and worst-robot rate."""
    rng = _rng(result)
    samples, traj = result.samples, result.trajectories
    draws = per_draw_rates(traj)
    rows = []
    for method in dict.fromkeys(traj["method"]):
        mine = samples[samples["method"] == method]
        per_traj = mine.groupby("trajectory_id")["in_dcz"].agg(["sum", "size"])
        hits, counts = per_traj[["sum"]].to_numpy(float), per_traj[["size"]].to_numpy(float)
        low, high = bootstrap_share_interval(hits, counts, rng)[0]
        rates = draws[draws["method"] == method]
        statuses = traj.loc[traj["method"] == method, "status"]
        row = {
            "method": method,
            "draws": int(rates["trajectory_id"].nunique()),
            "reached_share": float(np.mean(statuses == "reached")),
            "mean_sinr_db": float(mine["snr_db"].mean()),
            "median_sinr_db": float(mine["snr_db"].median()),
            "p10_sinr_db": float(mine["snr_db"].quantile(0.1)),
            "dcz_share": float(hits.sum() / max(counts.sum(), 1)),
            "dcz_low": float(low),
            "dcz_high": float(high),
        }
        for column in ("sum_rate_bps_hz", "worst_rate_bps_hz"):
            values = rates[column].dropna().to_numpy()
            row[column] = float(values.mean()) if values.size else np.nan
            row[f"{column}_low"], row[f"{column}_high"] = _mean_interval(values, rng)
        rows.append(row)
    return pd.DataFrame(rows)


def price_of_ignoring(result: ResultDir, precoder: str = "zf") -> dict[str, float]:
    """Coupled minus aware, paired per draw: rates, DCZ share; share of draws coupled wins."""
    rng = _rng(result)
    draws = per_draw_rates(result.trajectories).set_index(["trajectory_id", "method"])
    aware = draws.xs(f"aware_{precoder}", level="method")
    coupled = draws.xs(f"coupled_{precoder}", level="method")
    both = aware.add_suffix("_aware").join(coupled.add_suffix("_coupled")).dropna()
    traj = result.trajectories
    dcz = traj.groupby(["trajectory_id", "method"])["dcz_fraction"].mean().unstack()
    out: dict[str, float] = {"paired_draws": float(len(both))}
    for column in ("sum_rate_bps_hz", "worst_rate_bps_hz"):
        gain = (both[f"{column}_coupled"] - both[f"{column}_aware"]).to_numpy()
        out[f"{column}_gain"] = float(gain.mean()) if gain.size else np.nan
        out[f"{column}_gain_low"], out[f"{column}_gain_high"] = _mean_interval(gain, rng)
        out[f"{column}_coupled_wins"] = float(np.mean(gain > 0)) if gain.size else np.nan
    change = (dcz[f"coupled_{precoder}"] - dcz[f"aware_{precoder}"]).dropna().to_numpy()
    out["dcz_change"] = float(change.mean()) if change.size else np.nan
    return out


def _table(stats: pd.DataFrame) -> pd.DataFrame:
    def pct(v):
        return "n/a" if not np.isfinite(v) else f"{100 * v:.1f} %"

    def num(v):
        return "n/a" if not np.isfinite(v) else f"{v:.2f}"

    return pd.DataFrame(
        {
            "method": stats["method"],
            "reached": stats["reached_share"].map(pct),
            "mean SINR [dB]": stats["mean_sinr_db"].map(num),
            "10th pct SINR [dB]": stats["p10_sinr_db"].map(num),
            "DCZ share": stats["dcz_share"].map(pct),
            "DCZ 95 %": [
                f"[{100 * a:.1f}, {100 * b:.1f}]"
                for a, b in zip(stats["dcz_low"], stats["dcz_high"], strict=True)
            ],
            "sum rate [b/s/Hz]": stats["sum_rate_bps_hz"].map(num),
            "worst robot [b/s/Hz]": stats["worst_rate_bps_hz"].map(num),
        }
    )


def _console_table(table: pd.DataFrame) -> str:
    """:func:`_table` for an 80-column terminal: units under the names."""
    from hpfcan.output.console import text_table

    names = {
        "method": ("method", ""),
        "reached": ("reached", ""),
        "mean SINR [dB]": ("mean SINR", "[dB]"),
        "10th pct SINR [dB]": ("10th pct", "SINR [dB]"),
        "DCZ share": ("DCZ", ""),
        "DCZ 95 %": ("DCZ 95 %", "interval"),
        "sum rate [b/s/Hz]": ("sum rate", "[b/s/Hz]"),
        "worst robot [b/s/Hz]": ("worst robot", "[b/s/Hz]"),
    }
    columns = [(key, *names[key], "{}") for key in table.columns]
    return text_table(table.to_dict("records"), columns)


def _price_lines(price: dict[str, float]) -> list[str]:
    return [
        f"- coupled vs aware (ZF), {price['paired_draws']:.0f} paired draws: sum rate "
        f"{price['sum_rate_bps_hz_gain']:+.3f} b/s/Hz [{price['sum_rate_bps_hz_gain_low']:+.3f}, "
        f"{price['sum_rate_bps_hz_gain_high']:+.3f}], coupled higher in "
        f"{100 * price['sum_rate_bps_hz_coupled_wins']:.0f} % of draws",
        f"- worst robot's rate {price['worst_rate_bps_hz_gain']:+.3f} b/s/Hz "
        f"[{price['worst_rate_bps_hz_gain_low']:+.3f}, "
        f"{price['worst_rate_bps_hz_gain_high']:+.3f}], "
        f"coupled higher in {100 * price['worst_rate_bps_hz_coupled_wins']:.0f} % of draws",
        f"- mean per-robot DCZ share {100 * price['dcz_change']:+.2f} percentage points",
    ]


def is_team_result(path: str | Path) -> bool:
    """True when `path` holds a multi-robot study (its manifest names the team)."""
    try:
        manifest = json.loads((Path(path) / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False  # load_result_dir explains what is wrong
    return isinstance(manifest, dict) and bool(manifest.get("team"))


def run_team_plot(path: str | Path, formats: Sequence[str] = ("pdf", "png")) -> PlotOutcome:
    """Figures (in `formats`) and DIR/report.md for a multi-robot study (verified first)."""
    from hpfcan.output.marker import add_to_seal, directory_lock

    with directory_lock(Path(path), "plot", remove=True):
        outcome = _team_plot(load_result_dir(path), formats)
        add_to_seal(path, [*outcome.figures, outcome.report_path])
    return outcome


def _team_plot(result: ResultDir, formats: Sequence[str]) -> PlotOutcome:
    from hpfcan.output.figures import save_figure
    from hpfcan.output.marker import add_to_seal
    from hpfcan.output.team_figures import team_rate_figure, team_sinr_figure

    stats = team_statistics(result)
    samples = result.samples
    by_method = {
        m: samples.loc[samples["method"] == m, "snr_db"].to_numpy() for m in stats["method"]
    }
    shares = dict(zip(stats["method"], stats["dcz_share"], strict=True))
    robots = result.manifest["team"]
    n_draws = int(result.trajectories["trajectory_id"].nunique())
    what = f"{len(robots)} robots, {n_draws} random draws"
    title = f"{result.manifest['scenario']}: SINR along the joint trajectories, {what}"
    figures: list[Path] = []
    if formats:
        fig = team_sinr_figure(by_method, result.threshold_db, shares, title)
        figures += save_figure(fig, result.root / "figures" / "sinr_distribution", formats)
        rates_title = f"{result.manifest['scenario']}: rates, {what}"
        rates = team_rate_figure(per_draw_rates(result.trajectories), rates_title)
        figures += save_figure(rates, result.root / "figures" / "team_rates", formats)
    price = price_of_ignoring(result)
    table = _table(stats)
    header = "| " + " | ".join(table.columns) + " |"
    rule = "|" + "|".join("---" for _ in table.columns) + "|"
    body = ["| " + " | ".join(map(str, row)) + " |" for row in table.itertuples(index=False)]
    m = result.manifest
    text = [
        f"# {m['scenario']}: {what}",
        "",
        f"- robots {', '.join(robots)}; seed {m['seed']}, config sha256 "
        f"`{m['config_sha256'][:12]}`, hpfcan {m['versions']['hpfcan']}",
        f"- SINR samples of every robot over its own journey, pooled; DCZ: SINR <= "
        f"{result.threshold_db:g} dB; intervals: {100 * CONFIDENCE:.0f} % percentile bootstrap "
        f"over draws ({BOOTSTRAP_RESAMPLES} resamples); rates over draws where every robot "
        "reached its goal",
        "",
        header,
        rule,
        *body,
        "",
        "## The price of ignoring the others",
        "",
        *_price_lines(price),
        "",
        "## Figures",
        "",
        *[f"- `{p.relative_to(result.root)}`" for p in figures],
        "",
    ]
    report_path = result.root / "report.md"
    tmp = report_path.with_name(".report.md.tmp")
    tmp.write_text("\n".join(text), encoding="utf-8")
    tmp.replace(report_path)
    add_to_seal(result.root, [*figures, report_path])  # hpfcan wrote them: --overwrite may go
    shown = _console_table(table)
    paired = pd.DataFrame([price])
    return PlotOutcome(stats, paired, figures, Path(report_path), shown, _price_lines(price))
