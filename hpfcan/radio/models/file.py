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
table it is ``snr_zf_db = snr_db + 10 log10(||h||^2 / |h_0|^2)``, the beamforming gain over
the reference antenna, so the scale of h does not matter. Without them ``snr_zf_db`` is NaN
and the ZF methods are reported as unavailable.

Resampling onto the workspace grid: linear interpolation (on the source's own rectilinear
grid when it has one, otherwise on the Delaunay triangulation of the points), SNR in dB,
h in real and imaginary parts. Cell centres outside the points' convex hull but within one
source spacing (the median nearest-neighbour distance) of a point take that point's value,
so a table sampled on cell centres covers the room up to its walls. Any cell centre still
uncovered is a :class:`~hpfcan.errors.ConfigError` that names the file and the extents.
``los`` and ``walls`` come from the scenario's own geometry; ``near_field`` is False (the
validity of an outside model is not known).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hpfcan.errors import ConfigError, HpfcanError
from hpfcan.radio.channel import ChannelMap, register_channel_model
from hpfcan.radio.pathloss import wall_crossings
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["file_channel", "read_channel_table", "TABLE_COLUMNS"]

#: Required columns of a CSV/parquet channel table.
TABLE_COLUMNS = ("x_m", "y_m", "snr_db")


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
    try:
        points = frame[["x_m", "y_m"]].to_numpy(dtype=float)
        snr_db = frame["snr_db"].to_numpy(dtype=float)
        h = None
        if count:
            h = np.stack(
                [
                    frame[f"h{s}_re"].to_numpy(float) + 1j * frame[f"h{s}_im"].to_numpy(float)
                    for s in range(count)
                ],
                axis=-1,
            )
    except ValueError as err:
        raise ConfigError(f"{path}: non-numeric values in the channel table ({err})") from None
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(snr_db))):
        raise ConfigError(f"{path}: x_m, y_m and snr_db must be finite numbers in every row")
    return {"points": points, "snr_db": snr_db, "h": h}


def _read_npz(path: Path) -> dict:
    try:
        source = ChannelMap.load(path)
    except HpfcanError as err:
        raise ConfigError(str(err)) from None
    xx, yy = np.meshgrid(source.x_m, source.y_m)
    n_t = source.h.shape[-1]
    return {
        "points": np.stack([xx.ravel(), yy.ravel()], axis=-1),
        "grid": (source.x_m, source.y_m),
        "snr_db": source.snr_db.ravel(),
        "snr_zf_db": source.snr_zf_db.ravel(),
        "h": source.h.reshape(-1, n_t),
        "path_loss_db": source.path_loss_db.ravel(),
        "shadow_fading_db": source.shadow_fading_db.ravel(),
    }


def _as_grid(points: np.ndarray):
    """(x, y) axes when the points form a complete rectilinear grid, else None."""
    xs, ys = np.unique(points[:, 0]), np.unique(points[:, 1])
    if len(xs) * len(ys) != len(points) or min(len(xs), len(ys)) < 2:
        return None
    return xs, ys


def _resample(points: np.ndarray, grid, values: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Linear interpolation of `values` (P, C) at `targets` (Q, 2); NaN outside the hull."""
    from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator

    if grid is not None:
        xs, ys = grid
        order = np.lexsort((points[:, 0], points[:, 1]))  # row-major [iy, ix]
        table = values[order].reshape(len(ys), len(xs), -1)
        interp = RegularGridInterpolator((ys, xs), table, bounds_error=False, fill_value=np.nan)
        return interp(targets[:, ::-1])
    return LinearNDInterpolator(points, values, fill_value=np.nan)(targets)


def _fill_near_edges(points: np.ndarray, values: np.ndarray, targets: np.ndarray, out):
    """Give uncovered targets within one source spacing their nearest point's values.

    Returns the mask of the targets still uncovered.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1])) if len(points) > 1 else 0.0
    uncovered = np.isnan(out[:, 0])
    if uncovered.any():
        distance, index = tree.query(targets[uncovered])
        near = distance <= spacing * (1 + 1e-9)
        rows = np.flatnonzero(uncovered)[near]
        out[rows] = values[index[near]]
    return np.isnan(out[:, 0])


def file_channel(cfg: ScenarioConfig, ws) -> dict:
    """The ``file`` entry of :data:`hpfcan.radio.channel.CHANNEL_MODELS` (registered below)."""
    path = Path(cfg.channel.path)
    if not path.is_file():
        raise ConfigError(f"channel.path: {path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        source = _read_npz(path)
    elif suffix in (".csv", ".parquet"):
        source = read_channel_table(path)
        source["grid"] = _as_grid(source["points"])
    else:
        raise ConfigError(
            f"channel.path: {path}: unknown map format '{suffix}'; use a channel.npz written "
            "by hpfcan, or a .csv/.parquet table with columns x_m, y_m, snr_db"
        )
    n_t = cfg.base_station.antennas
    h = source["h"]
    if h is not None and h.shape[-1] != n_t:
        raise ConfigError(
            f"channel.path: {path}: the map has {h.shape[-1]} antenna(s) but "
            f"base_station.antennas is {n_t}"
        )
    columns = {"snr_db": source["snr_db"][:, None]}
    if h is not None:
        columns["h_re"], columns["h_im"] = h.real, h.imag
        if "snr_zf_db" in source:
            columns["snr_zf_db"] = source["snr_zf_db"][:, None]
    for name in ("path_loss_db", "shadow_fading_db"):
        if name in source:
            columns[name] = source[name][:, None]
    names = list(columns)
    widths = [columns[n].shape[1] for n in names]
    stacked = np.concatenate([columns[n] for n in names], axis=1)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    targets = np.stack([xx.ravel(), yy.ravel()], axis=-1)
    out = _resample(source["points"], source["grid"], stacked, targets)
    uncovered = _fill_near_edges(source["points"], stacked, targets, out)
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
    snr_db = split["snr_db"][:, 0].reshape(shape)
    if h is not None:
        h_grid = (split["h_re"] + 1j * split["h_im"]).reshape(*shape, n_t)
        if "snr_zf_db" in split:
            snr_zf_db = split["snr_zf_db"][:, 0].reshape(shape)
        else:
            ratio = np.sum(np.abs(h_grid) ** 2, axis=-1) / np.abs(h_grid[..., 0]) ** 2
            with np.errstate(divide="ignore", invalid="ignore"):
                snr_zf_db = snr_db + 10 * np.log10(ratio)
    else:
        h_grid = np.full((*shape, n_t), np.nan + 1j * np.nan)
        snr_zf_db = np.full(shape, np.nan)
    walls, _ = wall_crossings(cfg, xx, yy)
    nan = np.full(shape, np.nan)
    return {
        "h": h_grid,
        "snr_db": snr_db,
        "snr_zf_db": snr_zf_db,
        "path_loss_db": split["path_loss_db"][:, 0].reshape(shape)
        if "path_loss_db" in split
        else nan,
        "shadow_fading_db": (
            split["shadow_fading_db"][:, 0].reshape(shape) if "shadow_fading_db" in split else nan
        ),
        "los": walls == 0,
        "walls": walls,
        "near_field": np.zeros(shape, dtype=bool),
    }


register_channel_model("file", file_channel)
