"""Fixed figure geometry: axes, colour bars and legends placed in inches, no layout engine.

matplotlib's constrained layout measures every tick label of every axes several times per draw
(about a third of a figure's cost). The solve figures instead place each panel at a position
computed from the room's aspect ratio and fixed margins for tick labels, axis labels and
titles at the fonts of :func:`hpfcan.output.figures.pyplot`. Only legends, whose width depends
on their labels, are measured, once, with the renderer the figure is drawn by; the figure then
grows to hold them.

Positions are given from the figure's top-left corner, ``top`` downwards, in inches, so that a
figure can grow at the bottom without moving what is already placed.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Sheet",
    "MAP_LEFT_IN",
    "PLOT_LEFT_IN",
    "AXIS_BOTTOM_IN",
    "TITLE_IN",
    "EDGE_IN",
    "COLORBAR_GAP_IN",
    "COLORBAR_WIDTH_IN",
    "COLORBAR_LABELS_IN",
    "SUPTITLE_IN",
    "TICK_OVERHANG_IN",
]

#: Room left of a map's axes for its y tick labels (room coordinates) and y label [in].
MAP_LEFT_IN = 0.55
#: Room left of a line plot for tick labels such as ``-0.50`` and the y label [in].
PLOT_LEFT_IN = 0.8
#: Room below an axes for its x tick labels and x label [in].
AXIS_BOTTOM_IN = 0.5
#: Room above an axes for its title [in].
TITLE_IN = 0.32
#: Room above the panels for a figure title [in].
SUPTITLE_IN = 0.28
#: Free border around the figure's content [in].
EDGE_IN = 0.1
#: Room right of an axes for half of its last x tick label (such as ``360``) [in].
TICK_OVERHANG_IN = 0.2
#: A colour bar: gap to its map, width of the bar, room for its tick labels and label [in].
COLORBAR_GAP_IN = 0.12
COLORBAR_WIDTH_IN = 0.14
COLORBAR_LABELS_IN = 0.72


@dataclass
class _Placed:
    artist: object
    left: float
    top: float
    width: float
    height: float


@dataclass
class _PlacedLegend:
    legend: object
    x: float | None  # None: centred on the final figure width
    top: float
    loc: str


class Sheet:
    """A figure of `width_in` whose axes and legends are placed in inches (top-left origin).

    The figure is drawn at `dpi` from the start so that the one measurement of each legend
    uses the text metrics of the final draw. :meth:`finish` sizes the figure to its content
    (at least `width_in` wide) and converts every position to figure fractions.
    """

    def __init__(self, width_in: float, dpi: float):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.width_in = width_in
        self.fig = Figure(figsize=(width_in, 1.0), dpi=dpi)
        FigureCanvasAgg(self.fig)
        self._placed: list[_Placed] = []
        self._legends: list[_PlacedLegend] = []
        self._bottom_in = 0.0
        self._right_in = width_in
        self._suptitle = None

    @property
    def bottom_in(self) -> float:
        """Distance from the top to the lowest thing placed so far, its labels included [in]."""
        return self._bottom_in

    def axes(
        self,
        left: float,
        top: float,
        width: float,
        height: float,
        below: float = AXIS_BOTTOM_IN,
        **kwargs,
    ):
        """A new axes with its frame at (`left`, `top`) [in], `width` x `height` [in].

        `below`: the room its x tick labels and label need under the frame [in].
        """
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0), **kwargs)
        self._place(ax, left, top, width, height, below)
        return ax

    def colorbar(self, mappable, left: float, top: float, width: float, height: float, **kwargs):
        """A colour bar of `mappable` whose bar fills the given box [in].

        A vertical bar's labels go right of the box (:data:`COLORBAR_LABELS_IN`), a horizontal
        one's (``orientation="horizontal"``) below it.
        """
        horizontal = kwargs.get("orientation") == "horizontal"
        cax = self.axes(left, top, width, height, below=AXIS_BOTTOM_IN if horizontal else 0.0)
        if not horizontal:
            self._right_in = max(self._right_in, left + width + COLORBAR_LABELS_IN + EDGE_IN)
        return self.fig.colorbar(mappable, cax=cax, **kwargs)

    def legend(
        self, handles, top: float, x: float | None = None, loc: str = "upper center", **kwargs
    ):
        """A frameless figure legend whose `loc` corner sits at (`x`, `top`) [in].

        `x` None centres it on the finished figure. Its size is measured at once: the sheet
        grows to hold it.
        """
        legend = self.fig.legend(handles=handles, loc=loc, frameon=False, **kwargs)
        box = legend.get_window_extent(self.fig.canvas.get_renderer())
        width, height = box.width / self.fig.dpi, box.height / self.fig.dpi
        self._bottom_in = max(self._bottom_in, top + height)
        if x is None:
            self._right_in = max(self._right_in, width + 2 * EDGE_IN)
        else:
            # the share of its width left of x; a legend never starts left of the border
            share = 0.0 if "left" in loc else 0.5 if "center" in loc else 1.0
            x = max(x, EDGE_IN + share * width)
            self._right_in = max(self._right_in, x + (1.0 - share) * width + EDGE_IN)
        self._legends.append(_PlacedLegend(legend, x, top, loc))
        return legend

    def suptitle(self, text: str, x: float | None = None):
        """A figure title in the top :data:`SUPTITLE_IN`, centred at `x` [in] (None: figure)."""
        self._suptitle = (self.fig.suptitle(text, va="top"), x)

    def finish(self):
        """Size the figure to its content and place everything; return the Figure."""
        width = max(self.width_in, self._right_in)
        height = self._bottom_in + EDGE_IN
        fig = self.fig
        fig.set_size_inches(width, height)
        for p in self._placed:
            bottom = 1.0 - (p.top + p.height) / height
            p.artist.set_position((p.left / width, bottom, p.width / width, p.height / height))
        for p in self._legends:
            x = width / 2 if p.x is None else p.x
            p.legend.set_bbox_to_anchor((x, height - p.top), transform=fig.dpi_scale_trans)
        if self._suptitle is not None:
            title, x = self._suptitle
            title.set_position(((width / 2 if x is None else x) / width, 1.0 - EDGE_IN / height))
        return fig

    def _place(self, artist, left, top, width, height, below) -> None:
        self._placed.append(_Placed(artist, left, top, width, height))
        self._bottom_in = max(self._bottom_in, top + height + below)
        self._right_in = max(self._right_in, left + width + TICK_OVERHANG_IN)
