"""The solve figures as they were drawn before the fixed geometry: the benchmark's baseline.

A frozen copy of ``hpfcan/output/figures.py`` at commit c25e052 (its five solve figures and
``save_figure``): matplotlib's constrained layout engine places every panel, the maps' legends
and colour bars are laid out by it, log axes use mathtext tick labels and PNG files are
encoded by Pillow (RGBA, zlib level 1). `tests/benchmarks/test_bench_figures.py` draws the same
solved pair with this module and with :mod:`hpfcan.output.figures` in one run, so that the two
are compared on the same machine load. Not used by hpfcan itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "save_figure",
    "solve_figure",
    "start_circle_figure",
    "channel_figure",
    "robot_figure",
    "geodesic_figure",
]

#: File formats :func:`save_figure` can write.
FIGURE_FORMATS = ("png", "pdf")
#: Resolution of PNG files [dots per inch]: sharp on screen, a 10 in figure is 1500 px wide.
PNG_DPI = 150
#: zlib level of the PNG files: level 1 writes about 4 times faster than the default 6 for
#: files some 20 % larger.
PNG_COMPRESS_LEVEL = 1
#: Rounding step of the SNR colour limits [dB] and the percentile the lower limit starts from.
SNR_STEP_DB = 5.0
SNR_LOW_PERCENTILE = 1.0
#: Rooms with height / width below this are drawn with full-width stacked maps, rooms above
#: TALL_ROOM_ASPECT with the maps in one row.
WIDE_ROOM_ASPECT = 0.5
TALL_ROOM_ASPECT = 1.3
#: Maps and line plots in a side-by-side layout are this tall [in].
PANEL_HEIGHT_IN = 3.6
#: Width of a full-width figure [in].
FULL_WIDTH_IN = 10.0


@dataclass(frozen=True)
class LineStyle:
    """How one method is drawn: on maps and in line plots alike."""

    color: str
    linestyle: str | tuple
    linewidth: float
    zorder: float

    def kwargs(self, **extra) -> dict:
        """Keyword arguments of ``Axes.plot``."""
        return {
            "color": self.color,
            "linestyle": self.linestyle,
            "linewidth": self.linewidth,
            "zorder": self.zorder,
            **extra,
        }


#: Draw order (zorder) puts thin styles over thick ones, so none hides another.
METHOD_STYLES = {
    "blind": LineStyle("#1f77b4", "-", 2.6, 4.0),
    "aware": LineStyle("#d62728", "-", 2.6, 4.1),
    "blind_zf": LineStyle("#17becf", (0, (5, 2)), 1.6, 4.2),
    "aware_zf": LineStyle("#ff7f0e", (0, (5, 2)), 1.6, 4.3),
    "geodesic": LineStyle("black", (0, (6, 2, 1, 2)), 1.5, 4.4),
    "aware_robot": LineStyle("#b000b5", (0, (1.5, 1.2)), 1.5, 4.5),
    "aware_predicted": LineStyle("#2ca02c", "-", 1.8, 4.6),
    "aware_cautious": LineStyle("#9467bd", (0, (4, 1.5)), 1.8, 4.7),
    "aware_online": LineStyle("#8c564b", (0, (5, 1.5, 1, 1.5)), 1.8, 4.8),
}
#: The colour of each method's style (figures drawn outside this module use it).
COLORS = {method: style.color for method, style in METHOD_STYLES.items()}
_FALLBACK_STYLE = LineStyle("0.35", (0, (3, 1, 1, 1)), 1.4, 4.6)
LABELS = {
    "aware": "aware (reference antenna)",
    "aware_zf": "aware + ZF",
    "blind": "blind (reference antenna)",
    "blind_zf": "blind + ZF",
    "aware_robot": "aware, robot (realised)",
    "geodesic": "geodesic (least Upsilon)",
    "aware_predicted": "aware on predicted map",
    "aware_cautious": "aware on mean - k std",
    "aware_online": "aware online (re-plans)",
}
OBSTACLE_STYLE = {"facecolor": "#c9c9c9", "edgecolor": "black", "linewidth": 0.7}


def method_style(method: str) -> LineStyle:
    """The style of `method` (a neutral one for methods registered later)."""
    return METHOD_STYLES.get(method, _FALLBACK_STYLE)


def pyplot():
    """matplotlib.pyplot on the Agg backend, with the project's font sizes (for any figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": 10,
            "axes.titlesize": 10.5,
            "axes.labelsize": 10,
            "legend.fontsize": 9,
            "xtick.labelsize": 9,
            "ytick.labelsize": 9,
        }
    )
    return plt


