"""Figures for people: every function returns a matplotlib Figure; :func:`save_figure` writes
PDF and PNG. matplotlib is imported only in this module (and only when a figure is made).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "pyplot",
    "save_figure",
    "solve_figure",
    "channel_figure",
    "robot_figure",
    "geodesic_figure",
    "draw_obstacles",
    "draw_snr_map",
    "snr_distribution_figure",
]

SNR_LIMITS_DB = (-30.0, 30.0)
COLORS = {
    "aware": "#d62728",
    "blind": "#1f77b4",
    "aware_zf": "#ff7f0e",
    "blind_zf": "#17becf",
    "aware_robot": "#ff00ff",
    "geodesic": "black",
    "aware_predicted": "#2ca02c",
    "aware_cautious": "#9467bd",
    "aware_online": "#8c564b",
}
LABELS = {
    "aware": "aware (reference antenna)",
    "aware_zf": "aware + ZF",
    "blind": "blind (reference antenna)",
    "blind_zf": "blind + ZF",
    "aware_robot": "aware, robot (realised)",
    "geodesic": "geodesic (optimal Upsilon)",
    "aware_predicted": "aware on predicted map",
    "aware_cautious": "aware on mean - k std",
    "aware_online": "aware online (re-plans)",
}


def pyplot():
    """matplotlib.pyplot on the Agg backend, with the project's font sizes (for any figure)."""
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
    pyplot().close(fig)
    return paths


def draw_obstacles(ax, cfg) -> None:
    """Filled obstacle outlines from the scenario's exact shapes."""
    from matplotlib.patches import Circle, Polygon

    from hpfcan.scenario.config import CircleObstacle
    from hpfcan.scenario.geometry import polygon_vertices

    for shape in cfg.workspace.obstacles:
        style = {"facecolor": "#c9c9c9", "edgecolor": "black", "linewidth": 0.7, "zorder": 3}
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
    ax.plot(
        *bs,
        marker="^",
        color="white",
        markeredgecolor="black",
        markersize=10,
        zorder=5,
        clip_on=False,
        linestyle="none",
        label="base station",
    )
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return image


def _mark_start_goal(ax, pair) -> None:
    ax.plot(
        *pair.start_m,
        "o",
        color="white",
        markeredgecolor="black",
        markersize=8,
        zorder=6,
        linestyle="none",
        label="start",
    )
    ax.plot(
        *pair.goal_m,
        "*",
        color="yellow",
        markeredgecolor="black",
        markersize=13,
        zorder=6,
        linestyle="none",
        label="goal",
    )


