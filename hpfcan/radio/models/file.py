"""Plan on a channel map from outside (``channel: {model: file, path: ...}``).

Accepted sources (by suffix of ``channel.path``; a relative path is resolved against the
scenario file's folder by :func:`hpfcan.scenario.config.load_config`):

- ``.npz``: a ``channel.npz`` written by hpfcan (:meth:`hpfcan.radio.channel.ChannelMap.save`).
  Its ``snr_db``, ``snr_zf_db``, ``h``, ``path_loss_db`` and ``shadow_fading_db`` are used.
- ``.csv`` or ``.parquet``: a table with one row per measured or simulated point and the
  columns ``x_m, y_m`` [m] and ``snr_db`` [dB] (reference antenna, no beamforming);
  optionally the complex channel of every BS element s = 0 .. n_T - 1 as two columns
  ``h{s}_re, h{s}_im`` (e.g. ``h0_re, h0_im, h1_re, ...``), in any common scale. Other
  columns are ignored.

The SNR maps are taken as given: the scenario's ``radio`` section does not rescale them, and
the planner plans on ``snr_db`` itself (a local-mean map stored in an ``.npz`` is not used).
With per-antenna values (always present in an hpfcan ``.npz``), ZF is available; from a
table it is ``snr_zf_db = snr_db + 10 log10(||h||^2 / |h_0|^2)`` at each point, the
beamforming gain over the reference antenna, so the scale of h does not matter. Without them
``snr_zf_db`` is NaN and the ZF methods are reported as unavailable (a note in `solve`).

What is refused (a :class:`~hpfcan.errors.ConfigError` naming the file, the row or point, and
what is wrong; `hpfcan validate` reads the map and reports the same): missing columns, no rows,
non-numeric, NaN or infinite values (in x_m, y_m, snr_db or any h column), h0 = 0 (the ZF gain
is undefined there), two rows at one point, a lattice with points missing, fewer than three
points or points on one line, and a map that does not cover the workspace.

Scored as given. The SNR along a path is read off the map at its own points
(:class:`SourceMap`, the channel map's ``sampling: source``): linear interpolation in dB on the
source's own rectilinear grid when it has one (an axis may be stored in either direction),
otherwise on the Delaunay triangulation of the points, and the nearest point's value outside
their convex hull. Never from a resampled copy: a copy on cell centres half a cell off the
map's lattice averages four points per cell and smooths the multipath (issue 10 measured the
spread falling from 3 dB to 1.4 dB, the minimum SNR 2 dB optimistic).

Resampling onto the workspace grid feeds the planner only (its conductivity, the channel map's
arrays): the same interpolation at the cell centres, SNR in dB, h in real and imaginary parts.
Cell centres outside the points' convex hull but within one source spacing (the median
nearest-neighbour distance) of a point take that point's value, so a table sampled on cell
centres covers the room up to its walls; any cell centre still uncovered is an error that names
the extents. A planning grid coarser than the map's spacing issues a
:class:`ChannelResamplingWarning` (the planner then sees cell averages of the map).

Nothing is derived from the scenario's obstacles for an outside map: ``los`` and ``walls`` are
absent (None), so no LOS share or wall count is reported or drawn; ``near_field`` is False
(the validity of an outside model is not known).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpfcan.errors import ConfigError, HpfcanError
from hpfcan.radio.channel import ChannelMap, register_channel_model
from hpfcan.scenario.config import ScenarioConfig

__all__ = [
    "ChannelResamplingWarning",
    "SourceMap",
    "file_channel",
    "read_channel_map",
    "read_channel_table",
    "TABLE_COLUMNS",
]

#: Required columns of a CSV/parquet channel table.
TABLE_COLUMNS = ("x_m", "y_m", "snr_db")
_SAMPLED = ("reference", "zf")


class ChannelResamplingWarning(UserWarning):
    """The planning grid is coarser than the imported map's own points."""


