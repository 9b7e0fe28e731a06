"""Figures for people: every function returns a matplotlib Figure; :func:`save_figure` writes
PDF and PNG. matplotlib is imported only in this module (and only when a figure is made).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["save_figure", "solve_figure", "channel_figure", "draw_obstacles", "draw_snr_map"]

SNR_LIMITS_DB = (-30.0, 30.0)
COLORS = {"aware": "#d62728", "blind": "#1f77b4", "aware_zf": "#ff7f0e", "blind_zf": "#17becf"}
LABELS = {
    "aware": "aware (reference antenna)",
    "aware_zf": "aware + ZF",
    "blind": "blind (reference antenna)",
    "blind_zf": "blind + ZF",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 8.5}
    )
    return plt


def save_figure(fig, path_without_suffix: str | Path) -> list[Path]:
    """Write `fig` as ``.pdf`` and ``.png`` (200 dpi); return both paths."""
    base = Path(path_without_suffix)
    base.parent.mkdir(parents=True, exist_ok=True)
    paths = [base.with_suffix(".pdf"), base.with_suffix(".png")]
    fig.savefig(paths[0], bbox_inches="tight")
    fig.savefig(paths[1], dpi=200, bbox_inches="tight")
    _pyplot().close(fig)
    return paths


def draw_obstacles(ax, cfg) -> None:
    """Filled obstacle outlines from the scenario's exact shapes."""
    from matplotlib.patches import Circle, Polygon

    from hpfcan.config import CircleObstacle
    from hpfcan.geometry import polygon_vertices

    for shape in cfg.workspace.obstacles:
        style = {"facecolor": "#3a4a8c", "edgecolor": "black", "linewidth": 0.6, "zorder": 3}
        if isinstance(shape, CircleObstacle):
            ax.add_patch(Circle(shape.center_m, shape.radius_m, **style))
        else:
            ax.add_patch(Polygon(polygon_vertices(shape), closed=True, **style))


def draw_snr_map(ax, ctx, snr_db: np.ndarray, title: str, dcz_contour: bool = True):
    """SNR map [dB] over the room with obstacles, the BS and the DCZ boundary."""
    width, height = ctx.workspace.size_m
    shown = np.where(ctx.workspace.blocked, np.nan, snr_db)
    image = ax.imshow(
        shown,
        origin="lower",
        extent=(0, width, 0, height),
        cmap="viridis",
        vmin=SNR_LIMITS_DB[0],
        vmax=SNR_LIMITS_DB[1],
        interpolation="nearest",
    )
    if dcz_contour:
        ax.contour(
            ctx.workspace.x_m,
            ctx.workspace.y_m,
            np.where(ctx.workspace.blocked, np.nan, snr_db),
            levels=[ctx.cfg.planner.dcz_threshold_db],
            colors="white",
            linewidths=0.8,
            linestyles="--",
        )
    draw_obstacles(ax, ctx.cfg)
    bs = ctx.cfg.base_station.position_m
    ax.plot(*bs, marker="^", color="white", markeredgecolor="black", markersize=10, zorder=5,
            clip_on=False, linestyle="none", label="base station")
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return image


def _mark_start_goal(ax, pair) -> None:
    ax.plot(*pair.start_m, "o", color="white", markeredgecolor="black", markersize=8, zorder=6,
            linestyle="none", label="start")
    ax.plot(*pair.goal_m, "*", color="yellow", markeredgecolor="black", markersize=13, zorder=6,
            linestyle="none", label="goal")


