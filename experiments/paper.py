"""`make paper`: run every study of the paper and write `experiments/REPORT.md`.

Each study lives in ``experiments/<name>/`` with its scenario (``config.yaml``) and a README
(question, command, measured answer). This script runs them in order, writes their outputs
into ``experiments/<name>/out/`` (git-ignored), copies the figures the report shows into
``experiments/figures/``, refreshes the "Measured answer" section of every study README and
writes the one-page ``experiments/REPORT.md``: each figure, the paper's claim next to the
measured number, and a one-line verdict (reproduced / differs / refuted).

Usage: ``python experiments/paper.py [--only NAME ...] [--quick]`` (``--quick`` runs the
Monte-Carlo studies with fewer trajectories, for a smoke test; the report says so).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from hpfcan.analysis import dcz_exit, hausdorff_m, rho_variation, upsilon_phi_integral
from hpfcan.config import ScenarioConfig, load_config, parse_config
from hpfcan.montecarlo import run_montecarlo
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.report import PAPER_DCZ_SHARE, run_plot
from hpfcan.solve import run_solve
from hpfcan.study import draw_pair

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"
ANSWER_MARK = "## Measured answer"


@dataclass
class Finding:
    """One claim of the paper and what this reproduction measured."""

    claim: str
    measured: str
    verdict: str  # "reproduced" | "differs" | "refuted" | "holds" (a check of our own)


@dataclass
class StudyResult:
    """What a study reports."""

    name: str
    title: str
    findings: list[Finding]
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class Options:
    """Run-wide settings."""

    quick: bool


def _config(name: str, **updates) -> ScenarioConfig:
    """The study's scenario with some fields of some sections replaced (validated again)."""
    data = load_config(HERE / name / "config.yaml").to_dict()
    for section, values in updates.items():
        data[section] = {**data[section], **values}
    return parse_config(data, source=f"experiments/{name}/config.yaml")


def _out(name: str, sub: str = "") -> Path:
    return HERE / name / "out" / sub if sub else HERE / name / "out"


def _solve(name: str, cfg: ScenarioConfig | None = None, sub: str = "solve"):
    return run_solve(cfg or _config(name), _out(name, sub), overwrite=True)


def _montecarlo(cfg: ScenarioConfig, out_dir: Path):
    if out_dir.exists():
        shutil.rmtree(out_dir)
    outcome = run_montecarlo(cfg, out_dir, progress=False)
    # the next study maps another grid: fresh workers (loky would restart them anyway, with a
    # warning, when their cached maps outgrow its memory-leak threshold)
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    return outcome, run_plot(out_dir)


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _verdict(ok: bool, fail: str = "differs") -> str:
    return "reproduced" if ok else fail


def _random_pairs(ctx, count: int, seed_offset: int = 0):
    """The Monte-Carlo engine's pair draws (same sampler, same seeds) for in-process studies."""
    free_cells = np.flatnonzero((ctx.workspace.region == ctx.region_label).ravel())
    nx = ctx.workspace.shape[1]
    mc = ctx.cfg.montecarlo
    return [
        draw_pair(
            free_cells,
            nx,
            ctx.workspace.resolution_m,
            ctx.cfg.seed,
            seed_offset + i,
            mc.min_separation_m,
        )
        for i in range(count)
    ]


# --------------------------------------------------------------------------------- studies


