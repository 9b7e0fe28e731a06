"""Figures for people: every function returns a matplotlib Figure; :func:`save_figure` writes it.

matplotlib is imported only by the figure modules of :mod:`hpfcan.output` (this one,
:mod:`.sheet`, the team and prediction figures), and only when a figure is made: a run with
``--figures none`` never imports it.

House rules, shared by every figure:

- **Every method visible.** Each method has one style (:data:`METHOD_STYLES`: colour, dash,
  width, draw order) used on the maps and in the line plots alike; thin styles are drawn over
  thick ones (``aware_robot``, dotted, over ``aware``, solid), and paths on a map get a white
  halo so that they stand out on any colour of the SNR scale.
- **Every line in a legend**, the DCZ contour and the obstacles included (one legend per
  figure, in a cell or row of its own, so it never covers an axis label). A method whose path
  did not reach the goal has a legend entry with its status and is not drawn.
- **The colour scale comes from the map** (:func:`snr_color_limits`): from the 1st percentile to
  the maximum of the free cells, rounded out to 5 dB, with extend arrows on the colour bar when
  cells lie beyond it.
- **Layouts follow the room's aspect ratio** (:func:`room_layout`): maps side by side with the
  line plots for rooms up to about twice as wide as tall, stacked in full-width rows beyond.
  The solve figures place every panel at fixed positions in inches
  (:class:`~hpfcan.output.sheet.Sheet`), so no layout engine runs and each is drawn once.
- **Cheap to draw**: one artist per map image, per obstacle set and per bundle of S paths; no
  mathtext; the cyclic garbage collector paused while a figure is made
  (:func:`without_cyclic_gc`).
"""

from __future__ import annotations

import functools
import gc
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hpfcan.output.sheet import (
    AXIS_BOTTOM_IN,
    COLORBAR_GAP_IN,
    COLORBAR_LABELS_IN,
    COLORBAR_WIDTH_IN,
    EDGE_IN,
    MAP_LEFT_IN,
    PLOT_LEFT_IN,
    SUPTITLE_IN,
    TITLE_IN,
)

__all__ = [
    "FIGURE_FORMATS",
    "DEFAULT_FORMATS",
    "figure_formats",
    "parse_figure_formats",
    "METHOD_STYLES",
    "COLORS",
    "LABELS",
    "pyplot",
    "load_matplotlib",
    "save_figure",
    "snr_color_limits",
    "room_layout",
    "draw_obstacles",
    "draw_snr_map",
    "solve_figure",
    "start_circle_figure",
    "channel_figure",
    "robot_figure",
    "geodesic_figure",
    "snr_distribution_figure",
    "paired_figure",
]

#: File formats :func:`save_figure` can write.
FIGURE_FORMATS = ("png", "pdf")
#: What `hpfcan solve` writes unless told otherwise: PNG only, since drawing each figure twice
#: doubles their cost (``--figures png,pdf`` for both).
DEFAULT_FORMATS = ("png",)
#: Resolution of PNG files [dots per inch]: sharp on screen, a 10 in figure is 1500 px wide.
PNG_DPI = 150
#: Rounding step of the SNR colour limits [dB] and the percentile the lower limit starts from.
SNR_STEP_DB = 5.0
SNR_LOW_PERCENTILE = 1.0
#: Rooms with height / width below this are drawn with full-width stacked maps, rooms above
#: TALL_ROOM_ASPECT with the maps in one row.
WIDE_ROOM_ASPECT = 0.5
TALL_ROOM_ASPECT = 1.3
#: Maps and line plots in a side-by-side layout are this tall [in].
PANEL_HEIGHT_IN = 3.2
#: Width of a full-width figure [in].
FULL_WIDTH_IN = 10.0


def parse_figure_formats(text: str) -> tuple[str, ...]:
    """``"png"``, ``"pdf"``, ``"png,pdf"`` or ``"none"`` as a tuple of formats (ValueError else)."""
    words = [w.strip().lower() for w in text.split(",") if w.strip()]
    if words == ["none"]:
        return ()
    unknown = [w for w in words if w not in FIGURE_FORMATS]
    if not words or unknown:
        raise ValueError(
            f"{text!r}: use png, pdf, png,pdf or none (unknown: {', '.join(unknown) or 'empty'})"
        )
    return tuple(dict.fromkeys(words))


def figure_formats(figures: bool | str | Sequence[str]) -> tuple[str, ...]:
    """Formats from a flag (True: :data:`DEFAULT_FORMATS`, False: none), a string or a list."""
    if isinstance(figures, bool):
        return DEFAULT_FORMATS if figures else ()
    if isinstance(figures, str):
        return parse_figure_formats(figures)
    return parse_figure_formats(",".join(figures)) if figures else ()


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
#: Cells of a robot map that are not known to be free (they block the robot, not the radio).
UNKNOWN_STYLE = {"facecolor": "#f2f2f2", "edgecolor": "0.45", "hatch": "////", "linewidth": 0.5}


def without_cyclic_gc(make):
    """Run `make` with Python's cyclic garbage collector paused (restored on return).

    Building and drawing a figure allocates some 10^5 short-lived objects; each allocation
    burst triggers collections, and the full ones traverse every object a solve holds (its
    tables, maps, paths). Paused, the figures cost about a fifth less CPU. A figure's own
    reference cycles are freed by the first collection after `make` returns.
    """

    @functools.wraps(make)
    def paused(*args, **kwargs):
        enabled = gc.isenabled()
        gc.disable()
        try:
            return make(*args, **kwargs)
        finally:
            if enabled:
                gc.enable()

    return paused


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