def solve_figure(ctx, pair):
    """Fig. 3 of the paper for one pair: paths on the SNR map, SNR along them, paths from S."""
    plt = pyplot()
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
        ax_map.plot(
            *path.xy_m.T,
            color=COLORS[planner],
            linewidth=2.2,
            zorder=4,
            label=f"{planner} path ({path.status})",
        )
    for method in ("aware_robot", "geodesic"):
        if method in pair.methods:
            result = pair.methods[method]
            ax_map.plot(
                *result.xy_m.T,
                color=COLORS[method],
                linewidth=1.4,
                linestyle="--",
                zorder=4,
                label=f"{method} ({result.status})",
            )
    _mark_start_goal(ax_map, pair)
    ax_map.legend(loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=2, frameon=False)
    fig.colorbar(image, ax=ax_map, label="SNR, reference antenna [dB]", shrink=0.85)

    for method, result in pair.methods.items():
        style = "--" if result.snr_kind == "zf" else "-"
        mean = result.metrics["mean_snr_db"]
        color = COLORS.get(method, COLORS.get(result.planner))
        ax_snr.plot(
            result.s_m,
            result.snr_db,
            style,
            color=color,
            linewidth=1.6,
            label=f"{LABELS[method]}: mean {mean:.1f} dB, "
            f"DCZ {100 * result.metrics['dcz_fraction']:.0f} %",
        )
    ax_snr.axhline(
        threshold,
        color="green",
        linestyle=":",
        linewidth=1.5,
        label=f"DCZ threshold {threshold:g} dB",
    )
    ax_snr.set_xlabel("arc length along the path s [m]")
    ax_snr.set_ylabel("instantaneous SNR [dB]")
    ax_snr.set_title("SNR along the paths")
    ax_snr.grid(alpha=0.3)
    ax_snr.legend(loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=2, frameon=False)

    draw_snr_map(ax_s, ctx, planning_map, "aware paths from points of S", dcz_contour=False)
    aware = pair.planners["aware"]
    candidates = aware.candidates
    step = max(1, len(candidates) // 12)
    for index in range(0, len(candidates), step):
        path = candidates[index]
        if path.status != "start_blocked":
            ax_s.plot(*path.xy_m.T, color="white", linewidth=0.9, alpha=0.85, zorder=4)
    ax_s.plot(
        *aware.trajectory.xy_m.T,
        color=COLORS["aware"],
        linewidth=2.2,
        zorder=4,
        label="chosen (max rho)",
    )
    ax_s.plot([], [], color="white", linewidth=0.9, label="started from other points of S")
    _mark_start_goal(ax_s, pair)
    ax_s.legend(loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=2, facecolor="0.72")
    return fig


def channel_figure(ctx):
    """The channel maps: reference-antenna SNR, ZF SNR, and the LOS / wall-count map."""
    plt = pyplot()
    fig = plt.figure(figsize=(14, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    channel = ctx.channel
    image = draw_snr_map(axes[0], ctx, channel.snr_db, "SNR, reference antenna")
    zf_title = (
        "SNR, ZF beamforming (eq. 20)"
        if channel.has_zf
        else ("ZF unavailable: no per-antenna channel")
    )
    draw_snr_map(axes[1], ctx, channel.snr_zf_db, zf_title, dcz_contour=channel.has_zf)
    fig.colorbar(image, ax=axes[:2], label="SNR [dB]", shrink=0.85)
    width, height = ctx.workspace.size_m
    walls = np.where(ctx.workspace.blocked, np.nan, channel.walls.astype(float))
    top = max(1, int(np.nanmax(walls)))
    wall_image = axes[2].imshow(
        walls,
        origin="lower",
        extent=(0, width, 0, height),
        cmap=plt.get_cmap("magma_r", top + 1),
        vmin=-0.5,
        vmax=top + 0.5,
        interpolation="nearest",
    )
    draw_obstacles(axes[2], ctx.cfg)
    axes[2].set_aspect("equal")
    axes[2].set_xlabel("x [m]")
    axes[2].set_ylabel("y [m]")
    axes[2].set_title("obstacles crossed by the BS ray (0 = LOS)")
    fig.colorbar(
        wall_image, ax=axes[2], label="crossed obstacles", ticks=range(top + 1), shrink=0.85
    )
    return fig


def robot_figure(ctx, pair):
    """Fig. 8 of the paper: the robot's realised trajectory over the map and its signals."""
    plt = pyplot()
    from matplotlib.collections import LineCollection

    run = pair.extras["aware_robot"]
    limits = ctx.cfg.robot
    fig = plt.figure(figsize=(14, 6.4), layout="constrained")
    left, right = fig.subfigures(1, 2, width_ratios=[1, 1.15])
    ax_map = left.subplots()
    image = draw_snr_map(ax_map, ctx, ctx.channel.snr_db, "robot on the aware field")
    planned = pair.planners["aware"].trajectory
    ax_map.plot(
        *planned.xy_m.T,
        color="black",
        linewidth=0.9,
        linestyle="--",
        zorder=4,
        label="planned streamline (eq. 10)",
    )
    xy = run.xy_m
    segments = np.stack([xy[:-1], xy[1:]], axis=1)
    trail = LineCollection(segments, cmap="plasma", linewidths=2.4, zorder=5)
    trail.set_array(run.column("v_m_s")[:-1])
    trail.set_clim(0.0, limits.max_speed_m_s)
    ax_map.add_collection(trail)
    ax_map.plot(
        [],
        [],
        color=plt.get_cmap("plasma")(0.7),
        linewidth=2.4,
        label=f"realised trajectory ({run.status}, {run.duration_s:.1f} s)",
    )
    _mark_start_goal(ax_map, pair)
    ax_map.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, frameon=False)
    left.colorbar(trail, ax=ax_map, label="speed v [m/s]", shrink=0.8, location="right")
    left.colorbar(
        image, ax=ax_map, label="SNR, reference antenna [dB]", shrink=0.8, location="left"
    )

    axes = right.subplots(4, 1, sharex=True)
    t = run.t_s
    signals = (
        ("u_rad_s", "turn rate u [rad/s]", limits.max_turn_rate_rad_s),
        ("a_m_s2", "acceleration a [m/s$^2$]", limits.max_accel_m_s2),
        ("v_m_s", "speed v [m/s]", limits.max_speed_m_s),
        ("theta_rad", "heading $\\theta$ [rad]", None),
    )
    for ax, (column, label, bound) in zip(axes, signals, strict=True):
        drawstyle = "steps-post" if column in ("u_rad_s", "a_m_s2") else "default"
        ax.plot(
            t,
            run.column(column),
            color="#6a3d9a",
            linewidth=1.1,
            drawstyle=drawstyle,
            label=label.split(" [")[0],
        )
        if column == "v_m_s":
            ax.plot(
                t,
                run.column("v_desired_m_s"),
                color="#ff7f00",
                linewidth=0.9,
                linestyle=":",
                label="desired speed $v_d$",
            )
        if bound is not None:
            low = 0.0 if column == "v_m_s" else -bound
            for level in (low, bound):
                ax.axhline(level, color="grey", linestyle="--", linewidth=0.8)
            ax.plot([], [], color="grey", linestyle="--", linewidth=0.8, label="limit")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7.5, ncol=3)
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(f"control signals (Law A, dt = {run.control_period_s:g} s)")
    return fig


def geodesic_figure(ctx, pair):
    """The optimal-Upsilon geodesic against the HPF paths: map and Upsilon along the path."""
    plt = pyplot()
    geodesic = pair.extras["geodesic"]
    fig = plt.figure(figsize=(12.5, 5.2), layout="constrained")
    ax_map, ax_ups = fig.subplots(1, 2, width_ratios=[1, 1.2])
    image = draw_snr_map(
        ax_map,
        ctx,
        ctx.channel.snr_db,
        "geodesic of the metric 1/" + ("eta" if geodesic.metric == "eta" else "gamma"),
        dcz_contour=False,
    )
    width, height = ctx.workspace.size_m
    rows, cols = geodesic.T.shape  # the march's (refined) grid
    ax_map.contour(
        (np.arange(cols) + 0.5) * width / cols,
        (np.arange(rows) + 0.5) * height / rows,
        geodesic.T,
        levels=12,
        colors="white",
        linewidths=0.5,
        alpha=0.7,
    )
    shown = [m for m in ("blind", "aware", "geodesic") if m in pair.methods]
    for method in shown:
        result = pair.methods[method]
        ax_map.plot(
            *result.xy_m.T,
            color=COLORS[method],
            linewidth=2.0,
            zorder=4,
            label=f"{LABELS[method]} ({result.status})",
        )
    _mark_start_goal(ax_map, pair)
    ax_map.legend(
        loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False, facecolor="0.8"
    )
    fig.colorbar(image, ax=ax_map, label="SNR, reference antenna [dB]", shrink=0.85)
    column = "upsilon" if geodesic.metric == "eta" else "upsilon_gamma"
    for method in shown:
        result = pair.methods[method]
        gamma = 10.0 ** (result.snr_db / 10.0)
        cost = 1.0 / np.log2(1.0 + gamma) if geodesic.metric == "eta" else 1.0 / gamma
        steps = 0.5 * (cost[1:] + cost[:-1]) * np.diff(result.s_m)
        running = np.concatenate([[0.0], np.cumsum(steps)])
        ax_ups.plot(
            result.s_m,
            running,
            color=COLORS[method],
            linewidth=1.8,
            label=f"{LABELS[method]}: {result.metrics[column]:.4g}",
        )
    unit = "m/(bit/s/Hz)" if geodesic.metric == "eta" else "m"
    ax_ups.set_xlabel("arc length along the path s [m]")
    ax_ups.set_ylabel(f"running Upsilon [{unit}]")
    ax_ups.set_yscale("symlog", linthresh=1.0)
    ax_ups.set_title(
        f"Upsilon accumulated along each path (fast marching: {geodesic.travel_time:.4g})"
    )
    ax_ups.grid(alpha=0.3)
    ax_ups.legend(loc="lower right")
    return fig


#: Histogram bin width of the SNR PDF [dB] and the number of points the CDF is drawn at.
PDF_BIN_DB = 0.5
CDF_POINTS = 1500


def snr_distribution_figure(
    snr_by_method: dict[str, np.ndarray],
    threshold_db: float,
    dcz_share: dict[str, float],
    title: str,
):
    """PDF and CDF of the instantaneous SNR [dB] per method, DCZ threshold marked (Fig. 5).

    The PDF is a density histogram with `PDF_BIN_DB` bins shared by all methods; the CDF is
    the empirical one, evaluated exactly at `CDF_POINTS` SNR values.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(12, 4.6), layout="constrained")
    ax_pdf, ax_cdf = fig.subplots(1, 2, sharex=True)
    values = [v[np.isfinite(v)] for v in snr_by_method.values() if np.any(np.isfinite(v))]
    low = np.floor(min(np.min(v) for v in values) / PDF_BIN_DB) * PDF_BIN_DB
    high = np.ceil(max(np.max(v) for v in values) / PDF_BIN_DB) * PDF_BIN_DB
    bins = np.arange(low, high + PDF_BIN_DB, PDF_BIN_DB)
    grid = np.linspace(low, high, CDF_POINTS)
    for method, snr in snr_by_method.items():
        snr = np.sort(snr[np.isfinite(snr)])
        if snr.size == 0:
            continue
        style = {
            "color": COLORS.get(method),
            "linestyle": "--" if method.endswith("_zf") else "-",
            "linewidth": 1.6,
            "label": f"{LABELS.get(method, method)}: DCZ {100 * dcz_share[method]:.1f} %",
        }
        density, edges = np.histogram(snr, bins=bins, density=True)
        ax_pdf.stairs(density, edges, **style)
        ax_cdf.plot(grid, np.searchsorted(snr, grid, side="right") / snr.size, **style)
    for ax in (ax_pdf, ax_cdf):
        ax.axvspan(low, threshold_db, color="0.85", zorder=0)
        ax.axvline(
            threshold_db,
            color="green",
            linestyle=":",
            linewidth=1.5,
            label=f"DCZ threshold {threshold_db:g} dB",
        )
        ax.set_xlabel("instantaneous SNR along the paths [dB]")
        ax.grid(alpha=0.3)
        ax.set_xlim(low, high)
    ax_pdf.set_ylabel("probability density [1/dB]")
    ax_pdf.set_title("PDF of the SNR")
    ax_cdf.set_ylabel("cumulative probability")
    ax_cdf.set_ylim(0, 1)
    ax_cdf.set_title("CDF of the SNR (shaded: DCZ)")
    handles, labels = ax_cdf.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(title)
    return fig