def study_fig3(opts: Options) -> StudyResult:
    name = "fig3-cluttered"
    outcome = _solve(name)
    m = outcome.pair.methods
    ws = outcome.context.workspace
    aware, blind = m["aware"].metrics, m["blind"].metrics
    candidates = outcome.pair.planners["aware"].candidates
    traced = [c for c in candidates if c.status != "start_blocked"]
    reached = sum(c.reached for c in traced)
    clean = sum(bool(ws.is_free(c.xy_m).all()) for c in traced)
    threshold = outcome.context.cfg.planner.dcz_threshold_db
    channel = outcome.context.channel
    in_dcz = [channel.sample_snr_db(c.xy_m) <= threshold for c in traced]
    never = sum(not bool(flags.any()) for flags in in_dcz)
    no_reentry = sum(dcz_exit(np.arange(len(flags)), flags)["reentries"] == 0 for flags in in_dcz)
    findings = [
        Finding(
            "The communication-aware trajectory has a higher mean SNR than the blind one.",
            f"mean SNR {aware['mean_snr_db']:.1f} dB aware vs {blind['mean_snr_db']:.1f} dB "
            f"blind (+{aware['mean_snr_db'] - blind['mean_snr_db']:.1f} dB); aware+ZF "
            f"{m['aware_zf'].metrics['mean_snr_db']:.1f} dB; lengths {aware['length_m']:.2f} m "
            f"vs {blind['length_m']:.2f} m",
            _verdict(aware["mean_snr_db"] > blind["mean_snr_db"]),
        ),
        Finding(
            "The aware trajectory avoids the dead zones caused by shadowing.",
            f"DCZ share {_pct(aware['dcz_fraction'])} aware vs {_pct(blind['dcz_fraction'])} "
            f"blind; the start itself lies at {m['aware'].snr_db[0]:.1f} dB, inside a DCZ",
            "reproduced" if aware["dcz_fraction"] < blind["dcz_fraction"] else "refuted",
        ),
        Finding(
            "Trajectories from every point of S avoid the hard obstacles and the DCZ.",
            f"{clean}/{len(traced)} paths stay in free space and {reached}/{len(traced)} reach "
            f"the goal; {never}/{len(traced)} never touch a DCZ (the start lies in one) and "
            f"{no_reentry}/{len(traced)} never re-enter one after leaving the start's; the "
            f"goal itself lies at {m['aware'].snr_db[-1]:.1f} dB",
            "reproduced"
            if never == len(traced) and clean == len(traced)
            else (
                "differs"
                if clean == len(traced)
                and (no_reentry > len(traced) / 2 or m["aware"].snr_db[-1] <= threshold)
                else "refuted"
            ),
        ),
    ]
    figures = [outcome.out_dir / "figures" / "solve.png"]
    return StudyResult(name, "Fig. 3: aware vs blind in the cluttered room", findings, figures)


def study_fig4(opts: Options) -> StudyResult:
    name = "fig4-empty-room"
    outcome = _solve(name)
    candidates = pd.read_parquet(outcome.out_dir / "candidates.parquet")
    aware = candidates[(candidates["planner"] == "aware") & (candidates["status"] == "reached")]
    step_deg = 360.0 / outcome.context.cfg.planner.start_directions
    best_rho = aware.loc[aware["rho_start"].idxmax()]
    best_ups = aware.loc[aware["upsilon"].idxmin()]
    gap_deg = abs((best_rho["start_angle_deg"] - best_ups["start_angle_deg"] + 180) % 360 - 180)
    excess = best_rho["upsilon"] / best_ups["upsilon"] - 1
    product = aware["upsilon_gamma"] * aware["rho_start"]
    corr = float(np.corrcoef(aware["rho_start"], 1 / aware["upsilon"])[0, 1])
    findings = [
        Finding(
            "The maximum of rho on S corresponds to the minimum of Upsilon.",
            f"rho is largest at {best_rho['start_angle_deg']:.0f} deg, Upsilon smallest at "
            f"{best_ups['start_angle_deg']:.0f} deg ({gap_deg:.0f} deg apart, "
            f"{gap_deg / step_deg:.0f} direction steps); the rho-maximising path's Upsilon is "
            f"{100 * excess:.2f} % above the minimum; corr(rho, 1/Upsilon) = {corr:.2f}",
            "reproduced" if gap_deg <= 2 * step_deg and excess < 0.01 else "differs",
        ),
        Finding(
            "Upsilon = 1/|rho| (eq. 19).",
            f"Upsilon_gamma x rho on S ranges {product.min():.2f} .. {product.max():.2f} over "
            "the 72 paths (1 if the claim held)",
            "refuted" if abs(product - 1).max() > 0.1 else "reproduced",
        ),
    ]
    figure = _rho_upsilon_figure(aware, best_rho, best_ups, _out(name))
    return StudyResult(
        name,
        "Fig. 4: rho on S against Upsilon, empty room",
        findings,
        [figure, outcome.out_dir / "figures" / "solve.png"],
    )