def load_matplotlib(formats: Sequence[str] = ()) -> None:
    """Import every matplotlib module the figures use and load the default font, so that
    processes forked afterwards (:mod:`hpfcan.output.forked`) start drawing at once; `hpfcan
    solve` has its zygote run it while the solve computes. With ``"pdf"`` in `formats` also
    the PDF backend (some 0.08 s, else paid by the first PDF each drawing process writes)."""
    pyplot()  # the Agg backend and the project's font sizes
    import matplotlib.collections  # noqa: F401 - what the figures import when drawn
    import matplotlib.colorbar  # noqa: F401
    import matplotlib.contour  # noqa: F401
    import matplotlib.patheffects  # noqa: F401
    import matplotlib.ticker  # noqa: F401
    from matplotlib import font_manager

    if "pdf" in formats:
        import matplotlib.backends.backend_pdf  # noqa: F401
    font_manager.get_font(font_manager.findfont(font_manager.FontProperties()))


#: PDF metadata: no creation date, so that the same figure is the same bytes on every run.
PDF_METADATA = {"CreationDate": None}


@without_cyclic_gc
def save_figure(
    fig, path_without_suffix: str | Path, formats: Sequence[str] = ("pdf", "png")
) -> list[Path]:
    """Write `fig` in each of `formats` (:data:`FIGURE_FORMATS`); return the paths, in order.

    The figure is laid out and drawn once: a PNG is the Agg canvas of that one draw (at
    :data:`PNG_DPI`, written by :func:`hpfcan.output.png.write_png`), and a PDF reuses the
    layout it computed. Each file is written under a temporary name beside it and renamed
    into place, so no half-written figure is ever left.
    """
    from hpfcan.output.png import write_png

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
            pixels = np.asarray(fig.canvas.buffer_rgba())
            _write_atomic(path, lambda tmp, pixels=pixels: write_png(tmp, pixels, PNG_DPI))
        else:
            _write_atomic(path, lambda tmp: fig.savefig(tmp, format="pdf", metadata=PDF_METADATA))
        fig.set_layout_engine("none")  # keep the positions the first draw computed
        paths[suffix] = path
    pyplot().close(fig)
    return [paths[suffix] for suffix in formats]