def save_figure(
    fig, path_without_suffix: str | Path, formats: Sequence[str] = ("pdf", "png")
) -> list[Path]:
    """Write `fig` in each of `formats` (:data:`FIGURE_FORMATS`); return the paths, in order.

    The figure is laid out and drawn once: a PNG is the Agg canvas of that one draw (at
    :data:`PNG_DPI`), and any further format reuses the layout it computed.
    """
    from PIL import Image

    base = Path(path_without_suffix)
    base.parent.mkdir(parents=True, exist_ok=True)
    ordered = sorted(formats, key=lambda suffix: suffix != "png")  # PNG first: one draw
    paths = {}
    for suffix in ordered:
        if suffix not in FIGURE_FORMATS:
            raise ValueError(f"unknown figure format {suffix!r}; use one of {FIGURE_FORMATS}")
        path = base.with_suffix(f".{suffix}")
        if suffix == "png":
            fig.set_dpi(PNG_DPI)
            fig.canvas.draw()
            width, height = fig.canvas.get_width_height()
            image = Image.frombuffer("RGBA", (width, height), fig.canvas.buffer_rgba())
            image.save(path, compress_level=PNG_COMPRESS_LEVEL)
        else:
            fig.savefig(path)
        fig.set_layout_engine("none")  # keep the positions the first draw computed
        paths[suffix] = path
    pyplot().close(fig)
    return [paths[suffix] for suffix in formats]


# --------------------------------------------------------------------------- maps


def snr_color_limits(maps: Sequence[np.ndarray], free: np.ndarray) -> tuple[float, float, str]:
    """Colour limits [dB] and the colour bar's ``extend`` for SNR maps over the free cells.

    From the :data:`SNR_LOW_PERCENTILE` percentile to the maximum of the finite free values,
    rounded out to :data:`SNR_STEP_DB`; ``extend`` is ``"min"``, ``"max"``, ``"both"`` or
    ``"neither"`` as cells fall below or above the limits.
    """
    values = np.concatenate([np.asarray(m)[free].ravel() for m in maps])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return -SNR_STEP_DB, SNR_STEP_DB, "neither"
    low = np.floor(np.percentile(values, SNR_LOW_PERCENTILE) / SNR_STEP_DB) * SNR_STEP_DB
    high = np.ceil(values.max() / SNR_STEP_DB) * SNR_STEP_DB
    if high - low < 2 * SNR_STEP_DB:
        high = low + 2 * SNR_STEP_DB
    below, above = values.min() < low, values.max() > high
    extend = {(True, True): "both", (True, False): "min", (False, True): "max"}
    return float(low), float(high), extend.get((below, above), "neither")


@dataclass(frozen=True)
class RoomLayout:
    """Sizes of the map panels for a room of the given aspect ratio (height / width)."""

    aspect: float

    @property
    def stacked(self) -> bool:
        """A wide room: maps in full-width rows, one above the other."""
        return self.aspect < WIDE_ROOM_ASPECT

    @property
    def tall(self) -> bool:
        """A tall room: maps side by side in one row."""
        return self.aspect > TALL_ROOM_ASPECT

    @property
    def map_size_in(self) -> tuple[float, float]:
        """(width, height) of one map panel [in]."""
        if self.stacked:
            width = FULL_WIDTH_IN - 1.6
            return width, max(1.2, width * self.aspect)
        if self.tall:
            height = 1.6 * PANEL_HEIGHT_IN
            return max(height / self.aspect, 2.0), min(height, 3.0 * PANEL_HEIGHT_IN)
        return PANEL_HEIGHT_IN / self.aspect, PANEL_HEIGHT_IN


def room_layout(ctx) -> RoomLayout:
    """Panel sizes for the room of `ctx` (see :data:`WIDE_ROOM_ASPECT`)."""
    width, height = ctx.workspace.size_m
    return RoomLayout(height / width)