def _rho_upsilon_figure(aware: pd.DataFrame, best_rho, best_ups, out_dir: Path) -> Path:
    from hpfcan.plots import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    ax.plot(
        aware["start_angle_deg"],
        aware["rho_start"],
        "o-",
        color="#d62728",
        markersize=3,
        label="|rho| at the point of S",
    )
    ax.axvline(best_rho["start_angle_deg"], color="#d62728", linestyle=":", linewidth=1)
    ax.set_xlabel("start angle on S [deg]")
    ax.set_ylabel("|rho| = gamma |grad phi| [1/m]", color="#d62728")
    twin = ax.twinx()
    twin.plot(
        aware["start_angle_deg"],
        aware["upsilon"],
        "s-",
        color="#1f77b4",
        markersize=3,
        label="Upsilon = integral ds / eta",
    )
    twin.axvline(best_ups["start_angle_deg"], color="#1f77b4", linestyle="--", linewidth=1)
    twin.set_ylabel("Upsilon = integral ds / eta [m / (bit/s/Hz)]", color="#1f77b4")
    lines = ax.get_lines()[:1] + twin.get_lines()[:1]
    ax.legend(lines, [line.get_label() for line in lines], loc="upper center")
    ax.set_xlim(0, 360)
    ax.grid(alpha=0.3)
    ax.set_title("Empty room: rho at the start against Upsilon of the path it starts")
    return save_figure(fig, out_dir / "rho_upsilon")[1]