def _write_atomic(path: Path, write) -> None:
    """`write(tmp)` a hidden file beside `path`, then rename it to `path` (removed on error)."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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


def _draw_cells(ax, mask: np.ndarray, resolution_m: float, style: dict) -> None:
    """Filled outlines of the cells of `mask` (iy = 0 at the bottom): contours at 1/2 of the
    cell-centred mask, padded with empty cells, run along the cell edges, so walls one cell
    thick stay visible at any print size (an image of a 1000-cell map would lose them). The
    mask is first split into n x n sub-cells (n up to 4 on small maps), which cuts the
    contour's corners by 1 / (2 n) of a cell only."""
    n = max(1, min(4, 1000 // max(mask.shape)))
    fine = np.repeat(np.repeat(mask, n, axis=0), n, axis=1)
    padded = np.pad(fine.astype(float), 1)
    ny, nx = padded.shape
    x = (np.arange(nx) - 0.5) * resolution_m / n
    y = (np.arange(ny) - 0.5) * resolution_m / n
    fill = {"colors": [style["facecolor"]], "zorder": 3}
    if "hatch" in style:
        fill["hatches"] = [style["hatch"]]
    filled = ax.contourf(x, y, padded, levels=[0.5, 1.5], **fill)
    if "hatch" in style:
        filled.set_edgecolor(style["edgecolor"])
        filled.set_linewidth(0)
    ax.contour(
        x,
        y,
        padded,
        levels=[0.5],
        colors=[style["edgecolor"]],
        linewidths=style["linewidth"],
        zorder=3,
    )


def draw_obstacles(ax, cfg) -> None:
    """Filled obstacle outlines: the scenario's exact shapes as one collection (one artist,
    drawn in one call, no data limits to update: the map's axes limits are the room's), and
    its map's cells (occupied in the obstacle style, unknown hatched)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon

    from hpfcan.scenario.config import CircleObstacle
    from hpfcan.scenario.geometry import polygon_vertices

    occupancy = cfg.workspace.occupancy
    if occupancy is not None:
        if occupancy.unknown.any():
            _draw_cells(ax, occupancy.unknown, occupancy.resolution_m, UNKNOWN_STYLE)
        if occupancy.occupied.any():
            _draw_cells(ax, occupancy.occupied, occupancy.resolution_m, OBSTACLE_STYLE)
    shapes = [
        Circle(shape.center_m, shape.radius_m)
        if isinstance(shape, CircleObstacle)
        else Polygon(polygon_vertices(shape), closed=True)
        for shape in cfg.workspace.obstacles
    ]
    if shapes:
        style = {f"{key}s": value for key, value in OBSTACLE_STYLE.items()}
        ax.add_collection(PatchCollection(shapes, zorder=3, **style), autolim=False)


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
    """SNR map [dB] over the room with obstacles, the BS and (dashed) the DCZ boundary.

    Returns the map's colour scale (a ScalarMappable, for its colour bar). The map is one
    image of RGBA bytes coloured here, cell by cell: matplotlib then only repeats pixels,
    instead of resampling an image of floats and converting every pixel of it to bytes.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    width, height = ctx.workspace.size_m
    free = ~ctx.workspace.blocked
    low, high, _ = limits or snr_color_limits([snr_db], free)
    shown = np.where(free, snr_db, np.nan)
    scale = ScalarMappable(Normalize(low, high), colormaps[cmap])
    ax.imshow(
        scale.to_rgba(np.ma.masked_invalid(shown), bytes=True),
        origin="lower",
        extent=(0, width, 0, height),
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
    ax.set_title(title, y=1.0)  # a fixed place: no search for tick labels above the axes
    return scale


def _sheet(width_in: float):
    """A :class:`~hpfcan.output.sheet.Sheet` at the PNG resolution, with the project's fonts."""
    from hpfcan.output.sheet import Sheet

    pyplot()  # the font sizes
    return Sheet(width_in, PNG_DPI)


def _plain_log_ticks(axis) -> None:
    """Tick labels of a log or symlog `axis` as plain numbers (30, 100, 0.9), not 10^x.

    matplotlib's log formatter decides which minor ticks get a label (more of them over a
    short range); only its number format is replaced. No mathtext: its parser costs about a
    tenth of a second per process.
    """
    from matplotlib.ticker import FuncFormatter, LogFormatter

    class PlainLogFormatter(LogFormatter):
        def __call__(self, value, pos=None):
            return f"{value:g}" if super().__call__(value, pos) else ""

    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False, minor_thresholds=(3.0, 1.0)))


def _map_bar_box(left: float, top: float, span: float) -> tuple[float, float, float, float]:
    """(left, top, width, height) [in] of a vertical colour bar beside maps spanning `span`."""
    return left + COLORBAR_GAP_IN, top + 0.1 * span, COLORBAR_WIDTH_IN, 0.8 * span


def _mark_start_goal(ax, pair) -> None:
    ax.plot(*pair.start_m, "o", color="white", markeredgecolor="black", markersize=8, zorder=8)
    ax.plot(*pair.goal_m, "*", color="yellow", markeredgecolor="black", markersize=13, zorder=8)


def _has_unknown_cells(cfg) -> bool:
    """True when the scenario's map has cells not known to be free (drawn hatched)."""
    occupancy = cfg.workspace.occupancy
    return occupancy is not None and bool(occupancy.unknown.any())


def _marker_handles(
    threshold_db: float, contour: bool = True, pair: bool = True, unknown: bool = False
) -> list:
    """Legend proxies of the map decorations: BS, start and goal, obstacle, the map's unknown
    cells (when `unknown`), DCZ boundary."""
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
    if unknown:
        handles.append(Patch(label="unknown map cell (blocked)", **UNKNOWN_STYLE))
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


# ------------------------------------------------------------------------ solve figures

#: Width of the line plot beside the maps [in] and its height when the maps are tall or stacked.
PLOT_W_IN = 4.6
PLOT_H_IN = 3.0
#: Gap between a colour bar's labels and the next panel, and between map panels in a row [in].
PANEL_GAP_IN = 0.2
#: Vertical gap between a panel's x labels and a legend below it [in].
LEGEND_GAP_IN = 0.1
#: Legend handles long enough to show every dash pattern [font size units].
HANDLE_LENGTH = 3.2


@without_cyclic_gc
def solve_figure(ctx, pair):
    """The paper's Fig. 3 for one pair: paths on the SNR map, SNR along them, paths from S.

    Geometry (:mod:`hpfcan.output.sheet`): the two maps above each other, with one colour bar,
    beside the SNR plot and the legend below it; for a tall room the maps side by side; for a
    wide room full-width rows (maps, SNR plot, legend).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    layout = room_layout(ctx)
    map_w, map_h = layout.map_size_in
    threshold = ctx.cfg.planner.dcz_threshold_db
    plan_map = ctx.channel.planning_snr_db("reference")
    limits = snr_color_limits([plan_map], ~ctx.workspace.blocked)

    x_map, top = EDGE_IN + MAP_LEFT_IN, EDGE_IN + TITLE_IN
    if layout.tall:
        x_s, top_s = x_map + map_w + MAP_LEFT_IN + PANEL_GAP_IN, top
        maps_right, maps_span = x_s + map_w, map_h
    else:
        x_s, top_s = x_map, top + map_h + AXIS_BOTTOM_IN + TITLE_IN
        maps_right, maps_span = x_map + map_w, top_s + map_h - top
    bar = _map_bar_box(maps_right, top, maps_span)
    after_bar = bar[0] + COLORBAR_WIDTH_IN + COLORBAR_LABELS_IN + PANEL_GAP_IN
    if layout.stacked:
        snr_box = (EDGE_IN + PLOT_LEFT_IN, top_s + map_h + AXIS_BOTTOM_IN + TITLE_IN)
        snr_box += (maps_right - snr_box[0], PLOT_H_IN)
        legend_at, ncol = {"x": None, "loc": "upper center"}, 2
    else:
        height = PLOT_H_IN if layout.tall else map_h
        snr_box = (after_bar + PLOT_LEFT_IN, top, PLOT_W_IN, height)
        legend_at, ncol = {"x": after_bar + 0.3, "loc": "upper left"}, 1
    sheet = _sheet(snr_box[0] + snr_box[2] + EDGE_IN)
    ax_map = sheet.axes(x_map, top, map_w, map_h)
    ax_s = sheet.axes(x_s, top_s, map_w, map_h)
    ax_snr = sheet.axes(*snr_box)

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
    ax_snr.set_title("SNR along the paths", y=1.0)
    ax_snr.grid(alpha=0.3)

    draw_snr_map(ax_s, ctx, plan_map, "aware paths from points of S", limits, dcz_contour=False)
    aware = pair.planners["aware"]
    step = max(1, len(aware.candidates) // 12)
    others = [p.xy_m for p in aware.candidates[::step] if p.status != "start_blocked"]
    ax_s.add_collection(LineCollection(others, colors="white", linewidths=0.9, alpha=0.9, zorder=4))
    if _reached(aware.trajectory):
        _path_line(ax_s, aware.trajectory.xy_m, METHOD_STYLES["aware"])
    _mark_start_goal(ax_s, pair)
    other = Line2D([], [], color="white", linewidth=0.9, label="aware path from another point of S")
    other.set_path_effects(_halo(1.8, "0.4"))
    sheet.colorbar(image, *bar, label="SNR, reference antenna [dB]", extend=limits[2])
    sheet.legend(
        [*handles, other, *_marker_handles(threshold, unknown=_has_unknown_cells(ctx.cfg))],
        top=snr_box[1] + snr_box[3] + AXIS_BOTTOM_IN + LEGEND_GAP_IN,
        ncol=ncol,
        handlelength=HANDLE_LENGTH,
        **legend_at,
    )
    return sheet.finish()


#: The Upsilon axis of the start-circle figure is logarithmic when Upsilon spans more than this
#: ratio (linear ticks say more within a decade).
UPSILON_LOG_RATIO = 10.0


@without_cyclic_gc
def start_circle_figure(candidates, title: str):
    """The paper's Fig. 4 view: rho on S and the Upsilon of the path each point starts.

    `candidates` is the table of ``candidates.parquet`` (one row per planner and point of S).
    rho is drawn relative to each planner's maximum (aware and blind rho differ by orders of
    magnitude); Upsilon only for paths that reached the goal.
    """
    plot_w, plot_h = 3.9, 3.0
    top = EDGE_IN + SUPTITLE_IN + TITLE_IN
    x_rho = EDGE_IN + PLOT_LEFT_IN
    x_ups = x_rho + plot_w + PANEL_GAP_IN + PLOT_LEFT_IN
    sheet = _sheet(x_ups + plot_w + EDGE_IN)
    ax_rho = sheet.axes(x_rho, top, plot_w, plot_h)
    ax_ups = sheet.axes(x_ups, top, plot_w, plot_h)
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
                    clip_on=False,  # a point at 0 or 360 deg sits on the axes' edge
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
                clip_on=False,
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
                    clip_on=False,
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
    ax_rho.set_title("rho = gamma |grad phi| on the start circle S", y=1.0)
    ax_ups.set_ylabel("Upsilon of the path [m / (bit/s/Hz)]")
    drawn = np.concatenate([[np.nan], *(line.get_ydata() for line in ax_ups.get_lines())])
    if np.nanmax(drawn, initial=0) > UPSILON_LOG_RATIO * np.nanmin(drawn, initial=np.inf) > 0:
        ax_ups.set_yscale("log")  # Upsilon over S spans decades
        _plain_log_ticks(ax_ups.yaxis)
    ax_ups.set_title("Upsilon of the path started there (reached paths)", y=1.0)
    sheet.legend(handles, top=top + plot_h + AXIS_BOTTOM_IN + LEGEND_GAP_IN, ncol=2)
    sheet.suptitle(title)
    return sheet.finish()


#: Widest a row of maps may be [in]; wider rows are scaled down.
MAX_ROW_WIDTH_IN = 13.0
#: Width a colour bar takes beside its map, its labels and the gap to the next panel [in].
_BAR_IN = COLORBAR_GAP_IN + COLORBAR_WIDTH_IN + COLORBAR_LABELS_IN + PANEL_GAP_IN


@without_cyclic_gc
def channel_figure(ctx):
    """The channel maps: reference-antenna SNR, ZF SNR, and the obstacles crossed by the BS ray.

    A map from outside (``channel.model: file``) shows only what it holds: no wall count, and
    no ZF map without per-antenna columns. The SNR maps share one colour bar, in one row
    (scaled to :data:`MAX_ROW_WIDTH_IN`) or, for a wide room, in full-width rows.
    """
    channel = ctx.channel
    outside = ctx.cfg.channel.model == "file"
    layout = room_layout(ctx)
    snr_maps = [channel.snr_db, *([channel.snr_zf_db] if channel.has_zf else [])]
    titles = ["SNR, reference antenna", "SNR, ZF beamforming (eq. 20)"]
    panels = len(snr_maps) + (not outside)
    map_w, map_h = layout.map_size_in
    top = EDGE_IN + TITLE_IN
    boxes = []  # (left, top) of each map
    if layout.stacked:
        for k in range(panels):
            boxes.append((EDGE_IN + MAP_LEFT_IN, top + k * (map_h + AXIS_BOTTOM_IN + TITLE_IN)))
        snr_right = walls_right = EDGE_IN + MAP_LEFT_IN + map_w
        snr_span = boxes[len(snr_maps) - 1][1] + map_h - top
    else:
        fixed = 2 * EDGE_IN + panels * MAP_LEFT_IN + (len(snr_maps) - 1) * PANEL_GAP_IN
        fixed += (1 + (not outside)) * _BAR_IN
        scale = min(1.0, (MAX_ROW_WIDTH_IN - fixed) / (panels * map_w))
        map_w, map_h = map_w * scale, map_h * scale
        x = EDGE_IN + MAP_LEFT_IN
        for _ in snr_maps:
            boxes.append((x, top))
            x += map_w + PANEL_GAP_IN + MAP_LEFT_IN
        snr_right, snr_span = boxes[-1][0] + map_w, map_h
        if not outside:
            boxes.append((snr_right + _BAR_IN + MAP_LEFT_IN, top))
        walls_right = boxes[-1][0] + map_w
    sheet = _sheet(walls_right + _BAR_IN)
    axes = [sheet.axes(left, top_k, map_w, map_h) for left, top_k in boxes]
    limits = snr_color_limits(snr_maps, ~ctx.workspace.blocked)
    for ax, snr, title in zip(axes, snr_maps, titles, strict=False):
        image = draw_snr_map(ax, ctx, snr, title, limits)
    sheet.colorbar(
        image, *_map_bar_box(snr_right, top, snr_span), label="SNR [dB]", extend=limits[2]
    )
    if not outside:
        ax = axes[-1]
        width, height = ctx.workspace.size_m
        walls = np.where(ctx.workspace.blocked, np.nan, channel.walls.astype(float))
        top_walls = max(1, int(np.nanmax(walls)))
        from matplotlib import colormaps

        wall_image = ax.imshow(
            walls,
            origin="lower",
            extent=(0, width, 0, height),
            cmap=colormaps["magma_r"].resampled(top_walls + 1),
            vmin=-0.5,
            vmax=top_walls + 0.5,
            interpolation="nearest",
        )
        draw_obstacles(ax, ctx.cfg)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title("obstacles crossed by the BS ray (0 = LOS)", y=1.0)
        bar = sheet.colorbar(
            wall_image, *_map_bar_box(walls_right, boxes[-1][1], map_h), label="crossed obstacles"
        )
        bar.set_ticks(range(top_walls + 1))
    sheet.legend(
        _marker_handles(
            ctx.cfg.planner.dcz_threshold_db, pair=False, unknown=_has_unknown_cells(ctx.cfg)
        ),
        top=sheet.bottom_in + LEGEND_GAP_IN,
        ncol=3,
    )
    return sheet.finish()


def _truncated(cmap_name: str, top: float):
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps[cmap_name](np.linspace(0.0, top, 256)))


#: The robot figure's map is this much larger than the solve figure's; its signal plots are
#: SIGNAL_W_IN wide beside the map (as wide as a wide room's map below it), at least
#: SIGNAL_H_IN tall.
ROBOT_MAP_SCALE = 1.15
SIGNAL_W_IN = 5.0
SIGNAL_H_IN = 1.25
SIGNAL_GAP_IN = 0.12
#: Maps at least this wide [in] get a two-column legend below them.
ROBOT_TWO_COLUMN_LEGEND_IN = 4.0


#: The robot figure's planned streamline.
PLANNED_STREAMLINE_STYLE = {"color": "#00d5ff", "linewidth": 1.0, "linestyle": "-"}


@without_cyclic_gc
def robot_figure(ctx, pair):
    """The paper's Fig. 8: the robot's realised trajectory over the map and its signals.

    The map is drawn in grey so that the speed colours of the trajectory stay readable. The
    four signals are stacked beside the map (below it for a wide room), each with its legend.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    run = pair.extras["aware_robot"]
    limits = ctx.cfg.robot
    layout = room_layout(ctx)
    map_w, map_h = (ROBOT_MAP_SCALE * v for v in layout.map_size_in)
    if layout.stacked:
        map_w, map_h = layout.map_size_in
    x_map, top = EDGE_IN + MAP_LEFT_IN, EDGE_IN + TITLE_IN
    speed_bar = _map_bar_box(x_map + map_w, top, map_h)
    after_bar = speed_bar[0] + COLORBAR_WIDTH_IN + COLORBAR_LABELS_IN
    if layout.stacked:  # the signals below the map, as wide as it
        x_signals = EDGE_IN + PLOT_LEFT_IN
        signal_w = x_map + map_w - x_signals
        sheet = _sheet(after_bar + EDGE_IN)
    else:
        x_signals = after_bar + PANEL_GAP_IN + PLOT_LEFT_IN
        signal_w = SIGNAL_W_IN
        sheet = _sheet(x_signals + signal_w + EDGE_IN)
    ax_map = sheet.axes(x_map, top, map_w, map_h)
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
    # solid cyan, unlike the white-dashed DCZ boundary and the plasma speed colours; above the
    # trail, so a robot that leaves the planned route leaves it visibly
    planned_line = ax_map.plot(*planned.xy_m.T, zorder=7, **PLANNED_STREAMLINE_STYLE)[0]
    planned_line.set_path_effects(_halo(2.6, "black"))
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
        sheet.colorbar(trail, *speed_bar, label="robot speed v [m/s]")
    _mark_start_goal(ax_map, pair)
    snr_bar_top = top + map_h + AXIS_BOTTOM_IN
    sheet.colorbar(
        image,
        x_map,
        snr_bar_top,
        map_w,
        COLORBAR_WIDTH_IN,
        label="SNR, reference antenna [dB]",
        extend=snr_limits[2],
        orientation="horizontal",
    )
    planned_handle = Line2D([], [], label="planned streamline (eq. 10)", **PLANNED_STREAMLINE_STYLE)
    planned_handle.set_path_effects(_halo(2.6, "black"))
    realised = Line2D(
        [], [], color=speed_cmap(0.7), linewidth=2.6, label="realised trajectory (colour: speed)"
    )
    realised.set_path_effects(_halo(4.2, "black"))
    sheet.legend(
        [
            planned_handle,
            realised,
            *_marker_handles(ctx.cfg.planner.dcz_threshold_db, unknown=_has_unknown_cells(ctx.cfg)),
        ],
        top=snr_bar_top + COLORBAR_WIDTH_IN + AXIS_BOTTOM_IN + LEGEND_GAP_IN,
        x=x_map + map_w / 2,
        ncol=2 if map_w >= ROBOT_TWO_COLUMN_LEGEND_IN else 1,
    )

    if layout.stacked:
        signals_top, signal_h = sheet.bottom_in + TITLE_IN, SIGNAL_H_IN
    else:
        signals_top = top
        signal_h = (sheet.bottom_in - top - AXIS_BOTTOM_IN - 3 * SIGNAL_GAP_IN) / 4
        signal_h = max(SIGNAL_H_IN, signal_h)
    t = run.t_s
    signals = (
        ("u_rad_s", "u [rad/s]", limits.max_turn_rate_rad_s),
        ("a_m_s2", "a [m/s²]", limits.max_accel_m_s2),
        ("v_m_s", "v [m/s]", limits.max_speed_m_s),
        ("theta_rad", "θ [rad]", None),
    )
    axes = []
    signal_style = {"color": "#6a3d9a", "linewidth": 1.1}
    desired_style = {"color": "#ff7f00", "linewidth": 1.0, "linestyle": ":"}
    limit_style = {"color": "grey", "linestyle": "--", "linewidth": 0.8}
    for k, (column, label, bound) in enumerate(signals):
        ax_top = signals_top + k * (signal_h + SIGNAL_GAP_IN)
        share = {"sharex": axes[0]} if axes else {}
        ax = sheet.axes(x_signals, ax_top, signal_w, signal_h, **share)
        axes.append(ax)
        drawstyle = "steps-post" if column in ("u_rad_s", "a_m_s2") else "default"
        ax.plot(t, run.column(column), drawstyle=drawstyle, **signal_style)
        if column == "v_m_s":
            ax.plot(t, run.column("v_desired_m_s"), **desired_style)
        if bound is not None:
            low = 0.0 if column == "v_m_s" else -bound
            for level in (low, bound):
                ax.axhline(level, **limit_style)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if k < len(signals) - 1:
            ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("time t [s]")
    axes[0].set_title(f"control signals (Law A, dt = {run.control_period_s:g} s)", y=1.0)
    sheet.legend(  # one legend for the four panels, each named by its axis label
        [
            Line2D([], [], label="turn rate u, acceleration a, speed v, heading θ", **signal_style),
            Line2D([], [], label="desired speed v_d", **desired_style),
            Line2D([], [], label="limit", **limit_style),
        ],
        top=sheet.bottom_in + LEGEND_GAP_IN,
        x=x_signals + signal_w / 2,
        ncol=2,
    )
    return sheet.finish()