def _antenna_columns(columns, source: str) -> int:
    """Number of complete ``h{s}_re, h{s}_im`` pairs (0 when there are none)."""
    present = {c for c in columns if c.startswith("h") and c.endswith(("_re", "_im"))}
    count = 0
    while f"h{count}_re" in present and f"h{count}_im" in present:
        count += 1
    expected = {f"h{s}_{part}" for s in range(count) for part in ("re", "im")}
    if present != expected:
        raise ConfigError(
            f"{source}: per-antenna columns must come in pairs h0_re, h0_im, h1_re, h1_im, ... "
            f"without gaps; found {sorted(present)}"
        )
    return count


def _first_bad_row(bad: np.ndarray) -> str:
    rows = np.flatnonzero(bad)
    more = f" and {len(rows) - 1} more" if len(rows) > 1 else ""
    return f"data row {rows[0] + 1}{more}"


def read_channel_table(path: Path) -> dict:
    """Read a CSV/parquet table: points (P, 2), ``snr_db`` (P,) and ``h`` (P, n) or None."""
    import pandas as pd

    try:
        frame = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise ConfigError(f"{path}: cannot read the channel table ({err})") from None
    missing = [c for c in TABLE_COLUMNS if c not in frame.columns]
    if missing:
        raise ConfigError(
            f"{path}: the channel table lacks the column(s) {', '.join(missing)}; it needs "
            f"{', '.join(TABLE_COLUMNS)} (and optionally h0_re, h0_im, h1_re, ...)"
        )
    if frame.empty:
        raise ConfigError(f"{path}: the channel table has no rows")
    count = _antenna_columns(frame.columns, str(path))
    h_columns = [f"h{s}_{part}" for s in range(count) for part in ("re", "im")]
    try:
        numbers = {c: frame[c].to_numpy(dtype=float) for c in (*TABLE_COLUMNS, *h_columns)}
    except ValueError as err:
        raise ConfigError(f"{path}: non-numeric values in the channel table ({err})") from None
    for column, values in numbers.items():
        bad = ~np.isfinite(values)
        if bad.any():
            raise ConfigError(
                f"{path}: {column} is NaN or infinite in {_first_bad_row(bad)}; every value "
                "must be a finite number"
            )
    points = np.column_stack([numbers["x_m"], numbers["y_m"]])
    h = None
    if count:
        h = np.stack(
            [numbers[f"h{s}_re"] + 1j * numbers[f"h{s}_im"] for s in range(count)], axis=-1
        )
        zero = h[:, 0] == 0
        if zero.any():
            raise ConfigError(
                f"{path}: h0 (the reference antenna) is 0 in {_first_bad_row(zero)}: the ZF "
                "gain ||h||^2 / |h0|^2 is undefined there (the SNR of a dead link is -inf dB)"
            )
    return {"points": points, "snr_db": numbers["snr_db"], "h": h}


def _read_npz(path: Path) -> dict:
    try:
        source = ChannelMap.load(path)
    except HpfcanError as err:
        raise ConfigError(str(err)) from None
    xx, yy = np.meshgrid(source.x_m, source.y_m)
    n_t = source.h.shape[-1]
    values = {
        "points": np.stack([xx.ravel(), yy.ravel()], axis=-1),
        "snr_db": source.snr_db.ravel(),
        "snr_zf_db": source.snr_zf_db.ravel(),
        "h": source.h.reshape(-1, n_t),
        "path_loss_db": source.path_loss_db.ravel(),
        "shadow_fading_db": source.shadow_fading_db.ravel(),
    }
    if not source.has_zf:  # a map without per-antenna data (itself imported from a table)
        values["h"] = None
        values["snr_zf_db"] = np.full(len(values["snr_db"]), np.nan)
    bad = ~np.isfinite(values["snr_db"])
    if bad.any():
        raise ConfigError(f"{path}: snr_db is NaN or infinite at {bad.sum()} grid point(s)")
    return values