def study_fig5(opts: Options) -> StudyResult:
    name = "fig5-montecarlo"
    cfg = _config(name)
    if opts.quick:
        cfg = _config(name, montecarlo={"trajectories": 400})
    outcome, plot = _montecarlo(cfg, _out(name, "montecarlo"))
    stats = plot.stats.set_index("method")
    findings = []
    for method, paper in PAPER_DCZ_SHARE.items():
        row = stats.loc[method]
        inside = row["dcz_low"] <= paper <= row["dcz_high"]
        close = abs(row["dcz_share"] - paper) <= 0.05
        findings.append(
            Finding(
                f"About {paper:.0%} of the instantaneous SNR samples of `{method}` lie in a DCZ.",
                f"{_pct(row['dcz_share'])} (95 % CI {_pct(row['dcz_low'])} .. "
                f"{_pct(row['dcz_high'])}), {cfg.montecarlo.trajectories} pairs",
                "reproduced" if inside or close else "differs",
            )
        )
    order_ok = (
        stats.loc["blind", "dcz_share"]
        > stats.loc["aware", "dcz_share"]
        > stats.loc["aware_zf", "dcz_share"]
    )
    findings.append(
        Finding(
            "Ordering of the DCZ shares: blind > aware > aware+ZF.",
            " > ".join(f"{m} {_pct(stats.loc[m, 'dcz_share'])}" for m in PAPER_DCZ_SHARE),
            _verdict(order_ok, "refuted"),
        )
    )
    samples = pd.read_parquet(
        _out(name, "montecarlo") / "samples.parquet", columns=["method", "snr_db"]
    )
    quantile = {
        m: samples.loc[samples["method"] == m, "snr_db"].quantile([0.1, 0.5, 0.9])
        for m in ("blind", "aware", "aware_zf")
    }
    gain = quantile["aware"] - quantile["blind"]
    findings.append(
        Finding(
            "Awareness helps most at low SNR; at high SNR blind and aware converge.",
            f"aware - blind: {gain[0.1]:+.1f} dB at the 10th percentile, {gain[0.5]:+.1f} dB at "
            f"the median, {gain[0.9]:+.1f} dB at the 90th",
            _verdict(gain[0.1] > gain[0.5] > gain[0.9]),
        )
    )
    zf_gain = quantile["aware_zf"] - quantile["aware"]
    findings.append(
        Finding(
            "ZF beamforming adds SNR over the whole range.",
            f"aware+ZF - aware: {zf_gain[0.1]:+.1f} / {zf_gain[0.5]:+.1f} / {zf_gain[0.9]:+.1f} dB "
            "at the 10th / 50th / 90th percentile (the deterministic map gives exactly "
            "10 log10 4 = 6.0 dB)",
            _verdict(bool((zf_gain > 0).all())),
        )
    )
    notes = [
        f"Monte-Carlo wall time {outcome.manifest['timings_s']['total_s']:.1f} s.",
        "Table:\n\n```\n" + plot.table + "\n```",
    ]
    # the paper's channel: WINNER II A1 with small-scale fading (configs/paper-winner.yaml)
    winner = load_config(HERE.parent / "configs" / "paper-winner.yaml")
    pairs = 200 if opts.quick else 1000
    winner = parse_config(
        {
            **winner.to_dict(),
            "montecarlo": {**winner.to_dict()["montecarlo"], "trajectories": pairs},
        },
        source="paper-winner",
    )
    _, winner_plot = _montecarlo(winner, _out(name, "montecarlo-winner"))
    wstats = winner_plot.stats.set_index("method")
    findings.append(
        Finding(
            "The same DCZ shares with the paper's WINNER II channel (small-scale fading).",
            ", ".join(
                f"{m} {_pct(wstats.loc[m, 'dcz_share'])} (paper {PAPER_DCZ_SHARE[m]:.0%})"
                for m in PAPER_DCZ_SHARE
            )
            + f"; {pairs} pairs on configs/paper-winner.yaml",
            "reproduced"
            if all(abs(wstats.loc[m, "dcz_share"] - p) <= 0.05 for m, p in PAPER_DCZ_SHARE.items())
            else "differs",
        )
    )
    notes.append("WINNER II A1 table:\n\n```\n" + winner_plot.table + "\n```")
    figures = [plot.figures[1], winner_plot.figures[1]]
    for figure, label in zip(figures, ("log-distance", "winner"), strict=True):
        renamed = figure.with_name(f"snr_distribution-{label}.png")
        shutil.copyfile(figure, renamed)
        figures[figures.index(figure)] = renamed
    return StudyResult(
        name, "Fig. 5: SNR distribution over random start/goal pairs", findings, figures, notes
    )