def draw_obstacles(ax, cfg) -> None:
    """Filled obstacle outlines from the scenario's exact shapes."""
    from matplotlib.patches import Circle, Polygon

    from hpfcan.scenario.config import CircleObstacle
    from hpfcan.scenario.geometry import polygon_vertices

    for shape in cfg.workspace.obstacles:
        if isinstance(shape, CircleObstacle):
            ax.add_patch(Circle(shape.center_m, shape.radius_m, zorder=3, **OBSTACLE_STYLE))
        else:
            ax.add_patch(Polygon(polygon_vertices(shape), closed=True, zorder=3, **OBSTACLE_STYLE))


def _halo(width: float, color: str = "white"):
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=width, foreground=color)]


def _dcz_contour_style() -> dict:
    """White dashes on a black line: visible on every colour of the map and in a legend."""
    return {"color": "white", "linestyle": (0, (3, 2)), "linewidth": 0.9}


def draw_snr_map(
    ax,
    ctx,
    snr_db: np.ndarray,
    title: str,
    limits: tuple[float, float, str] | None = None,
    dcz_contour: bool = True,
    cmap: str = "viridis",
):
    """SNR map [dB] over the room with obstacles, the BS and (dashed) the DCZ boundary."""
    width, height = ctx.workspace.size_m
    free = ~ctx.workspace.blocked
    low, high, _ = limits or snr_color_limits([snr_db], free)
    shown = np.where(free, snr_db, np.nan)
    image = ax.imshow(
        shown,
        origin="lower",
        extent=(0, width, 0, height),
        cmap=cmap,
        vmin=low,
        vmax=high,
        interpolation="nearest",
    )
    if dcz_contour and np.nanmin(shown) <= ctx.cfg.planner.dcz_threshold_db < np.nanmax(shown):
        style = _dcz_contour_style()
        contour = ax.contour(
            ctx.workspace.x_m,
            ctx.workspace.y_m,
            shown,
            levels=[ctx.cfg.planner.dcz_threshold_db],
            colors=style["color"],
            linewidths=style["linewidth"],
            linestyles=[style["linestyle"]],
        )
        contour.set_path_effects(_halo(2.0, "black"))
    draw_obstacles(ax, ctx.cfg)
    ax.plot(
        *ctx.cfg.base_station.position_m,
        marker="^",
        color="white",
        markeredgecolor="black",
        markersize=10,
        zorder=7,
        clip_on=False,
        linestyle="none",
    )
    ax.set_xlim(0, width)
    ax.set_ylim(0, height)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return image


#: Width of a colour bar [in] and the share of its maps' height it spans.
COLORBAR_WIDTH_IN = 0.14
COLORBAR_SPAN = 0.8


def _map_colorbar(fig, image, axes, extend: str, label: str, maps_w_in: float, maps_h_in: float):
    """A colour bar beside `axes` (maps_w_in wide, maps_h_in tall together) of fixed width."""
    return fig.colorbar(
        image,
        ax=axes,
        label=label,
        extend=extend,
        pad=0.02,
        fraction=COLORBAR_WIDTH_IN / maps_w_in,
        aspect=COLORBAR_SPAN * maps_h_in / COLORBAR_WIDTH_IN,
    )


def _mark_start_goal(ax, pair) -> None:
    ax.plot(*pair.start_m, "o", color="white", markeredgecolor="black", markersize=8, zorder=8)
    ax.plot(*pair.goal_m, "*", color="yellow", markeredgecolor="black", markersize=13, zorder=8)


