"""Grid convergence of the routes (every shipped scenario) and of the Fig. 5 DCZ shares.

What the study runs and the claims it tests; its question is in README.md.

Routes: every scenario of ``configs/`` is planned on grids of 0.1, 0.05, 0.025 and (where the
finest grid has at most `FINEST_MAX_CELLS` cells) 0.0125 m, for its own start and goal and for
`PAIRS` random pairs (drawn on the finest grid by the Monte-Carlo sampler, kept when free on
every grid). Between successive grids a and b (a coarser) the Hausdorff distance of the chosen
blind and aware paths is measured; they *agree* when it is at most ``2 a`` (issue 9: two cells
of the coarser grid). Where they do not, the pair is *a fork* when either grid reports one
(:mod:`hpfcan.planning.routes`: near-best starts of S on more than one branch), otherwise
*within grid error* when the finer grid's path lies in the coarser grid's reported band
widened by that grid's own a-posteriori grid error (``grid_error_m``,
:mod:`hpfcan.pipeline.grid_error`: the same planner on a grid of twice its cell size), plus 2
cells, otherwise *unexplained*. The *common start* column re-traces every grid from the
finest grid's chosen direction of S, which separates the start direction (rho on S) from the
rest of the field as the cause of a disagreement (:func:`_cause`); every disagreement at the
two finest levels is listed with that evidence.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np
from studylib import (
    HERE,
    PAPER_DCZ_SHARE,
    Finding,
    Options,
    StudyResult,
    config,
    montecarlo,
    out,
    pct,
    random_pairs,
)

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.trajectory import segment_is_free, trace_from_best_start
from hpfcan.scenario.config import load_config, parse_config

RANK = 70
NAME = "grid-convergence"
SCENARIOS = HERE.parent / "configs"
LEVELS = (0.1, 0.05, 0.025, 0.0125)
#: The finest level is run where its grid has at most this many cells (about 30 s a map).
FINEST_MAX_CELLS = 1_000_000
#: Random pairs per scenario (quick runs: QUICK_PAIRS).
PAIRS = 30
QUICK_PAIRS = 8
#: Paths agree when their Hausdorff distance is at most this many cells of the coarser grid.
AGREE_CELLS = 2
PLANNERS = ("blind", "aware")


class Route(NamedTuple):
    """One planner's answer for one pair on one grid (a tuple: the runner loads studies
    without registering them as modules, which dataclasses need)."""

    xy_m: np.ndarray
    reached: bool
    start_angle_deg: float
    fork: bool
    signature: tuple[int, ...]
    #: the planner's route spread [m] and the two edge paths of its near-best arc of S
    spread_m: float
    edges: tuple[np.ndarray, ...]
    #: S passes a wall: a wall lies in the window of rho on S's wall correction
    #: (:func:`hpfcan.planning.start_circle.wall_corrected_speed`)
    wall: bool
    #: the planner's own grid error estimate [m] (NaN: none; the finest grid computes none)
    grid_error_m: float


def _levels(cfg) -> tuple[float, ...]:
    width, height = cfg.workspace.size_m
    finest = LEVELS[-1]
    fits = round(width / finest) * round(height / finest) <= FINEST_MAX_CELLS
    return LEVELS if fits else LEVELS[:-1]


def _on_grid(cfg, h: float):
    data = cfg.to_dict()
    data["workspace"] = {**data["workspace"], "resolution_m": h}
    return parse_config(data, source=f"{cfg.name} at {h} m")


def _routes(ctx, pairs, angles=None) -> tuple[list[dict[str, Route]], list[dict[str, np.ndarray]]]:
    """Each pair's routes and its paths from the start directions `angles` (default: its own)."""
    in_region = ctx.workspace.region == ctx.region_label
    h = ctx.workspace.resolution_m
    routes, common = [], []
    for k, (start, goal) in enumerate(pairs):
        pair = solve_pair(ctx, start, goal)
        routes.append({})
        common.append({})
        for p, r in pair.planners.items():
            routes[k][p] = Route(
                r.trajectory.xy_m,
                r.trajectory.reached,
                r.trajectory.start_angle_deg,
                r.fork,
                r.branches[0].signature if r.branches else (),
                r.route_spread_m,
                tuple(edge.xy_m for edge in r.edge_paths),
                r.circle.walls != "none",
                r.grid_error.distance_m,
            )
            angle = r.trajectory.start_angle_deg if angles is None else angles[k][p]
            own = angle == r.trajectory.start_angle_deg or not np.isfinite(angle)
            if own or not segment_is_free(in_region, h, start, r.circle.point_at(angle)):
                common[k][p] = r.trajectory.xy_m
            else:
                common[k][p] = trace_from_best_start(
                    r.field,
                    start,
                    goal,
                    r.circle,
                    ctx.step_m,
                    ctx.goal_tolerance_m,
                    ctx.max_length_m,
                    angle_deg=angle,
                ).xy_m
    return routes, common