def study_fig67(opts: Options) -> StudyResult:
    name = "fig6-dcz-start"
    outcome = _solve(name)
    ctx, pair = outcome.context, outcome.pair
    aware = pair.methods["aware"]
    exits = dcz_exit(aware.s_m, aware.in_dcz)
    robot = pair.extras["aware_robot"]
    threshold = ctx.cfg.planner.dcz_threshold_db
    robot_snr = ctx.channel.sample_snr_db(robot.xy_m)
    outside = np.flatnonzero(robot_snr > threshold)
    robot_exit_s = float(robot.t_s[outside[0]]) if outside.size else float("nan")
    stays = (
        exits["starts_in_dcz"] and exits["reentries"] == 0 and math.isfinite(exits["final_exit_m"])
    )
    snr_gain = aware.snr_db[aware.s_m <= exits["first_exit_m"] + 0.5].max() - aware.snr_db[0]
    blind = pair.methods["blind"].metrics
    findings = [
        Finding(
            "From a start inside a DCZ, the SNR crosses eps_D and stays above it until the goal.",
            f"start SNR {aware.snr_db[0]:.1f} dB; the aware path leaves the DCZ after "
            f"{exits['first_exit_m']:.2f} m and re-enters {exits['reentries']} time(s); "
            f"the robot leaves it after {robot_exit_s:.1f} s",
            _verdict(stays),
        ),
        Finding(
            "The path first exits the DCZ towards better SNR, with no random motion.",
            f"within 0.5 m after the exit the SNR rises by {snr_gain:.1f} dB; path length "
            f"{aware.metrics['length_m']:.2f} m against {blind['length_m']:.2f} m blind; DCZ "
            f"share {_pct(aware.metrics['dcz_fraction'])} aware vs "
            f"{_pct(blind['dcz_fraction'])} blind",
            _verdict(snr_gain > 0 and aware.metrics["dcz_fraction"] < blind["dcz_fraction"]),
        ),
    ]
    return StudyResult(
        name,
        "Figs. 6-7: a start inside a dead zone",
        findings,
        [outcome.out_dir / "figures" / "solve.png"],
    )


def study_fig8(opts: Options) -> StudyResult:
    name = "fig8-robot"
    outcome = _solve(name)
    ctx, pair = outcome.context, outcome.pair
    robot = pair.extras["aware_robot"]
    rcfg = ctx.cfg.robot
    u, a, v = robot.column("u_rad_s"), robot.column("a_m_s2"), robot.column("v_m_s")
    within = (
        np.abs(u).max() <= rcfg.max_turn_rate_rad_s + 1e-9
        and np.abs(a).max() <= rcfg.max_accel_m_s2 + 1e-9
        and v.max() <= rcfg.max_speed_m_s + 1e-9
    )
    deviation = hausdorff_m(robot.xy_m, pair.planners["aware"].trajectory.xy_m)
    free = bool(ctx.workspace.is_free(robot.xy_m).all())
    findings = [
        Finding(
            "A differential-drive robot (eq. 21) realises the aware path through the VVA.",
            f"status {robot.status} in {robot.duration_s:.1f} s; Hausdorff distance to the "
            f"planned streamline {deviation:.3f} m; min clearance {robot.min_clearance_m:.3f} m; "
            f"max |u| {np.abs(u).max():.2f} rad/s, max |a| {np.abs(a).max():.2f} m/s^2, "
            f"max v {v.max():.2f} m/s",
            _verdict(robot.status == "reached" and within and free),
        ),
        Finding(
            "The realised path keeps the aware path's link quality.",
            f"mean SNR {pair.methods['aware_robot'].metrics['mean_snr_db']:.2f} dB realised vs "
            f"{pair.methods['aware'].metrics['mean_snr_db']:.2f} dB planned; DCZ share "
            f"{_pct(pair.methods['aware_robot'].metrics['dcz_fraction'])} vs "
            f"{_pct(pair.methods['aware'].metrics['dcz_fraction'])}",
            _verdict(
                abs(
                    pair.methods["aware_robot"].metrics["mean_snr_db"]
                    - pair.methods["aware"].metrics["mean_snr_db"]
                )
                < 1.0
            ),
        ),
    ]
    return StudyResult(
        name,
        "Fig. 8: the differential-drive robot in the cluttered room",
        findings,
        [outcome.out_dir / "figures" / "robot.png"],
    )