def solve_figure(ctx, pair):
    """Fig. 3 of the paper for one pair: paths on the SNR map, SNR along them, paths from S."""
    plt = _pyplot()
    fig = plt.figure(figsize=(15, 4.9), layout="constrained")
    ax_map, ax_snr, ax_s = fig.subplots(1, 3, width_ratios=[1, 1.25, 1])
    threshold = ctx.cfg.planner.dcz_threshold_db

    planning_map = ctx.channel.planning_snr_db("reference")
    map_title = "SNR map and planned paths"
    if ctx.channel.plan_map == "local_mean":
        map_title = "local-mean SNR (planning map) and paths"
    image = draw_snr_map(ax_map, ctx, planning_map, map_title)
    for planner in ("blind", "aware"):
        path = pair.planners[planner].trajectory
        ax_map.plot(*path.xy_m.T, color=COLORS[planner], linewidth=2.2, zorder=4,
                    label=f"{planner} path ({path.status})")
    _mark_start_goal(ax_map, pair)
    ax_map.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    fig.colorbar(image, ax=ax_map, label="SNR, reference antenna [dB]", shrink=0.85)

    for method, result in pair.methods.items():
        style = "--" if result.snr_kind == "zf" else "-"
        mean = result.metrics["mean_snr_db"]
        ax_snr.plot(result.s_m, result.snr_db, style, color=COLORS[result.planner], linewidth=1.6,
                    label=f"{LABELS[method]}: mean {mean:.1f} dB, "
                    f"DCZ {100 * result.metrics['dcz_fraction']:.0f} %")
    ax_snr.axhline(threshold, color="green", linestyle=":", linewidth=1.5,
                   label=f"DCZ threshold {threshold:g} dB")
    ax_snr.set_xlabel("arc length along the path s [m]")
    ax_snr.set_ylabel("instantaneous SNR [dB]")
    ax_snr.set_title("SNR along the paths")
    ax_snr.grid(alpha=0.3)
    ax_snr.legend(loc="lower right")

    draw_snr_map(ax_s, ctx, planning_map, "aware paths from points of S", dcz_contour=False)
    aware = pair.planners["aware"]
    candidates = aware.candidates
    step = max(1, len(candidates) // 12)
    for index in range(0, len(candidates), step):
        path = candidates[index]
        if path.status != "start_blocked":
            ax_s.plot(*path.xy_m.T, color="white", linewidth=0.9, alpha=0.85, zorder=4)
    ax_s.plot(*aware.trajectory.xy_m.T, color=COLORS["aware"], linewidth=2.2, zorder=4,
              label="chosen (max rho)")
    ax_s.plot([], [], color="white", linewidth=0.9, label="started from other points of S")
    _mark_start_goal(ax_s, pair)
    ax_s.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False,
                facecolor="0.8")
    return fig


def channel_figure(ctx):
    """The channel maps: reference-antenna SNR, ZF SNR, and the LOS / wall-count map."""
    plt = _pyplot()
    fig = plt.figure(figsize=(14, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    channel = ctx.channel
    image = draw_snr_map(axes[0], ctx, channel.snr_db, "SNR, reference antenna")
    zf_title = "SNR, ZF beamforming (eq. 20)" if channel.has_zf else (
        "ZF unavailable: no per-antenna channel")
    draw_snr_map(axes[1], ctx, channel.snr_zf_db, zf_title, dcz_contour=channel.has_zf)
    fig.colorbar(image, ax=axes[:2], label="SNR [dB]", shrink=0.85)
    width, height = ctx.workspace.size_m
    walls = np.where(ctx.workspace.blocked, np.nan, channel.walls.astype(float))
    top = max(1, int(np.nanmax(walls)))
    wall_image = axes[2].imshow(walls, origin="lower", extent=(0, width, 0, height),
                                cmap=plt.get_cmap("magma_r", top + 1), vmin=-0.5, vmax=top + 0.5,
                                interpolation="nearest")
    draw_obstacles(axes[2], ctx.cfg)
    axes[2].set_aspect("equal")
    axes[2].set_xlabel("x [m]")
    axes[2].set_ylabel("y [m]")
    axes[2].set_title("obstacles crossed by the BS ray (0 = LOS)")
    fig.colorbar(wall_image, ax=axes[2], label="crossed obstacles", ticks=range(top + 1),
                 shrink=0.85)
    return fig