def _within_family(path_m: np.ndarray, family: Route, limit_m: float) -> bool:
    """True when every point of `path_m` lies in the band between `family`'s two edge paths
    (streamlines do not cross: every path of its near-best arc lies there) or within
    `limit_m` of its edges or chosen path."""
    from matplotlib.path import Path as Polygon
    from scipy.spatial import cKDTree

    lines = [family.xy_m, *family.edges]
    near = cKDTree(np.vstack(lines)).query(path_m)[0] <= limit_m
    if len(family.edges) == 2:
        band = Polygon(np.vstack([family.edges[0], family.edges[1][::-1]]))
        near |= band.contains_points(path_m)
    return bool(near.all())


def _compare(a: Route, b: Route, limit_m: float) -> tuple[float, str]:
    """Hausdorff distance of the chosen paths and the verdict: agree / fork / spread / grid /
    unexplained.

    A pair that does not agree is a *fork* when either grid's planner reports one (more than
    one branch among its near-best starts, :mod:`hpfcan.planning.routes`): the planner has
    said that the choice between corridors is not the physics', and reported every branch.
    Otherwise it *agrees within the reported spread* when one grid's path lies inside the
    other grid's reported family (the band of its near-best arc of S, `route_spread_m`,
    within `limit_m`): the planner said that rho on S does not decide the path finer. Otherwise
    it is *within grid error* when the finer path lies in the coarser grid's family widened by
    that grid's own estimate `grid_error_m` (plus `limit_m`): the coarser planner said that
    its grid does not decide the path finer.
    """
    distance = hausdorff_m(a.xy_m, b.xy_m)
    if distance <= limit_m:
        return distance, "agree"
    if a.fork or b.fork:
        return distance, "fork"
    if _within_family(b.xy_m, a, limit_m) or _within_family(a.xy_m, b, limit_m):
        return distance, "spread"
    if np.isfinite(a.grid_error_m) and _within_family(b.xy_m, a, limit_m + a.grid_error_m):
        return distance, "grid"
    return distance, "unexplained"


def _cause(a: Route, b: Route, common_m: float, limit_m: float) -> str:
    """What a disagreement of grids a and b comes from, by the evidence of the two traces.

    ``route``: the chosen paths take different routes around the obstacles (signatures);
    ``start``: the same route, and the paths agree when both grids start from the finer
    grid's point of S (the start direction, rho on S, decides); ``field``: they disagree from
    a common start too (the rest of the field).
    """
    if a.signature != b.signature:
        return "route"
    return "start" if common_m <= limit_m else "field"


def _overlap_m(a_xy: np.ndarray, b_xy: np.ndarray, limit_m: float) -> float:
    """Arc length [m] of path a farther than `limit_m` from path b (where they disagree)."""
    from scipy.spatial import cKDTree

    far = cKDTree(b_xy).query(a_xy)[0] > limit_m
    steps = np.hypot(*np.diff(a_xy, axis=0).T)
    return float(np.sum(steps[far[1:] & far[:-1]]))