def study_prop1(opts: Options) -> StudyResult:
    name = "prop1-rho"
    cfg = _config(name)
    ctx = build_context(cfg)
    count = 60 if opts.quick else 300
    ratios, spreads, identity, one_over_rho = [], [], [], []
    for start, goal in _random_pairs(ctx, count):
        pair = solve_pair(ctx, start, goal)
        result = pair.planners["aware"]
        if not result.trajectory.reached:
            continue
        variation = rho_variation(result.field, result.trajectory.xy_m)
        ratios.append(variation.ratio_max_min)
        spreads.append(variation.relative_std)
        by_length, by_potential = upsilon_phi_integral(result.field, result.trajectory.xy_m)
        identity.append(abs(by_potential / by_length - 1))
        one_over_rho.append(by_length * result.trajectory.rho_start)
    ratios, spreads = np.array(ratios), np.array(spreads)
    identity, one_over_rho = np.array(identity), np.array(one_over_rho)
    findings = [
        Finding(
            "Proposition 1: |rho| is constant along every aware path.",
            f"{len(ratios)} aware paths: rho_max / rho_min (phi in [0.05, 0.95]) median "
            f"{np.median(ratios):.1f}, 10th pct {np.percentile(ratios, 10):.1f}; relative std "
            f"median {np.median(spreads):.2f}",
            "refuted" if np.median(ratios) > 1.5 else "reproduced",
        ),
        Finding(
            "Upsilon = 1/|rho(p'_S)| (eq. 19, a consequence of Proposition 1).",
            f"Upsilon_gamma x rho on S: median {np.median(one_over_rho):.2f}, range "
            f"{one_over_rho.min():.2g} .. {one_over_rho.max():.2g}",
            "refuted" if np.median(abs(one_over_rho - 1)) > 0.1 else "reproduced",
        ),
        Finding(
            "(our check) integral ds/gamma = integral dphi/rho along each streamline.",
            f"relative difference median {np.median(identity):.1e}, 95th pct "
            f"{np.percentile(identity, 95):.1e}, max {identity.max():.1e}",
            "holds" if np.median(identity) < 1e-2 else "differs",
        ),
    ]
    return StudyResult(name, "Proposition 1: is rho constant along a path?", findings)


def study_grid(opts: Options) -> StudyResult:
    name = "grid-convergence"
    resolutions = (0.1, 0.05, 0.025)
    paths, shares = {}, {}
    trajectories = 400 if opts.quick else 4000
    for h in resolutions:
        cfg = _config(
            name, workspace={"resolution_m": h}, montecarlo={"trajectories": trajectories}
        )
        outcome = _solve(name, cfg, sub=f"solve-{h}")
        paths[h] = {p: outcome.pair.planners[p].trajectory.xy_m for p in ("blind", "aware")}
        _, plot = _montecarlo(cfg, _out(name, f"montecarlo-{h}"))
        shares[h] = plot.stats.set_index("method")["dcz_share"]
    steps = list(zip(resolutions[:-1], resolutions[1:], strict=True))
    distance = {
        p: [hausdorff_m(paths[a][p], paths[b][p]) for a, b in steps] for p in ("blind", "aware")
    }
    change = {m: [shares[b][m] - shares[a][m] for a, b in steps] for m in PAPER_DCZ_SHARE}
    step_names = [f"{a} -> {b} m" for a, b in steps]
    findings = [
        Finding(
            "(our check) The Fig. 3 paths converge under grid refinement.",
            "Hausdorff distance between successive grids, "
            + "; ".join(
                f"{p}: "
                + ", ".join(
                    f"{d:.3f} m ({n})" for d, n in zip(distance[p], step_names, strict=True)
                )
                for p in ("blind", "aware")
            ),
            "holds" if all(d[-1] < 0.25 and d[-1] < d[0] for d in distance.values()) else "differs",
        ),
        Finding(
            "(our check) The Fig. 5 DCZ shares converge under grid refinement.",
            "change of the DCZ share between successive grids, "
            + "; ".join(
                f"{m}: " + ", ".join(f"{100 * c:+.1f} pp" for c in change[m])
                for m in PAPER_DCZ_SHARE
            )
            + f" ({trajectories} pairs per grid)",
            "holds" if max(abs(c[-1]) for c in change.values()) < 0.02 else "differs",
        ),
    ]
    figure = _grid_figure(paths, resolutions, _out(name))
    notes = [
        "DCZ shares by grid: "
        + "; ".join(
            f"{h} m: " + ", ".join(f"{m} {_pct(shares[h][m])}" for m in PAPER_DCZ_SHARE)
            for h in resolutions
        )
    ]
    return StudyResult(name, "Grid convergence of Figs. 3 and 5", findings, [figure], notes)


