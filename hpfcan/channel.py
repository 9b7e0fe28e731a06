"""Channel maps: the complex BS-to-cell channel h(p) at every grid cell, and the SNR it gives.

`h` is the narrowband channel for unit transmit power, so that ``|h_s|^2`` is the power gain
of element s (``10^((-path_loss_db + shadow_fading_db)/10)`` on average). From it:

- ``snr_db = tx_power_dbm + 10 log10 |h_0|^2 - noise_power_dbm`` (reference antenna),
- ``snr_zf_db = tx_power_dbm + 10 log10 ||h||^2 - noise_power_dbm`` (ZF = MRT, eq. 20).

Deterministic geometric models (``free_space``, ``log_distance``, see
:class:`hpfcan.config.ChannelConfig`) decide LOS/NLOS by whether the straight ray from the BS
array centre to the cell centre crosses an obstacle, add the `loss_db` of every crossed
obstacle, and give each element the phase of the direct ray:
``h_s = 10^(-L/20) exp(-j k d) exp(j k x_s u_x)``.

Saved as ``channel.npz`` (:meth:`ChannelMap.save`): ``x_m`` (nx,), ``y_m`` (ny,) and arrays
indexed ``[iy, ix]``: ``h`` (ny, nx, n_T) complex128, ``snr_db``, ``snr_zf_db``,
``path_loss_db``, ``shadow_fading_db``, ``los`` (bool), ``walls`` (int), ``near_field``
(bool: distance below the model's validity and clipped), plus scalars ``model``,
``tx_power_dbm``, ``noise_power_dbm``, ``frequency_hz``, ``resolution_m``, ``plan_map`` and
``sampling``; with ``plan_map = "local_mean"`` also ``snr_mean_db`` and ``snr_zf_mean_db``.

What the aware planner plans on is :meth:`ChannelMap.planning_snr_db`: the SNR map itself
(``plan_map = "instantaneous"``) or its local mean (``"local_mean"``, ``winner2_a1`` only).
How the SNR is read off at points of a path (:meth:`ChannelMap.sample_snr_db`) is
``sampling``: ``"bilinear"`` interpolation of the dB map (the deterministic models, whose maps
are smooth), ``"nearest"`` (the cell's own value: spatially white fading), or ``"exact"``
(h evaluated at the points by the model's `evaluator`, for fading varying within a cell; an
evaluator is not saved, so a loaded map samples bilinearly).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol

import numpy as np

from hpfcan._grid import bilinear
from hpfcan.antenna import steering_vector, wavelength_m
from hpfcan.beamforming import gain_to_snr_db, reference_gain, zf_gain
from hpfcan.config import ScenarioConfig
from hpfcan.errors import ResultsError
from hpfcan.geometry import crossed_by_rays
from hpfcan.workspace import Workspace

__all__ = [
    "ChannelMap",
    "compute_channel_map",
    "free_space_path_loss_db",
    "winner_a1_path_loss_db",
    "wall_crossings",
    "CHANNEL_MODELS",
]

#: WINNER II A1 path-loss coefficients (A, B, C): PL = A log10 d + B + C log10(f / 5 GHz) [dB].
A1_LOS = (18.7, 46.8, 20.0)
A1_NLOS = (36.8, 43.8, 20.0)
#: Lower end of the A1 validity range [m]; closer cells are flagged `near_field`.
A1_MIN_VALID_DISTANCE_M = 3.0


class ChannelEvaluator(Protocol):
    """A channel model that can evaluate h exactly at arbitrary points."""

    def channel_at(self, xy_m: np.ndarray) -> np.ndarray:
        """h (..., n_T) for unit transmit power at points `xy_m` (..., 2) [m]."""


#: Fields of :class:`ChannelMap` that are optional in a saved ``channel.npz``.
_OPTIONAL_FIELDS = ("plan_map", "sampling", "snr_mean_db", "snr_zf_mean_db")


@dataclass(frozen=True, eq=False)
class ChannelMap:
    """Channel and SNR over the grid; see the module docstring for every array."""

    x_m: np.ndarray
    y_m: np.ndarray
    h: np.ndarray
    snr_db: np.ndarray
    snr_zf_db: np.ndarray
    path_loss_db: np.ndarray
    shadow_fading_db: np.ndarray
    los: np.ndarray
    walls: np.ndarray
    near_field: np.ndarray
    model: str
    tx_power_dbm: float
    noise_power_dbm: float
    frequency_hz: float
    resolution_m: float
    plan_map: str = "instantaneous"
    sampling: str = "bilinear"
    snr_mean_db: np.ndarray | None = None
    snr_zf_mean_db: np.ndarray | None = None
    evaluator: ChannelEvaluator | None = None

    @property
    def has_zf(self) -> bool:
        """False when the map holds no per-antenna channel (ZF cannot be evaluated)."""
        return bool(np.all(np.isfinite(self.snr_zf_db)))

    def snr_field_db(self, kind: str) -> np.ndarray:
        """The SNR map (ny, nx) [dB] of `kind` ``"reference"`` or ``"zf"``."""
        return {"reference": self.snr_db, "zf": self.snr_zf_db}[kind]

    def planning_snr_db(self, kind: str) -> np.ndarray:
        """The map (ny, nx) [dB] the aware planner uses for `kind`: see ``plan_map``."""
        if self.plan_map == "local_mean":
            return {"reference": self.snr_mean_db, "zf": self.snr_zf_mean_db}[kind]
        return self.snr_field_db(kind)

    def sample_snr_db(self, xy_m: np.ndarray, kind: str = "reference") -> np.ndarray:
        """SNR [dB] at arbitrary points (..., 2), read off as ``sampling`` says."""
        if self.sampling == "exact" and self.evaluator is not None:
            h = self.evaluator.channel_at(xy_m)
            gain = reference_gain(h) if kind == "reference" else zf_gain(h)
            return gain_to_snr_db(gain, self.tx_power_dbm, self.noise_power_dbm)
        if self.sampling == "nearest":
            xy = np.asarray(xy_m, dtype=float)
            ny, nx = self.snr_db.shape
            ix = np.clip(np.floor(xy[..., 0] / self.resolution_m).astype(int), 0, nx - 1)
            iy = np.clip(np.floor(xy[..., 1] / self.resolution_m).astype(int), 0, ny - 1)
            return self.snr_field_db(kind)[iy, ix]
        return bilinear(self.snr_field_db(kind), self.resolution_m, xy_m)

    def summary(self) -> str:
        """One line for the CLI."""
        free = np.isfinite(self.snr_db)
        return (
            f"channel {self.model}: SNR {np.min(self.snr_db[free]):.1f} .. "
            f"{np.max(self.snr_db[free]):.1f} dB (reference antenna), "
            f"{100 * np.mean(~self.los):.0f} % of cells NLOS"
        )

    def save(self, path: str | Path) -> None:
        """Write the map as a compressed ``.npz`` (documented in the module docstring)."""
        values = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name != "evaluator" and getattr(self, f.name) is not None
        }
        np.savez_compressed(path, **values)

    @classmethod
    def load(cls, path: str | Path) -> ChannelMap:
        """Read a map written by :meth:`save` (``exact`` sampling becomes ``bilinear``)."""
        names = [f.name for f in fields(cls) if f.name != "evaluator"]
        try:
            with np.load(path, allow_pickle=False) as data:
                values = {
                    name: data[name]
                    for name in names
                    if name not in _OPTIONAL_FIELDS or name in data.files
                }
        except (OSError, KeyError, ValueError) as err:
            raise ResultsError(f"{path}: not a channel map written by hpfcan ({err})") from None
        for name in ("model", "plan_map", "sampling"):
            if name in values:
                values[name] = str(values[name])
        if values.get("sampling") == "exact":
            values["sampling"] = "bilinear"
        for name in ("tx_power_dbm", "noise_power_dbm", "frequency_hz", "resolution_m"):
            values[name] = float(values[name])
        return cls(**values)


def free_space_path_loss_db(distance_m: np.ndarray, frequency_hz: float) -> np.ndarray:
    """Friis free-space loss 20 log10(4 pi d / lambda) [dB]."""
    return 20 * np.log10(4 * np.pi * np.asarray(distance_m) / wavelength_m(frequency_hz))


def winner_a1_path_loss_db(distance_m: np.ndarray, frequency_hz: float, los: np.ndarray):
    """WINNER II A1 path loss without wall terms [dB]: A log10 d + B + C log10(f/5 GHz)."""
    d = np.asarray(distance_m, dtype=float)
    f_term = np.log10(frequency_hz / 5e9)
    pl_los = A1_LOS[0] * np.log10(d) + A1_LOS[1] + A1_LOS[2] * f_term
    pl_nlos = A1_NLOS[0] * np.log10(d) + A1_NLOS[1] + A1_NLOS[2] * f_term
    return np.where(los, pl_los, pl_nlos)


def wall_crossings(cfg: ScenarioConfig, x: np.ndarray, y: np.ndarray):
    """Count and summed `loss_db` of the obstacles crossed by the rays BS -> (x, y)."""
    walls = np.zeros(np.shape(x), dtype=np.int32)
    loss_db = np.zeros(np.shape(x))
    for shape in cfg.workspace.obstacles:
        crossed = crossed_by_rays(shape, cfg.base_station.position_m, x, y)
        walls += crossed
        loss_db += np.where(crossed, shape.loss_db, 0.0)
    return walls, loss_db


def _geometric_channel(cfg: ScenarioConfig, ws: Workspace, model: str) -> dict:
    """Deterministic direct-ray channel shared by `free_space` and `log_distance`."""
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    bs_x, bs_y = cfg.base_station.position_m
    dx, dy = xx - bs_x, yy - bs_y
    distance = np.hypot(dx, dy)
    clipped = np.maximum(distance, cfg.channel.min_distance_m)
    walls, wall_loss_db = wall_crossings(cfg, xx, yy)
    los = walls == 0
    freq = cfg.radio.frequency_hz
    if model == "free_space":
        path_loss_db = free_space_path_loss_db(clipped, freq) + wall_loss_db
        near_field = distance < cfg.channel.min_distance_m
    else:
        path_loss_db = winner_a1_path_loss_db(clipped, freq, los) + wall_loss_db
        near_field = distance < A1_MIN_VALID_DISTANCE_M
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(distance > 0, dx / distance, 0.0)
    k = 2 * np.pi / wavelength_m(freq)
    bs = cfg.base_station
    a = steering_vector(ux, bs.antennas, bs.spacing_wavelengths, freq)
    h = (10 ** (-path_loss_db / 20) * np.exp(-1j * k * distance))[..., None] * a
    return {
        "h": h,
        "path_loss_db": path_loss_db,
        "shadow_fading_db": np.zeros_like(path_loss_db),
        "los": los,
        "walls": walls,
        "near_field": near_field,
    }


def _winner2_a1(cfg: ScenarioConfig, ws: Workspace) -> dict:
    from hpfcan.winner import winner_a1_channel

    return winner_a1_channel(cfg, ws)


def _file(cfg: ScenarioConfig, ws: Workspace) -> dict:
    from hpfcan.channel_file import file_channel

    return file_channel(cfg, ws)


#: Channel model name -> function(cfg, ws) returning the arrays h, path_loss_db,
#: shadow_fading_db, los, walls, near_field over the grid, and optionally any other
#: :class:`ChannelMap` field (``snr_db``/``snr_zf_db`` replace the maps derived from h).
CHANNEL_MODELS: dict[str, Callable[[ScenarioConfig, Workspace], dict]] = {
    "free_space": lambda cfg, ws: _geometric_channel(cfg, ws, "free_space"),
    "log_distance": lambda cfg, ws: _geometric_channel(cfg, ws, "log_distance"),
    "winner2_a1": _winner2_a1,
    "file": _file,
}


def compute_channel_map(cfg: ScenarioConfig, ws: Workspace) -> ChannelMap:
    """Evaluate the scenario's channel model on every cell and derive both SNR maps."""
    arrays = CHANNEL_MODELS[cfg.channel.model](cfg, ws)
    h = arrays["h"]
    radio = cfg.radio
    derived = {
        "snr_db": gain_to_snr_db(reference_gain(h), radio.tx_power_dbm, radio.noise_power_dbm),
        "snr_zf_db": gain_to_snr_db(zf_gain(h), radio.tx_power_dbm, radio.noise_power_dbm),
    }
    return ChannelMap(
        x_m=ws.x_m,
        y_m=ws.y_m,
        model=cfg.channel.model,
        tx_power_dbm=radio.tx_power_dbm,
        noise_power_dbm=radio.noise_power_dbm,
        frequency_hz=radio.frequency_hz,
        resolution_m=ws.resolution_m,
        **{**derived, **arrays},
    )