def _scenario(path: Path, pair_count: int) -> dict:
    base = load_config(path)
    levels = _levels(base)
    # every grid but the finest estimates its own grid error (the coarser grid of each step)
    contexts = {
        h: build_context(_on_grid(base, h), grid_error_default=h != levels[-1]) for h in levels
    }
    finest = contexts[levels[-1]]
    drawn = random_pairs(finest, 4 * pair_count)
    usable = [
        (s, g)
        for s, g in drawn
        if all(
            ctx.workspace.is_free(np.array(s))
            and ctx.workspace.is_free(np.array(g))
            and ctx.workspace.region_of(np.array(s)) == ctx.region_label
            and ctx.workspace.region_of(np.array(g)) == ctx.region_label
            for ctx in contexts.values()
        )
    ][:pair_count]
    pairs = [(tuple(base.agent.start_m), tuple(base.agent.goal_m)), *usable]
    routes, common = {}, {}
    routes[levels[-1]], common[levels[-1]] = _routes(finest, pairs)
    angles = [{p: r[p].start_angle_deg for p in PLANNERS} for r in routes[levels[-1]]]
    for h in levels[:-1]:
        routes[h], common[h] = _routes(contexts[h], pairs, angles)
    steps, disagreements = [], []
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        limit = AGREE_CELLS * a
        for p in PLANNERS:
            rows = []
            for k in range(len(pairs)):
                ra, rb = routes[a][k][p], routes[b][k][p]
                if not (ra.reached and rb.reached):
                    continue
                distance, verdict = _compare(ra, rb, limit)
                fixed = hausdorff_m(common[a][k][p], common[b][k][p])
                rows.append((distance, verdict, fixed))
                if verdict != "agree":
                    disagreements.append(
                        {
                            "scenario": base.name,
                            "step": f"{a} -> {b}",
                            "planner": p,
                            "pair": "agent" if k == 0 else str(k),
                            "hausdorff_m": distance,
                            "verdict": verdict,
                            "cause": _cause(ra, rb, fixed, limit),
                            "common_m": fixed,
                            "angles_deg": (ra.start_angle_deg, rb.start_angle_deg),
                            "wall": ra.wall or rb.wall,
                            "grid_error_m": ra.grid_error_m,
                            "apart_m": _overlap_m(rb.xy_m, ra.xy_m, limit),
                            "length_m": float(np.sum(np.hypot(*np.diff(rb.xy_m, axis=0).T))),
                        }
                    )
            distance = np.array([r[0] for r in rows])
            verdicts = [r[1] for r in rows]
            fixed = np.array([r[2] for r in rows])
            steps.append(
                {
                    "scenario": base.name,
                    "step": f"{a} -> {b}",
                    "coarse_m": a,
                    "planner": p,
                    "agent_m": distance[0],
                    "agent_verdict": verdicts[0],
                    "agent_common_m": fixed[0],
                    "median_m": float(np.median(distance[1:])) if len(rows) > 1 else np.nan,
                    "p90_m": float(np.percentile(distance[1:], 90)) if len(rows) > 1 else np.nan,
                    "agree": float(np.mean([v == "agree" for v in verdicts[1:]])),
                    "fork": float(np.mean([v == "fork" for v in verdicts[1:]])),
                    "spread": float(np.mean([v == "spread" for v in verdicts[1:]])),
                    "grid": float(np.mean([v == "grid" for v in verdicts[1:]])),
                    "grid_error_median_m": float(
                        np.nanmedian([routes[a][k][p].grid_error_m for k in range(1, len(pairs))])
                    ),
                    "spread_median_m": float(
                        np.nanmedian([routes[b][k][p].spread_m for k in range(1, len(pairs))])
                    ),
                    "unexplained": float(np.mean([v == "unexplained" for v in verdicts[1:]])),
                    "common_agree": float(np.mean(fixed[1:] <= limit)),
                    "pairs": len(rows) - 1,
                }
            )
    forks = {
        h: {p: float(np.mean([r[p].fork for r in routes[h][1:]])) for p in PLANNERS} for h in levels
    }
    agent_forks = {h: {p: routes[h][0][p].fork for p in PLANNERS} for h in levels}
    agent_paths = {h: {p: routes[h][0][p].xy_m for p in PLANNERS} for h in levels}
    return {
        "name": base.name,
        "levels": levels,
        "steps": steps,
        "disagreements": disagreements,
        "forks": forks,
        "agent_forks": agent_forks,
        "agent_paths": agent_paths,
    }