def _grid_figure(paths, resolutions, out_dir: Path) -> Path:
    from hpfcan.plots import draw_obstacles, pyplot, save_figure

    plt = pyplot()
    cfg = _config("grid-convergence")
    fig, ax = plt.subplots(figsize=(6.2, 6.2), layout="constrained")
    draw_obstacles(ax, cfg)
    styles = {0.1: ":", 0.05: "--", 0.025: "-"}
    for h in resolutions:
        for planner, color in (("aware", "#d62728"), ("blind", "#1f77b4")):
            ax.plot(
                *paths[h][planner].T,
                styles[h],
                color=color,
                linewidth=1.6,
                label=f"{planner}, {h} m cells",
            )
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 10)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Fig. 3 paths on three grids")
    ax.legend(loc="lower left", fontsize=8)
    return save_figure(fig, out_dir / "paths_by_grid")[1]


def study_geodesic(opts: Options) -> StudyResult:
    name = "geodesic-baseline"
    pairs = 100 if opts.quick else 1000
    cfg = _config(name, montecarlo={"trajectories": pairs, "extra_methods": ["geodesic"]})
    _, plot = _montecarlo(cfg, _out(name, "montecarlo"))
    table = pd.read_parquet(_out(name, "montecarlo") / "trajectories.parquet")
    wide = table.pivot(
        index="trajectory_id",
        columns="method",
        values=["upsilon", "length_m", "dcz_fraction", "status"],
    )
    ok = (wide["status"]["aware"] == "reached") & (wide["status"]["geodesic"] == "reached")
    wide = wide[ok]
    ratio = wide["upsilon"]["aware"].astype(float) / wide["upsilon"]["geodesic"].astype(float)
    blind = wide["upsilon"]["blind"].astype(float) / wide["upsilon"]["geodesic"].astype(float)
    length = wide["length_m"]["aware"].astype(float) / wide["length_m"]["geodesic"].astype(float)
    stats = plot.stats.set_index("method")
    findings = [
        Finding(
            "Proposition 2: the HPF aware path minimises Upsilon over all trajectories.",
            f"{len(wide)} pairs (Monte-Carlo with method geodesic): aware Upsilon / optimal "
            f"Upsilon median {ratio.median():.2f}, 90th pct {ratio.quantile(0.9):.2f}, below "
            f"1.01 for {_pct(float((ratio < 1.01).mean()))} of pairs; blind / optimal median "
            f"{blind.median():.2f}",
            "refuted" if ratio.median() > 1.02 else "reproduced",
        ),
        Finding(
            "(our check) What the optimum costs and buys: length and dead zones.",
            f"aware length / geodesic length median {length.median():.2f}; DCZ share aware "
            f"{_pct(stats.loc['aware', 'dcz_share'])}, geodesic "
            f"{_pct(stats.loc['geodesic', 'dcz_share'])}, blind "
            f"{_pct(stats.loc['blind', 'dcz_share'])}",
            "holds",
        ),
    ]
    figure = plot.figures[1].with_name("snr_distribution-with-geodesic.png")
    shutil.copyfile(plot.figures[1], figure)
    return StudyResult(
        name, "How far is the HPF aware path from the Upsilon optimum?", findings, [figure]
    )


STUDIES: dict[str, Callable[[Options], StudyResult]] = {
    "fig3-cluttered": study_fig3,
    "fig4-empty-room": study_fig4,
    "fig5-montecarlo": study_fig5,
    "fig6-dcz-start": study_fig67,
    "fig8-robot": study_fig8,
    "prop1-rho": study_prop1,
    "grid-convergence": study_grid,
    "geodesic-baseline": study_geodesic,
}