@dataclass(frozen=True, eq=False)
class _PointSet:
    """The map's own points and how to interpolate between them (built once)."""

    points: np.ndarray
    grid: tuple[np.ndarray, np.ndarray] | None
    spacing_m: float
    _order: np.ndarray | None = None
    _triangulation: object = None
    _tree: object = field(default=None, repr=False)

    def interpolate(self, values: np.ndarray, targets: np.ndarray, reach_m: float) -> np.ndarray:
        """Linear interpolation of `values` (P, C) at `targets` (Q, 2); outside the points'
        hull the nearest point's values within `reach_m`, NaN beyond."""
        from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator

        if self.grid is not None:
            xs, ys = self.grid
            table = values[self._order].reshape(len(ys), len(xs), -1)
            interp = RegularGridInterpolator((ys, xs), table, bounds_error=False, fill_value=None)
            out = interp(targets[:, ::-1])
            hull = (
                (targets[:, 0] >= xs[0])
                & (targets[:, 0] <= xs[-1])
                & (targets[:, 1] >= ys[0])
                & (targets[:, 1] <= ys[-1])
            )
            out[~hull] = np.nan
        else:
            out = LinearNDInterpolator(self._triangulation, values, fill_value=np.nan)(targets)
        outside = np.isnan(out[:, 0])
        if outside.any():
            distance, index = self._tree.query(targets[outside])
            near = distance <= reach_m * (1 + 1e-9)
            rows = np.flatnonzero(outside)[near]
            out[rows] = values[index[near]]
        return out


def _point_set(points: np.ndarray, source: Path) -> _PointSet:
    """Check the points (no duplicates, no holes in a lattice, not all on one line) and index
    them: a complete rectilinear grid, or scattered points (Delaunay)."""
    from scipy.spatial import Delaunay, cKDTree

    unique, first, counts = np.unique(points, axis=0, return_index=True, return_counts=True)
    if (counts > 1).any():
        twice = unique[counts > 1]
        raise ConfigError(
            f"{source}: {len(twice)} point(s) appear in more than one row, e.g. "
            f"({twice[0, 0]:g}, {twice[0, 1]:g}) m; give each point once"
        )
    if len(points) < 3 or np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-9) < 2:
        raise ConfigError(
            f"{source}: the map has {len(points)} point(s)"
            + (" on one line" if len(points) >= 3 else "")
            + "; a map of the room needs at least three points that are not on one line"
        )
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    xs, ys = np.unique(points[:, 0]), np.unique(points[:, 1])
    lattice = len(xs) * len(ys)
    if lattice == len(points):
        order = np.lexsort((points[:, 0], points[:, 1]))  # row-major [iy, ix], axes ascending
        return _PointSet(points, (xs, ys), spacing, order, None, tree)
    if lattice <= 2 * len(points):
        # most of a lattice is there: the rest is missing, not scattered
        gx, gy = np.meshgrid(xs, ys)
        present = {tuple(p) for p in points}
        holes = [
            (x, y) for x, y in zip(gx.ravel(), gy.ravel(), strict=True) if (x, y) not in present
        ]
        raise ConfigError(
            f"{source}: the points lie on a {len(xs)} x {len(ys)} lattice with "
            f"{len(holes)} point(s) missing, e.g. ({holes[0][0]:g}, {holes[0][1]:g}) m; give "
            "every lattice point (inside obstacles too, any finite value)"
        )
    return _PointSet(points, None, spacing, None, Delaunay(points), tree)


@dataclass(frozen=True, eq=False)
class SourceMap:
    """The imported SNR at the map's own points, read off at any point (module docstring).

    ``snr_db`` holds the reference and the ZF SNR (P, 2) [dB] at the points of `point_set`.
    """

    point_set: _PointSet
    snr_db: np.ndarray

    def snr_db_at(self, xy_m: np.ndarray, kind: str = "reference") -> np.ndarray:
        """SNR [dB] of `kind` (``"reference"`` or ``"zf"``) at points (..., 2) [m]."""
        xy = np.asarray(xy_m, dtype=float)
        column = self.snr_db[:, [_SAMPLED.index(kind)]]
        flat = self.point_set.interpolate(column, xy.reshape(-1, 2), np.inf)
        return flat[:, 0].reshape(xy.shape[:-1])