def _marker_handles(threshold_db: float, contour: bool = True, pair: bool = True) -> list:
    """Legend proxies of the map decorations: BS, start and goal, obstacle, DCZ boundary."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [
        Line2D(
            [],
            [],
            marker="^",
            color="white",
            markeredgecolor="black",
            markersize=9,
            linestyle="none",
            label="base station",
        ),
        Patch(label="obstacle", **OBSTACLE_STYLE),
    ]
    if pair:
        handles[1:1] = [
            Line2D(
                [],
                [],
                marker="o",
                color="white",
                markeredgecolor="black",
                markersize=7,
                linestyle="none",
                label="start",
            ),
            Line2D(
                [],
                [],
                marker="*",
                color="yellow",
                markeredgecolor="black",
                markersize=11,
                linestyle="none",
                label="goal",
            ),
        ]
    if contour:
        line = Line2D(
            [], [], label=f"DCZ boundary (SNR = {threshold_db:g} dB)", **_dcz_contour_style()
        )
        line.set_path_effects(_halo(2.0, "black"))
        handles.append(line)
    return handles


def _path_line(ax, xy_m: np.ndarray, style: LineStyle, **extra):
    line = ax.plot(*xy_m.T, **style.kwargs(**extra))[0]
    line.set_path_effects(_halo(style.linewidth + 1.8))
    return line


def _reached(result) -> bool:
    return result.status == "reached"


def _method_label(method: str, result) -> str:
    name = LABELS.get(method, method)
    if not _reached(result):
        return f"{name}: {result.status}, no result (not drawn)"
    m = result.metrics
    return f"{name}: mean {m['mean_snr_db']:.1f} dB, DCZ {100 * m['dcz_fraction']:.0f} %"


def _legend_cell(fig, spec, handles, ncol: int = 1):
    ax = fig.add_subplot(spec)
    ax.axis("off")
    ax.legend(handles=handles, loc="center", ncol=ncol, frameon=False, handlelength=3.2)
    return ax


# ------------------------------------------------------------------------ solve figures


def solve_figure(ctx, pair):
    """The paper's Fig. 3 for one pair: paths on the SNR map, SNR along them, paths from S."""
    from matplotlib.lines import Line2D

    plt = pyplot()
    layout = room_layout(ctx)
    map_w, map_h = layout.map_size_in
    threshold = ctx.cfg.planner.dcz_threshold_db
    plan_map = ctx.channel.planning_snr_db("reference")
    limits = snr_color_limits([plan_map], ~ctx.workspace.blocked)
    if layout.stacked:
        fig = plt.figure(figsize=(FULL_WIDTH_IN, 2 * map_h + 1.6 + 3.0 + 1.8), layout="constrained")
        grid = fig.add_gridspec(4, 1, height_ratios=[map_h + 0.8, map_h + 0.8, 3.0, 1.8])
        ax_map, ax_s = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
        ax_snr, legend_spec, ncol = fig.add_subplot(grid[2]), grid[3], 2
    elif layout.tall:
        plot_w = 4.6
        fig = plt.figure(figsize=(2 * map_w + 1.6 + plot_w, map_h + 0.8), layout="constrained")
        grid = fig.add_gridspec(2, 3, width_ratios=[map_w, map_w, plot_w])
        ax_map, ax_s = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[:, 1])
        ax_snr, legend_spec, ncol = fig.add_subplot(grid[0, 2]), grid[1, 2], 1
    else:
        plot_w = 4.6
        fig = plt.figure(figsize=(map_w + 1.0 + plot_w, 2 * map_h + 0.6), layout="constrained")
        grid = fig.add_gridspec(2, 2, width_ratios=[map_w, plot_w])
        ax_map, ax_s = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
        ax_snr, legend_spec, ncol = fig.add_subplot(grid[0, 1]), grid[1, 1], 1
    cbar_w, cbar_h = (2 * map_w, map_h) if layout.tall else (map_w, 2 * map_h)

    title = "paths on the SNR map"
    if ctx.channel.plan_map == "local_mean":
        title = "paths on the local-mean SNR"
    image = draw_snr_map(ax_map, ctx, plan_map, title, limits)
    handles = []
    for method, result in pair.methods.items():
        style = method_style(method)
        label = _method_label(method, result)
        if not _reached(result):
            handles.append(Line2D([], [], label=label, **style.kwargs()))
            continue
        if result.snr_kind != "zf":  # a ZF method shares its planner's path
            _path_line(ax_map, result.xy_m, style)
        handles.append(ax_snr.plot(result.s_m, result.snr_db, label=label, **style.kwargs())[0])
    _mark_start_goal(ax_map, pair)
    handles.append(
        ax_snr.axhline(
            threshold,
            color="green",
            linestyle=":",
            linewidth=1.5,
            label=f"DCZ threshold eps_D = {threshold:g} dB",
        )
    )
    ax_snr.set_xlabel("arc length along the path s [m]")
    ax_snr.set_ylabel("instantaneous SNR [dB]")
    ax_snr.set_title("SNR along the paths")
    ax_snr.grid(alpha=0.3)

    draw_snr_map(ax_s, ctx, plan_map, "aware paths from points of S", limits, dcz_contour=False)
    aware = pair.planners["aware"]
    step = max(1, len(aware.candidates) // 12)
    for path in aware.candidates[::step]:
        if path.status != "start_blocked":
            ax_s.plot(*path.xy_m.T, color="white", linewidth=0.9, alpha=0.9, zorder=4)
    if _reached(aware.trajectory):
        _path_line(ax_s, aware.trajectory.xy_m, METHOD_STYLES["aware"])
    _mark_start_goal(ax_s, pair)
    other = Line2D([], [], color="white", linewidth=0.9, label="aware path from another point of S")
    other.set_path_effects(_halo(1.8, "0.4"))
    _map_colorbar(
        fig, image, [ax_map, ax_s], limits[2], "SNR, reference antenna [dB]", cbar_w, cbar_h
    )
    _legend_cell(fig, legend_spec, [*handles, other, *_marker_handles(threshold)], ncol)
    return fig


def start_circle_figure(candidates, title: str):
    """The paper's Fig. 4 view: rho on S and the Upsilon of the path each point starts.

    `candidates` is the table of ``candidates.parquet`` (one row per planner and point of S).
    rho is drawn relative to each planner's maximum (aware and blind rho differ by orders of
    magnitude); Upsilon only for paths that reached the goal.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(FULL_WIDTH_IN, 4.4), layout="constrained")
    ax_rho, ax_ups = fig.subplots(1, 2)
    handles = []
    for planner, rows in candidates.groupby("planner", sort=False):
        rows = rows.sort_values("start_angle_deg")
        style = METHOD_STYLES.get(planner, _FALLBACK_STYLE)
        angle = rows["start_angle_deg"].to_numpy()
        rho = rows["rho_start"].to_numpy(float)
        rho_max = np.nanmax(rho) if np.isfinite(rho).any() else np.nan
        chosen = rows["chosen"].to_numpy(bool)
        reached = (rows["status"] == "reached").to_numpy()
        ups = np.where(reached, rows.get("upsilon", np.nan), np.nan).astype(float)
        handles.append(
            ax_rho.plot(
                angle,
                rho / rho_max,
                marker="o",
                markersize=2.5,
                color=style.color,
                linewidth=1.4,
                label=f"{planner}: rho on S (max {rho_max:.3g} 1/m)",
            )[0]
        )
        ax_ups.plot(angle, ups, marker="o", markersize=2.5, color=style.color, linewidth=1.4)
        if chosen.any():
            handles.append(
                ax_ups.plot(
                    angle[chosen],
                    ups[chosen],
                    marker="*",
                    markersize=13,
                    color=style.color,
                    markeredgecolor="black",
                    linestyle="none",
                    label=f"{planner}: chosen point (max rho)",
                )[0]
            )
            ax_rho.plot(
                angle[chosen],
                rho[chosen] / rho_max,
                marker="*",
                markersize=13,
                color=style.color,
                markeredgecolor="black",
                linestyle="none",
            )
        if np.isfinite(ups).any():
            best = int(np.nanargmin(ups))
            handles.append(
                ax_ups.plot(
                    angle[best],
                    ups[best],
                    marker="v",
                    markersize=8,
                    color="white",
                    markeredgecolor=style.color,
                    markeredgewidth=1.6,
                    linestyle="none",
                    label=f"{planner}: least Upsilon on S ({ups[best]:.4g})",
                )[0]
            )
        failed = int((~reached & (rows["status"] != "start_blocked")).sum())
        if failed:
            handles[-1].set_label(handles[-1].get_label() + f"; {failed} paths failed")
    for ax in (ax_rho, ax_ups):
        ax.set_xlabel("angle of the point on S [deg]")
        ax.set_xlim(0, 360)
        ax.set_xticks(range(0, 361, 60))
        ax.grid(alpha=0.3)
    ax_rho.set_ylabel("rho / max rho on S")
    ax_rho.set_title("rho = gamma |grad phi| on the start circle S")
    ax_ups.set_ylabel("Upsilon of the path [m / (bit/s/Hz)]")
    ax_ups.set_yscale("log")
    ax_ups.set_title("Upsilon of the path started there (reached paths)")
    fig.legend(handles=handles, loc="outside lower center", ncol=2, frameon=False)
    fig.suptitle(title)
    return fig


#: Widest a row of maps may be [in]; wider rows are scaled down.
MAX_ROW_WIDTH_IN = 13.0


def _row_map_size_in(layout: RoomLayout, panels: int, extra_w: float = 1.1):
    """(width, height) of each of `panels` maps in one row, the row fitting MAX_ROW_WIDTH_IN."""
    map_w, map_h = layout.map_size_in
    if layout.stacked:
        return map_w, map_h
    scale = min(1.0, (MAX_ROW_WIDTH_IN - extra_w * panels) / (panels * map_w))
    return map_w * scale, map_h * scale


def _map_grid(plt, layout: RoomLayout, panels: int, extra_w: float = 1.1):
    """A figure with `panels` map axes side by side (or stacked for a wide room)."""
    map_w, map_h = _row_map_size_in(layout, panels, extra_w)
    if layout.stacked:
        fig = plt.figure(
            figsize=(FULL_WIDTH_IN, panels * (map_h + 0.7) + 0.3), layout="constrained"
        )
        axes = fig.subplots(panels, 1, squeeze=False)[:, 0]
    else:
        fig = plt.figure(figsize=(panels * (map_w + extra_w), map_h + 1.0), layout="constrained")
        axes = fig.subplots(1, panels, squeeze=False)[0]
    return fig, list(axes)


def channel_figure(ctx):
    """The channel maps: reference-antenna SNR, ZF SNR, and the obstacles crossed by the BS ray.

    A map from outside (``channel.model: file``) shows only what it holds: no wall count, and
    no ZF map without per-antenna columns.
    """
    plt = pyplot()
    channel = ctx.channel
    outside = ctx.cfg.channel.model == "file"
    panels = 1 + channel.has_zf + (not outside)
    fig, axes = _map_grid(plt, room_layout(ctx), panels)
    maps = [channel.snr_db, *([channel.snr_zf_db] if channel.has_zf else [])]
    limits = snr_color_limits(maps, ~ctx.workspace.blocked)
    image = draw_snr_map(axes[0], ctx, channel.snr_db, "SNR, reference antenna", limits)
    snr_axes = [axes[0]]
    if channel.has_zf:
        draw_snr_map(axes[1], ctx, channel.snr_zf_db, "SNR, ZF beamforming (eq. 20)", limits)
        snr_axes.append(axes[1])
    layout = room_layout(ctx)
    map_w, map_h = _row_map_size_in(layout, panels)
    stacked = layout.stacked
    _map_colorbar(
        fig,
        image,
        snr_axes,
        limits[2],
        "SNR [dB]",
        map_w * (1 if stacked else len(snr_axes)),
        map_h * (len(snr_axes) if stacked else 1),
    )
    if not outside:
        ax = axes[-1]
        width, height = ctx.workspace.size_m
        walls = np.where(ctx.workspace.blocked, np.nan, channel.walls.astype(float))
        top = max(1, int(np.nanmax(walls)))
        wall_image = ax.imshow(
            walls,
            origin="lower",
            extent=(0, width, 0, height),
            cmap=plt.get_cmap("magma_r", top + 1),
            vmin=-0.5,
            vmax=top + 0.5,
            interpolation="nearest",
        )
        draw_obstacles(ax, ctx.cfg)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title("obstacles crossed by the BS ray (0 = LOS)")
        bar = _map_colorbar(fig, wall_image, ax, "neither", "crossed obstacles", map_w, map_h)
        bar.set_ticks(range(top + 1))
    fig.legend(
        handles=_marker_handles(ctx.cfg.planner.dcz_threshold_db, pair=False),
        loc="outside lower center",
        ncol=3,
        frameon=False,
    )
    return fig


def _truncated(cmap_name: str, top: float):
    from matplotlib.colors import ListedColormap

    plt = pyplot()
    return ListedColormap(plt.get_cmap(cmap_name)(np.linspace(0.0, top, 256)))


def robot_figure(ctx, pair):
    """The paper's Fig. 8: the robot's realised trajectory over the map and its signals.

    The map is drawn in grey so that the speed colours of the trajectory stay readable.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    plt = pyplot()
    run = pair.extras["aware_robot"]
    limits = ctx.cfg.robot
    layout = room_layout(ctx)
    map_w, map_h = layout.map_size_in
    if layout.stacked:
        fig = plt.figure(figsize=(FULL_WIDTH_IN, map_h + 2.4 + 5.0), layout="constrained")
        left, right = fig.subfigures(2, 1, height_ratios=[map_h + 2.4, 5.0])
    else:
        fig = plt.figure(figsize=(map_w + 1.8 + 5.2, max(map_h + 2.4, 6.4)), layout="constrained")
        left, right = fig.subfigures(1, 2, width_ratios=[map_w + 1.8, 5.2])
    ax_map = left.subplots()
    axes = right.subplots(4, 1, sharex=True)
    snr = ctx.channel.snr_db
    snr_limits = snr_color_limits([snr], ~ctx.workspace.blocked)
    image = draw_snr_map(
        ax_map,
        ctx,
        snr,
        f"robot on the aware field: {run.status} in {run.duration_s:.1f} s",
        snr_limits,
        cmap="Greys_r",
    )
    planned = pair.planners["aware"].trajectory
    planned_line = ax_map.plot(
        *planned.xy_m.T, color="white", linewidth=1.0, linestyle="--", zorder=4
    )[0]
    planned_line.set_path_effects(_halo(2.2, "black"))
    xy = run.xy_m
    speed_cmap = _truncated("plasma", 0.85)
    if len(xy) > 1:
        ax_map.plot(*xy.T, color="black", linewidth=4.2, zorder=5, solid_capstyle="round")
        trail = LineCollection(
            np.stack([xy[:-1], xy[1:]], axis=1), cmap=speed_cmap, linewidths=2.6, zorder=6
        )
        trail.set_array(run.column("v_m_s")[:-1])
        trail.set_clim(0.0, limits.max_speed_m_s)
        ax_map.add_collection(trail)
        left.colorbar(
            trail, ax=ax_map, label="robot speed v [m/s]", fraction=0.05, aspect=30, pad=0.02
        )
    _mark_start_goal(ax_map, pair)
    left.colorbar(
        image,
        ax=ax_map,
        label="SNR, reference antenna [dB]",
        extend=snr_limits[2],
        location="bottom",
        fraction=0.05,
        aspect=40,
        pad=0.02,
    )
    planned_handle = Line2D(
        [], [], color="white", linewidth=1.0, linestyle="--", label="planned streamline (eq. 10)"
    )
    planned_handle.set_path_effects(_halo(2.2, "black"))
    realised = Line2D(
        [], [], color=speed_cmap(0.7), linewidth=2.6, label="realised trajectory (colour: speed)"
    )
    realised.set_path_effects(_halo(4.2, "black"))
    left.legend(
        handles=[planned_handle, realised, *_marker_handles(ctx.cfg.planner.dcz_threshold_db)],
        loc="outside lower center",
        ncol=2,
        frameon=False,
    )

    t = run.t_s
    signals = (
        ("u_rad_s", "turn rate", "u [rad/s]", limits.max_turn_rate_rad_s),
        ("a_m_s2", "acceleration", "a [m/s$^2$]", limits.max_accel_m_s2),
        ("v_m_s", "speed", "v [m/s]", limits.max_speed_m_s),
        ("theta_rad", "heading", "$\\theta$ [rad]", None),
    )
    for ax, (column, name, label, bound) in zip(axes, signals, strict=True):
        drawstyle = "steps-post" if column in ("u_rad_s", "a_m_s2") else "default"
        handles = ax.plot(
            t,
            run.column(column),
            color="#6a3d9a",
            linewidth=1.1,
            drawstyle=drawstyle,
            label=f"{name} {label.split(' [')[0]}",
        )
        if column == "v_m_s":
            handles += ax.plot(
                t,
                run.column("v_desired_m_s"),
                color="#ff7f00",
                linewidth=1.0,
                linestyle=":",
                label="desired speed $v_d$",
            )
        if bound is not None:
            low = 0.0 if column == "v_m_s" else -bound
            for level in (low, bound):
                ax.axhline(level, color="grey", linestyle="--", linewidth=0.8)
            handles.append(
                Line2D([], [], color="grey", linestyle="--", linewidth=0.8, label="limit")
            )
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(
            handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False
        )
    axes[-1].set_xlabel("time t [s]")
    right.suptitle(f"control signals (Law A, dt = {run.control_period_s:g} s)")
    return fig


def geodesic_figure(ctx, pair):
    """The least-Upsilon geodesic against the HPF paths: map and Upsilon along the path."""
    from matplotlib.lines import Line2D

    plt = pyplot()
    geodesic = pair.extras["geodesic"]
    layout = room_layout(ctx)
    map_w, map_h = layout.map_size_in
    if layout.stacked:
        fig = plt.figure(figsize=(FULL_WIDTH_IN, map_h + 1.0 + 3.4 + 1.2), layout="constrained")
        ax_map, ax_ups = fig.subplots(2, 1, height_ratios=[map_h + 1.0, 3.4])
    else:
        fig = plt.figure(figsize=(map_w + 1.2 + 5.0, map_h + 1.6), layout="constrained")
        ax_map, ax_ups = fig.subplots(1, 2, width_ratios=[map_w + 1.2, 5.0])
    metric = "eta" if geodesic.metric == "eta" else "gamma"
    snr = ctx.channel.snr_db
    limits = snr_color_limits([snr], ~ctx.workspace.blocked)
    image = draw_snr_map(
        ax_map, ctx, snr, f"geodesic of the metric 1/{metric}", limits, dcz_contour=False
    )
    width, height = ctx.workspace.size_m
    rows, cols = geodesic.T.shape  # the march's (refined) grid
    finite = np.isfinite(geodesic.T)
    if finite.sum() > 4:
        ax_map.contour(
            (np.arange(cols) + 0.5) * width / cols,
            (np.arange(rows) + 0.5) * height / rows,
            geodesic.T,
            levels=12,
            colors="white",
            linewidths=0.5,
            alpha=0.7,
        )
    column = "upsilon" if metric == "eta" else "upsilon_gamma"
    handles = []
    for method in [m for m in ("blind", "aware", "geodesic") if m in pair.methods]:
        result = pair.methods[method]
        style = method_style(method)
        if not _reached(result):
            handles.append(
                Line2D(
                    [], [], label=f"{LABELS[method]}: {result.status}, no result", **style.kwargs()
                )
            )
            continue
        _path_line(ax_map, result.xy_m, style)
        gamma = 10.0 ** (result.snr_db / 10.0)
        cost = 1.0 / np.log2(1.0 + gamma) if metric == "eta" else 1.0 / gamma
        running = np.concatenate(
            [[0.0], np.cumsum(0.5 * (cost[1:] + cost[:-1]) * np.diff(result.s_m))]
        )
        handles += ax_ups.plot(
            result.s_m,
            running,
            label=f"{LABELS[method]}: Upsilon {result.metrics[column]:.4g}",
            **style.kwargs(),
        )
    _mark_start_goal(ax_map, pair)
    level = Line2D([], [], color="white", linewidth=0.5, label="level lines of the travel cost T")
    level.set_path_effects(_halo(1.5, "0.3"))
    _map_colorbar(fig, image, ax_map, limits[2], "SNR, reference antenna [dB]", map_w, map_h)
    unit = "m/(bit/s/Hz)" if metric == "eta" else "m"
    ax_ups.set_xlabel("arc length along the path s [m]")
    ax_ups.set_ylabel(f"running Upsilon [{unit}]")
    ax_ups.set_yscale("symlog", linthresh=1.0)
    ax_ups.set_title(f"Upsilon along each path (fast marching: {geodesic.travel_time:.4g})")
    ax_ups.grid(alpha=0.3)
    fig.legend(
        handles=[*handles, level, *_marker_handles(0.0, contour=False)],
        loc="outside lower center",
        ncol=3,
        frameon=False,
    )
    return fig