# --------------------------------------------------------------------------------- report


def _copy_figures(result: StudyResult) -> list[Path]:
    FIGURES.mkdir(exist_ok=True)
    copies = []
    for figure in result.figures:
        target = FIGURES / f"{result.name}-{figure.stem}.png"
        shutil.copyfile(figure, target)
        copies.append(target)
    return copies


def _findings_table(result: StudyResult) -> str:
    lines = ["| paper's claim | measured | verdict |", "| --- | --- | --- |"]
    for f in result.findings:
        claim, measured = (text.replace("|", "\\|") for text in (f.claim, f.measured))
        lines.append(f"| {claim} | {measured} | **{f.verdict}** |")
    return "\n".join(lines)


def _update_readme(result: StudyResult, figures: list[Path]) -> None:
    readme = HERE / result.name / "README.md"
    text = readme.read_text(encoding="utf-8")
    head = text.split(ANSWER_MARK)[0].rstrip()
    body = [ANSWER_MARK, "", "(written by `make paper`)", "", _findings_table(result), ""]
    body += [f"![{f.stem}](../figures/{f.name})" for f in figures]
    body += ["", *result.notes] if result.notes else []
    readme.write_text(head + "\n\n" + "\n".join(body).rstrip() + "\n", encoding="utf-8")


def _report(results: list[StudyResult], opts: Options, total_s: float) -> str:
    from hpfcan import __version__

    lines = [
        "# hpfcan: reproducing Afzal & Masoud, communication-aware HPF navigation",
        "",
        f"Written by `make paper` (hpfcan {__version__}, {total_s / 60:.1f} min on this "
        f"machine{', QUICK mode: reduced Monte-Carlo sizes' if opts.quick else ''}). "
        "Each section: the figure, the paper's claim, what hpfcan measured and a verdict "
        "(reproduced / differs / refuted; 'holds' marks a check of our own). Study folders hold "
        "the scenario and the command; the numbers come from the runs of this report.",
        "",
        "| study | verdicts |",
        "| --- | --- |",
    ]
    for r in results:
        lines.append(
            f"| [{r.title}](#{r.name}) | " + ", ".join(f.verdict for f in r.findings) + " |"
        )
    for r in results:
        lines += [
            "",
            f'<a id="{r.name}"></a>',
            f"## {r.title}",
            "",
            f"Study: [`experiments/{r.name}/`]({r.name}/README.md), {r.seconds:.0f} s.",
            "",
        ]
        lines.append(_findings_table(r))
        lines.append("")
        lines += [f"![{f.stem}](figures/{r.name}-{f.stem}.png)" for f in r.figures]
        if r.notes:
            lines += ["", *r.notes]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(STUDIES), help="run these studies")
    parser.add_argument("--quick", action="store_true", help="reduced Monte-Carlo sizes")
    args = parser.parse_args(argv)
    opts = Options(quick=args.quick)
    names = args.only or list(STUDIES)
    if not args.only and FIGURES.exists():
        shutil.rmtree(FIGURES)  # a full run rewrites every figure the report shows
    results = []
    t0 = time.perf_counter()
    for name in names:
        t_study = time.perf_counter()
        print(f"[paper] {name} ...", flush=True)
        result = STUDIES[name](opts)
        result.seconds = time.perf_counter() - t_study
        figures = _copy_figures(result)
        _update_readme(result, figures)
        for finding in result.findings:
            print(f"    {finding.verdict:>10}: {finding.measured}", flush=True)
        results.append(result)
    total = time.perf_counter() - t0
    if not args.only:
        (HERE / "REPORT.md").write_text(_report(results, opts, total), encoding="utf-8")
        print(f"[paper] wrote {HERE / 'REPORT.md'} in {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