def _table(studies: list[dict]) -> str:
    lines = [
        "| scenario | grids [m] | planner | agent's pair [m] | agent, common start [m] | "
        f"pairs: median [m] | 90th pct [m] | agree (<= {AGREE_CELLS} cells) | fork | "
        "within spread | within grid error | unexplained | agree, common start | "
        "route spread, median [m] | grid error of the coarser grid, median [m] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
        "| --- |",
    ]
    for study in studies:
        for s in study["steps"]:
            lines.append(
                f"| {s['scenario']} | {s['step']} | {s['planner']} | {s['agent_m']:.3f} "
                f"({s['agent_verdict']}) | {s['agent_common_m']:.3f} | {s['median_m']:.3f} | "
                f"{s['p90_m']:.3f} | {pct(s['agree'])} | {pct(s['fork'])} | "
                f"{pct(s['spread'])} | {pct(s['grid'])} | {pct(s['unexplained'])} | "
                f"{pct(s['common_agree'])} | {s['spread_median_m']:.3f} | "
                f"{s['grid_error_median_m']:.3f} |"
            )
    return "\n".join(lines)


def _disagreement_table(studies: list[dict]) -> str:
    """Every pair that does not agree at the two finest levels, with its evidence."""
    lines = [
        "| scenario | grids [m] | planner | pair | Hausdorff [m] | verdict | cause | "
        "common start [m] | start angles [deg] | S by a wall | apart over [m] of [m] | "
        "grid error of the coarser grid [m] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for study in studies:
        finest = f"{study['levels'][-2]} -> {study['levels'][-1]}"
        for d in study["disagreements"]:
            if d["step"] != finest:
                continue
            lines.append(
                f"| {d['scenario']} | {d['step']} | {d['planner']} | {d['pair']} | "
                f"{d['hausdorff_m']:.3f} | {d['verdict']} | {d['cause']} | {d['common_m']:.3f} | "
                f"{d['angles_deg'][0]:g} / {d['angles_deg'][1]:g} | "
                f"{'yes' if d['wall'] else 'no'} | {d['apart_m']:.2f} of {d['length_m']:.2f} | "
                f"{d['grid_error_m']:.3f} |"
            )
    return "\n".join(lines)


def run(opts: Options) -> StudyResult:
    pair_count = QUICK_PAIRS if opts.quick else PAIRS
    single = [p for p in sorted(SCENARIOS.glob("*.yaml")) if not load_config(p).is_team]
    studies = [_scenario(path, pair_count) for path in single]  # teams: experiments/multi-robot
    finest_steps = [
        s
        for study in studies
        for s in study["steps"]
        if s["step"].endswith(str(study["levels"][-1]))
    ]
    agent_ok = [s["agent_verdict"] != "unexplained" for s in finest_steps]
    findings = [
        Finding(
            "(our check, issue 9) Blind and aware paths agree within "
            f"{AGREE_CELLS} cells of the coarser grid at the two finest levels, or the "
            "planner reports a fork, a route spread or a grid error that holds the other "
            "grid's path, on every shipped scenario and on random pairs.",
            "; ".join(
                f"{s['scenario']} {s['planner']} ({s['step']} m): agent's pair "
                f"{s['agent_m']:.3f} m ({s['agent_verdict']}), {pct(s['agree'])} of "
                f"{s['pairs']} pairs agree, {pct(s['fork'])} flagged forks, "
                f"{pct(s['spread'])} within the reported spread, "
                f"{pct(s['grid'])} within the reported grid error, "
                f"{pct(s['unexplained'])} unexplained"
                for s in finest_steps
            ),
            "holds"
            if all(agent_ok) and max(s["unexplained"] for s in finest_steps) == 0
            else "differs",
        ),
        Finding(
            "(our check) With the start direction held fixed (the finest grid's point of S), "
            "the paths agree.",
            "; ".join(
                f"{s['scenario']} {s['planner']}: agent's pair {s['agent_common_m']:.3f} m, "
                f"{pct(s['common_agree'])} of pairs agree"
                for s in finest_steps
            ),
            "holds"
            if all(
                s["common_agree"] >= 0.95 and s["agent_common_m"] <= AGREE_CELLS * s["coarse_m"]
                for s in finest_steps
            )
            else "differs",
        ),
    ]
    notes = [
        "Hausdorff distance between the chosen paths of successive grids (the agent's own "
        "pair, and random pairs); 'common start': every grid traced from the finest grid's "
        "start direction; 'within spread': not within 2 cells, no fork, but one grid's path "
        "lies in the band the other grid reports (the paths from the two ends of its "
        "near-best arc of S, route_spread_m, within 2 cells); 'within grid error': not "
        "within spread, but the finer path lies in the coarser grid's band widened by that "
        "grid's own grid_error_m (the same planner on a grid of twice its cell size), plus 2 "
        "cells.",
        "",
        _table(studies),
        "",
        "Pairs that do not agree at the two finest levels. Cause: 'route', the chosen paths "
        "go around an obstacle on different sides; 'start', the same route, and they agree "
        "when both grids start from the finer grid's point of S; 'field', they disagree from "
        "a common start too. 'S by a wall': a wall is near enough to S that either grid's "
        "planner corrects rho on S for it (and widens its near-best arc by the correction's "
        "error). 'apart over': the "
        "length of the finer path farther than 2 cells of the coarser grid from the coarser "
        "path.",
        "",
        _disagreement_table(studies),
        "",
        "Forks (share of random pairs whose planner reports more than one branch among its "
        "near-best starts of S): "
        + "; ".join(
            f"{study['name']}: "
            + ", ".join(
                f"{h} m blind {pct(f['blind'])} aware {pct(f['aware'])}"
                for h, f in study["forks"].items()
            )
            for study in studies
        ),
    ]
    dcz_finding, dcz_note = _dcz_shares(opts)
    findings.append(dcz_finding)
    notes += ["", dcz_note]
    cluttered = next(s for s in studies if s["name"] == "paper-cluttered")
    figure = _grid_figure(cluttered["agent_paths"], cluttered["levels"], out(NAME))
    return StudyResult(
        NAME, "Grid convergence of the routes and of Fig. 5", findings, [figure], notes
    )


def _dcz_shares(opts: Options) -> tuple[Finding, str]:
    resolutions = LEVELS[:3]
    trajectories = 400 if opts.quick else 4000
    shares = {}
    for h in resolutions:
        cfg = config(NAME, workspace={"resolution_m": h}, montecarlo={"trajectories": trajectories})
        _, plot = montecarlo(cfg, out(NAME, f"montecarlo-{h}"))
        shares[h] = plot.stats.set_index("method")["dcz_share"]
    steps = list(zip(resolutions[:-1], resolutions[1:], strict=True))
    change = {m: [shares[b][m] - shares[a][m] for a, b in steps] for m in PAPER_DCZ_SHARE}
    finding = Finding(
        "(our check) The Fig. 5 DCZ shares converge under grid refinement.",
        "change of the DCZ share between successive grids, "
        + "; ".join(
            f"{m}: " + ", ".join(f"{100 * c:+.1f} pp" for c in change[m]) for m in PAPER_DCZ_SHARE
        )
        + f" ({trajectories} pairs per grid)",
        "holds" if max(abs(c[-1]) for c in change.values()) < 0.02 else "differs",
    )
    note = "DCZ shares by grid: " + "; ".join(
        f"{h} m: " + ", ".join(f"{m} {pct(shares[h][m])}" for m in PAPER_DCZ_SHARE)
        for h in resolutions
    )
    return finding, note


def _grid_figure(paths, resolutions, out_dir: Path) -> Path:
    from hpfcan.output.figures import draw_obstacles, pyplot, save_figure

    plt = pyplot()
    cfg = load_config(SCENARIOS / "paper-cluttered.yaml")
    fig, ax = plt.subplots(figsize=(6.2, 6.2), layout="constrained")
    draw_obstacles(ax, cfg)
    styles = {0.1: ":", 0.05: "--", 0.025: "-.", 0.0125: "-"}
    for h in resolutions:
        for planner, color in (("aware", "#d62728"), ("blind", "#1f77b4")):
            ax.plot(
                *paths[h][planner].T,
                styles[h],
                color=color,
                linewidth=1.4,
                label=f"{planner}, {h} m cells",
            )
    width, height = cfg.workspace.size_m
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("paper-cluttered: the agent's paths on four grids")
    ax.legend(loc="lower right", fontsize=8)
    return save_figure(fig, out_dir / "paths_by_grid")[1]