#: Labelled minor ticks of the symlog Upsilon axis in each decade (2, 5, 20, 50, ...).
SYMLOG_MINOR_SUBS = (2.0, 5.0)
#: The running Upsilon axis is symlog (linear up to SYMLOG_LINTHRESH) when Upsilon grows past
#: SYMLOG_FROM; below, a symlog axis would show only its limits, as long raw numbers.
SYMLOG_LINTHRESH = 1.0
SYMLOG_FROM = 10.0
#: The Upsilon plot of the geodesic figure [in]: beside the map, or below a wide room's map.
UPSILON_W_IN = 5.0
UPSILON_H_STACKED_IN = 3.4


@without_cyclic_gc
def geodesic_figure(ctx, pair):
    """The least-Upsilon geodesic against the HPF paths: map and Upsilon along the path."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    geodesic = pair.extras["geodesic"]
    layout = room_layout(ctx)
    map_w, map_h = layout.map_size_in
    x_map, top = EDGE_IN + MAP_LEFT_IN, EDGE_IN + TITLE_IN
    bar = _map_bar_box(x_map + map_w, top, map_h)
    if layout.stacked:
        x_ups = EDGE_IN + PLOT_LEFT_IN
        ups_box = (x_ups, top + map_h + AXIS_BOTTOM_IN + TITLE_IN, x_map + map_w - x_ups)
        ups_box += (UPSILON_H_STACKED_IN,)
    else:
        x_ups = bar[0] + COLORBAR_WIDTH_IN + COLORBAR_LABELS_IN + PANEL_GAP_IN + PLOT_LEFT_IN
        ups_box = (x_ups, top, UPSILON_W_IN, map_h)
    sheet = _sheet(ups_box[0] + ups_box[2] + EDGE_IN)
    ax_map = sheet.axes(x_map, top, map_w, map_h)
    ax_ups = sheet.axes(*ups_box)
    metric = "eta" if geodesic.metric == "eta" else "gamma"
    snr = ctx.channel.snr_db
    limits = snr_color_limits([snr], ~ctx.workspace.blocked)
    image = draw_snr_map(
        ax_map, ctx, snr, f"geodesic of the metric 1/{metric}", limits, dcz_contour=False
    )
    width, height = ctx.workspace.size_m
    rows, cols = geodesic.T.shape  # the march's (refined) grid
    finite = np.isfinite(geodesic.T)
    level_style = {"colors": "white", "linewidths": 0.6, "alpha": 0.85}
    if finite.sum() > 4:
        levels = ax_map.contour(
            (np.arange(cols) + 0.5) * width / cols,
            (np.arange(rows) + 0.5) * height / rows,
            geodesic.T,
            levels=12,
            **level_style,
        )
        levels.set_path_effects(_halo(1.5, "0.3"))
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
    level = Line2D([], [], color="white", linewidth=0.6, label="level lines of the travel cost T")
    level.set_path_effects(_halo(1.5, "0.3"))
    sheet.colorbar(image, *bar, label="SNR, reference antenna [dB]", extend=limits[2])
    unit = "m/(bit/s/Hz)" if metric == "eta" else "m"
    ax_ups.set_xlabel("arc length along the path s [m]")
    ax_ups.set_ylabel(f"running Upsilon [{unit}]")
    drawn = [line.get_ydata() for line in ax_ups.get_lines()]
    if max((np.nanmax(y, initial=0.0) for y in drawn), default=0.0) > SYMLOG_FROM:
        ax_ups.set_yscale("symlog", linthresh=SYMLOG_LINTHRESH, subs=SYMLOG_MINOR_SUBS)
        plain = FuncFormatter(lambda value, _: f"{value:g}")
        ax_ups.yaxis.set_major_formatter(plain)
        ax_ups.yaxis.set_minor_formatter(plain)  # 2, 5, 20, 50: every labelled tick a number
    ax_ups.set_title(f"Upsilon along each path (fast marching: {geodesic.travel_time:.4g})", y=1.0)
    ax_ups.grid(alpha=0.3)
    sheet.legend(
        [*handles, level, *_marker_handles(0.0, contour=False)],
        top=sheet.bottom_in + LEGEND_GAP_IN,
        ncol=3,
    )
    return sheet.finish()


# --------------------------------------------------------------------- report figures

#: Histogram bin width of the SNR PDF [dB] and the number of points the CDF is drawn at.
PDF_BIN_DB = 0.5
CDF_POINTS = 1500


@without_cyclic_gc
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
    fig = plt.figure(figsize=(FULL_WIDTH_IN, 4.6), layout="constrained")
    ax_pdf, ax_cdf = fig.subplots(1, 2, sharex=True)
    values = [v[np.isfinite(v)] for v in snr_by_method.values() if np.any(np.isfinite(v))]
    if not values:
        values = [np.array([threshold_db - 1.0, threshold_db + 1.0])]
    low = np.floor(min(np.min(v) for v in values) / PDF_BIN_DB) * PDF_BIN_DB
    high = np.ceil(max(np.max(v) for v in values) / PDF_BIN_DB) * PDF_BIN_DB
    bins = np.arange(low, high + PDF_BIN_DB, PDF_BIN_DB)
    grid = np.linspace(low, high, CDF_POINTS)
    for method, snr in snr_by_method.items():
        snr = np.sort(snr[np.isfinite(snr)])
        style = method_style(method)
        share = dcz_share.get(method, np.nan)
        label = f"{LABELS.get(method, method)}: DCZ {100 * share:.1f} %"
        if snr.size == 0:
            ax_cdf.plot(
                [],
                [],
                label=f"{LABELS.get(method, method)}: no reached path",
                **style.kwargs(linewidth=1.6),
            )
            continue
        density, edges = np.histogram(snr, bins=bins, density=True)
        ax_pdf.stairs(density, edges, **style.kwargs(linewidth=1.6))
        ax_cdf.plot(
            grid,
            np.searchsorted(snr, grid, side="right") / snr.size,
            label=label,
            **style.kwargs(linewidth=1.6),
        )
    for ax in (ax_pdf, ax_cdf):
        ax.axvspan(low, threshold_db, color="0.88", zorder=0)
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
    ax_pdf.set_title("PDF of the SNR (shaded: DCZ)")
    ax_cdf.set_ylabel("cumulative probability")
    ax_cdf.set_ylim(0, 1)
    ax_cdf.set_title("CDF of the SNR (shaded: DCZ)")
    handles, labels = ax_cdf.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(title)
    return fig


@without_cyclic_gc
def paired_figure(tables: dict[tuple[str, str], object], title: str):
    """Pair by pair: the DCZ fraction of each method against its baseline, and the length ratio.

    `tables` maps (method, baseline) to :func:`hpfcan.study.paired.paired_table` frames; only
    compared pairs (both reached) are drawn. The length ratios of a ZF method are those of its
    planner's path, so only the reference-antenna methods get a histogram.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(FULL_WIDTH_IN, 4.6), layout="constrained")
    ax_dcz, ax_ratio = fig.subplots(1, 2)
    ratios = []
    for (method, baseline), table in tables.items():
        done = table[table["compared"]]
        style = method_style(method)
        ax_dcz.plot(
            100 * done["dcz_fraction_b"],
            100 * done["dcz_fraction_m"],
            "o",
            markersize=3,
            alpha=0.5,
            color=style.color,
            label=f"{LABELS.get(method, method)} vs {baseline} ({len(done)} pairs)",
        )
        if not method.endswith("_zf"):  # a ZF method shares its planner's path and lengths
            ratios.append((method, baseline, done["length_ratio"].to_numpy()))
    ax_dcz.plot([0, 100], [0, 100], color="black", linewidth=0.8, label="equal DCZ fraction")
    ax_dcz.set_xlabel("DCZ fraction of the baseline path [%]")
    ax_dcz.set_ylabel("DCZ fraction of the method's path [%]")
    ax_dcz.set_title("per pair: below the diagonal = the method does better")
    ax_dcz.set_xlim(-2, 102)
    ax_dcz.set_ylim(-2, 102)
    ax_dcz.set_aspect("equal")
    ax_dcz.grid(alpha=0.3)
    finite = [r[np.isfinite(r) & (r > 0)] for _, _, r in ratios]
    if any(r.size for r in finite):
        top = max(r.max() for r in finite if r.size)
        low = min(r.min() for r in finite if r.size)
        bins = np.geomspace(min(low, 0.9), max(top, 1.1), 40)
        for (method, _, _), r in zip(ratios, finite, strict=True):
            if r.size:
                ax_ratio.hist(
                    r,
                    bins=bins,
                    histtype="step",
                    linewidth=1.6,
                    color=method_style(method).color,
                    label=LABELS.get(method, method),
                )
    ax_ratio.axvline(1.0, color="0.3", linewidth=1.0, linestyle="--", label="same length")
    ax_ratio.set_xscale("log")
    ax_ratio.set_yscale("log")
    ax_ratio.set_xlabel("length ratio, method / baseline path")
    ax_ratio.set_ylabel("pairs")
    ax_ratio.set_title("detours: the length-ratio distribution and its tail")
    ax_ratio.grid(alpha=0.3)
    handles, labels = ax_dcz.get_legend_handles_labels()
    more, more_labels = ax_ratio.get_legend_handles_labels()
    more_labels = [t if t == "same length" else f"length ratio, {t}" for t in more_labels]
    fig.legend(
        handles + more,
        labels + more_labels,
        loc="outside lower center",
        ncol=2,
        frameon=False,
    )
    fig.suptitle(title)
    return fig