def read_channel_map(path: Path) -> dict:
    """Read and check an outside map: its points and columns (module docstring)."""
    if not path.is_file():
        raise ConfigError(f"channel.path: {path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        source = _read_npz(path)
    elif suffix in (".csv", ".parquet"):
        source = read_channel_table(path)
        h = source["h"]
        if h is not None:
            ratio = np.sum(np.abs(h) ** 2, axis=-1) / np.abs(h[:, 0]) ** 2
            source["snr_zf_db"] = source["snr_db"] + 10 * np.log10(ratio)
        else:
            source["snr_zf_db"] = np.full(len(source["snr_db"]), np.nan)
    else:
        raise ConfigError(
            f"channel.path: {path}: unknown map format '{suffix}'; use a channel.npz written "
            "by hpfcan, or a .csv/.parquet table with columns x_m, y_m, snr_db"
        )
    source["point_set"] = _point_set(source["points"], path)
    return source


def file_channel(cfg: ScenarioConfig, ws) -> dict:
    """The ``file`` entry of :data:`hpfcan.radio.channel.CHANNEL_MODELS` (registered below)."""
    path = Path(cfg.channel.path)
    source = read_channel_map(path)
    point_set = source["point_set"]
    n_t = cfg.base_station.antennas
    h = source["h"]
    if h is not None and h.shape[-1] != n_t:
        raise ConfigError(
            f"channel.path: {path}: the map has {h.shape[-1]} antenna(s) but "
            f"base_station.antennas is {n_t}"
        )
    if ws.resolution_m > point_set.spacing_m * (1 + 1e-9):
        warnings.warn(
            ChannelResamplingWarning(
                f"channel.path: {path}: the planning grid ({ws.resolution_m:g} m) is coarser "
                f"than the map's point spacing ({point_set.spacing_m:g} m): the planner sees "
                "the map resampled onto its cells; the SNR along paths is read at the map's "
                "own points"
            ),
            stacklevel=2,
        )
    columns = {"snr_db": source["snr_db"][:, None], "snr_zf_db": source["snr_zf_db"][:, None]}
    if h is not None:
        columns["h_re"], columns["h_im"] = h.real, h.imag
    for name in ("path_loss_db", "shadow_fading_db"):
        if name in source:
            columns[name] = source[name][:, None]
    names = list(columns)
    widths = [columns[n].shape[1] for n in names]
    stacked = np.concatenate([columns[n] for n in names], axis=1)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    targets = np.stack([xx.ravel(), yy.ravel()], axis=-1)
    out = point_set.interpolate(stacked, targets, point_set.spacing_m)
    uncovered = np.isnan(out[:, 0])
    if uncovered.any():
        lo, hi = source["points"].min(axis=0), source["points"].max(axis=0)
        width, height = ws.size_m
        raise ConfigError(
            f"channel.path: {path}: the map covers x {lo[0]:g} .. {hi[0]:g} m, y {lo[1]:g} .. "
            f"{hi[1]:g} m, but {100 * uncovered.mean():.1f} % of the workspace "
            f"[0, {width:g}] x [0, {height:g}] m lies outside it (e.g. the cell at "
            f"({targets[uncovered][0, 0]:g}, {targets[uncovered][0, 1]:g}) m); "
            "provide a map that covers the whole room"
        )
    split = dict(zip(names, np.split(out, np.cumsum(widths)[:-1], axis=1), strict=True))
    shape = ws.shape
    if h is not None:
        h_grid = (split["h_re"] + 1j * split["h_im"]).reshape(*shape, n_t)
    else:
        h_grid = np.full((*shape, n_t), np.nan + 1j * np.nan)
    nan = np.full(shape, np.nan)
    return {
        "h": h_grid,
        "snr_db": split["snr_db"][:, 0].reshape(shape),
        "snr_zf_db": split["snr_zf_db"][:, 0].reshape(shape),
        "path_loss_db": split["path_loss_db"][:, 0].reshape(shape)
        if "path_loss_db" in split
        else nan,
        "shadow_fading_db": (
            split["shadow_fading_db"][:, 0].reshape(shape) if "shadow_fading_db" in split else nan
        ),
        "los": None,
        "walls": None,
        "near_field": np.zeros(shape, dtype=bool),
        "sampling": "source",
        "source": SourceMap(point_set, np.column_stack([source["snr_db"], source["snr_zf_db"]])),
    }


register_channel_model("file", file_channel)
