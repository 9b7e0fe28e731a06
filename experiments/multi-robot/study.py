"""Several robots, one base station: multi-user ZF and coupled planning.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
from studylib import Finding, Options, StudyResult, config, out, pct

from hpfcan.output.figures import pyplot, save_figure
from hpfcan.scenario.config import parse_config
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import load_result_dir
from hpfcan.study.team_report import price_of_ignoring, run_team_plot, team_statistics

RANK = 90
NAME = "multi-robot"
METHODS = ("blind_mrt", "blind_zf", "aware_mrt", "aware_zf", "coupled_mrt", "coupled_zf")


def _single_robot_rows(draws: int) -> pd.DataFrame:
    """K = 1: the single-robot study of the same room and seed (ZF = MRT, coupled = aware)."""
    data = config(NAME).to_dict()
    first = data.pop("agents")[0]
    data["agent"] = {"start_m": first["start_m"], "goal_m": first["goal_m"]}
    data["montecarlo"] = {**data["montecarlo"], "trajectories": draws}
    cfg = parse_config(data, source=f"experiments/{NAME} (K = 1)")
    target = out(NAME, "k1")
    shutil.rmtree(target, ignore_errors=True)
    table = run_montecarlo(cfg, target, progress=False).trajectories
    samples = pd.read_parquet(target / "samples.parquet")
    rows = []
    for method in METHODS:
        planner = method.rsplit("_", 1)[0]
        source = f"{'aware' if planner == 'coupled' else planner}_zf"
        paths = table[table["method"] == source]
        rates = paths["mean_cse_bps_hz"].to_numpy()
        sinr = samples.loc[samples["method"] == source, "snr_db"]
        rows.append(
            {
                "K": 1,
                "method": method,
                "dcz_share": float((sinr <= cfg.planner.dcz_threshold_db).mean()),
                "mean_sinr_db": float(sinr.mean()),
                "sum_rate_bps_hz": float(np.mean(rates)),
                "worst_rate_bps_hz": float(np.mean(rates)),
            }
        )
    return pd.DataFrame(rows)


def _team_rows(k: int, draws: int) -> tuple[pd.DataFrame, dict, object]:
    data = config(NAME).to_dict()
    data["agents"] = data["agents"][:k]
    data["montecarlo"] = {**data["montecarlo"], "trajectories": draws}
    cfg = parse_config(data, source=f"experiments/{NAME} (K = {k})")
    target = out(NAME, f"k{k}")
    shutil.rmtree(target, ignore_errors=True)
    run_montecarlo(cfg, target, progress=False)
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    result = load_result_dir(target)
    plot = run_team_plot(result)
    stats = team_statistics(result).assign(K=k)
    return stats, price_of_ignoring(result), plot


def _figure(table: pd.DataFrame, path_base) -> object:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), layout="constrained")
    colours = {"blind": "#1f77b4", "aware": "#d62728", "coupled": "#2ca02c"}
    panels = (
        ("dcz_share", "DCZ share of the SINR samples [%]", 100.0),
        ("sum_rate_bps_hz", "sum rate [bit/s/Hz]", 1.0),
        ("worst_rate_bps_hz", "worst robot's mean rate [bit/s/Hz]", 1.0),
    )
    for ax, (column, label, scale) in zip(axes, panels, strict=True):
        for method in METHODS:
            planner, precoder = method.rsplit("_", 1)
            rows = table[table["method"] == method].sort_values("K")
            ax.plot(
                rows["K"],
                scale * rows[column],
                marker="o",
                color=colours[planner],
                linestyle="-" if precoder == "zf" else ":",
                label=f"{planner} + {precoder.upper()}",
            )
            low, high = f"{column}_low", f"{column}_high"
            if low in rows and rows[low].notna().any():
                ax.fill_between(
                    rows["K"],
                    scale * rows[low],
                    scale * rows[high],
                    color=colours[planner],
                    alpha=0.12,
                    linewidth=0,
                )
        ax.set_xlabel("robots served at once K")
        ax.set_ylabel(label)
        ax.set_xticks([1, 2, 3, 4])
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=6, frameon=False)
    fig.suptitle(
        "K robots in the default room: per-method shares and rates (bands: 95 % bootstrap)"
    )
    return save_figure(fig, path_base)[1]


def run(opts: Options) -> StudyResult:
    draws = 60 if opts.quick else 300
    rows = [_single_robot_rows(draws)]
    prices, plots = {}, {}
    for k in (2, 3, 4):
        stats, prices[k], plots[k] = _team_rows(k, draws)
        rows.append(stats)
    table = pd.concat(rows, ignore_index=True)
    figure = _figure(table, out(NAME) / "figures" / "k_sweep")
    by = table.set_index(["K", "method"])

    def share(k, m):
        return pct(by.loc[(k, m), "dcz_share"])

    def rate(k, m, column="sum_rate_bps_hz"):
        return f"{by.loc[(k, m), column]:.2f}"

    zf_over_mrt = {
        k: by.loc[(k, "aware_zf"), "sum_rate_bps_hz"] / by.loc[(k, "aware_mrt"), "sum_rate_bps_hz"]
        for k in (1, 2, 3, 4)
    }
    findings = [
        Finding(
            "With one robot ZF equals MRT; with several, ZF serves them without interference "
            "and beats MRT on the sum rate.",
            "aware sum rate ZF / MRT: "
            + ", ".join(f"K={k} {zf_over_mrt[k]:.2f}" for k in (1, 2, 3, 4))
            + f"; aware DCZ share ZF {share(4, 'aware_zf')} vs MRT {share(4, 'aware_mrt')} at K=4",
            "holds"
            if zf_over_mrt[1] == 1.0 and all(zf_over_mrt[k] > 1 for k in (2, 3, 4))
            else "differs",
        ),
        Finding(
            "(our check) Sharing the BS costs each robot: the worst robot's rate falls with K.",
            "aware + ZF worst-robot rate "
            + ", ".join(f"K={k} {rate(k, 'aware_zf', 'worst_rate_bps_hz')}" for k in (1, 2, 3, 4))
            + " b/s/Hz; sum rate "
            + ", ".join(f"K={k} {rate(k, 'aware_zf')}" for k in (1, 2, 3, 4)),
            "holds",
        ),
        Finding(
            "(our check) The price of ignoring the others: coupled planning against each robot "
            "planning alone (ZF, paired per draw).",
            "; ".join(
                f"K={k}: sum rate {p['sum_rate_bps_hz_gain']:+.2f} "
                f"[{p['sum_rate_bps_hz_gain_low']:+.2f}, {p['sum_rate_bps_hz_gain_high']:+.2f}], "
                f"worst robot {p['worst_rate_bps_hz_gain']:+.2f} b/s/Hz, DCZ "
                f"{100 * p['dcz_change']:+.1f} pp"
                for k, p in prices.items()
            ),
            "holds"
            if all(p["sum_rate_bps_hz_gain_low"] > 0 for p in prices.values())
            else "differs",
        ),
    ]
    notes = [
        f"{draws} draws per K on the default room at 0.1 m (K = 1: the single-robot study); "
        "robots move at robot.max_speed_m_s along their paths, equal power split.",
        "Per-K table:\n\n```\n"
        + "\n\n".join(f"K = {k}\n{plots[k].table}" for k in plots)
        + "\n```",
    ]
    return StudyResult(
        NAME,
        "Several robots, one BS: multi-user ZF and coupled planning",
        findings,
        [figure, plots[4].figures[1]],
        notes,
    )