#: Unit of a scenario key by its suffix (the scenario's naming convention).
_KEY_UNITS = {"_dbm": "dBm", "_db": "dB", "_hz": "Hz", "_m": "m", "_s": "s", "_m_s": "m/s"}


def key_label(key: str) -> str:
    """An axis label for scenario key `key`: ``radio.noise_power_dbm [dBm]``."""
    for suffix in sorted(_KEY_UNITS, key=len, reverse=True):
        if key.endswith(suffix):
            return f"{key} [{_KEY_UNITS[suffix]}]"
    return key


def sweep_figure(key: str, table):
    """DCZ share [%] (95 % bootstrap interval as error bars) and mean SNR [dB] against the
    swept value, one line per method (`table`: :data:`hpfcan.study.sweep.SWEEP_COLUMNS`).

    Numeric values are placed on a linear axis, other values (names, lists) at equal steps.
    """
    plt = pyplot()
    fig = plt.figure(figsize=(FULL_WIDTH_IN, 3.9), layout="constrained")
    ax_dcz, ax_snr = fig.subplots(1, 2, sharex=True)
    values = list(dict.fromkeys(table["value"]))
    numeric = bool(np.all(np.isfinite(table["value_numeric"].to_numpy(dtype=float))))
    position = (
        dict(zip(table["value"], table["value_numeric"], strict=True))
        if numeric
        else {value: float(k) for k, value in enumerate(values)}
    )
    for method, rows in table.groupby("method", sort=False):
        style = method_style(method)
        x = np.array([position[v] for v in rows["value"]])
        order = np.argsort(x, kind="stable")
        share = rows["dcz_share_pct"].to_numpy(dtype=float)[order]
        low = rows["dcz_low_pct"].to_numpy(dtype=float)[order]
        high = rows["dcz_high_pct"].to_numpy(dtype=float)[order]
        errors = np.vstack([share - low, high - share])
        errors = np.where(np.isfinite(errors), errors, 0.0)
        label = LABELS.get(method, method)
        ax_dcz.errorbar(
            x[order],
            share,
            yerr=errors,
            capsize=3,
            marker="o",
            markersize=4,
            label=label,
            **style.kwargs(linewidth=1.6),
        )
        ax_snr.plot(
            x[order],
            rows["mean_snr_db"].to_numpy(dtype=float)[order],
            marker="o",
            markersize=4,
            **style.kwargs(linewidth=1.6),
        )
    for ax in (ax_dcz, ax_snr):
        ax.set_xlabel(key_label(key))
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(range(len(values)), values)
    ax_dcz.set_ylabel("DCZ share of the samples [%]")
    top = np.nanmax(table["dcz_high_pct"].to_numpy(dtype=float), initial=0.0)
    ax_dcz.set_ylim(0, max(5.0, 1.15 * top))  # an all-zero share still shows a readable axis
    ax_dcz.set_title("DCZ share (bars: 95 % bootstrap interval)")
    ax_snr.set_ylabel("mean SNR along the paths [dB]")
    ax_snr.set_title("mean SNR")
    handles, labels = ax_dcz.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    trajectories = int(table["trajectories"].max()) if len(table) else 0
    fig.suptitle(f"Sweep of {key}: {trajectories} trajectories per value, one seed for all")
    return fig
