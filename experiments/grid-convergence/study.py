"""Grid convergence of Figs. 3 and 5.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

from pathlib import Path

from hpfcan.planning.analysis import hausdorff_m

from studylib import (
    PAPER_DCZ_SHARE,
    Finding,
    Options,
    StudyResult,
    config,
    montecarlo,
    out,
    pct,
    solve,
)

RANK = 70


def run(opts: Options) -> StudyResult:
    name = "grid-convergence"
    resolutions = (0.1, 0.05, 0.025)
    paths, shares = {}, {}
    trajectories = 400 if opts.quick else 4000
    for h in resolutions:
        cfg = config(
            name, workspace={"resolution_m": h}, montecarlo={"trajectories": trajectories}
        )
        outcome = solve(name, cfg, sub=f"solve-{h}")
        paths[h] = {p: outcome.pair.planners[p].trajectory.xy_m for p in ("blind", "aware")}
        _, plot = montecarlo(cfg, out(name, f"montecarlo-{h}"))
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
    figure = _grid_figure(paths, resolutions, out(name))
    notes = [
        "DCZ shares by grid: "
        + "; ".join(
            f"{h} m: " + ", ".join(f"{m} {pct(shares[h][m])}" for m in PAPER_DCZ_SHARE)
            for h in resolutions
        )
    ]
    return StudyResult(name, "Grid convergence of Figs. 3 and 5", findings, [figure], notes)


def _grid_figure(paths, resolutions, out_dir: Path) -> Path:
    from hpfcan.output.figures import draw_obstacles, pyplot, save_figure

    plt = pyplot()
    cfg = config("grid-convergence")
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
