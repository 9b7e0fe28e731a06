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
``tx_power_dbm``, ``noise_power_dbm``, ``frequency_hz``, ``resolution_m``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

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

    @property
    def has_zf(self) -> bool:
        """False when the map holds no per-antenna channel (ZF cannot be evaluated)."""
        return bool(np.all(np.isfinite(self.snr_zf_db)))

    def snr_field_db(self, kind: str) -> np.ndarray:
        """The SNR map (ny, nx) [dB] of `kind` ``"reference"`` or ``"zf"``."""
        return {"reference": self.snr_db, "zf": self.snr_zf_db}[kind]

    def sample_snr_db(self, xy_m: np.ndarray, kind: str = "reference") -> np.ndarray:
        """SNR [dB] at arbitrary points (..., 2): bilinear interpolation of the dB map."""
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
        np.savez_compressed(path, **{f.name: getattr(self, f.name) for f in fields(self)})

    @classmethod
    def load(cls, path: str | Path) -> ChannelMap:
        """Read a map written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                values = {f.name: data[f.name] for f in fields(cls)}
        except (OSError, KeyError, ValueError) as err:
            raise ResultsError(f"{path}: not a channel map written by hpfcan ({err})") from None
        for name in ("model",):
            values[name] = str(values[name])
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


#: Channel model name -> function(cfg, ws) returning the arrays h, path_loss_db,
#: shadow_fading_db, los, walls, near_field over the grid.
CHANNEL_MODELS: dict[str, Callable[[ScenarioConfig, Workspace], dict]] = {
    "free_space": lambda cfg, ws: _geometric_channel(cfg, ws, "free_space"),
    "log_distance": lambda cfg, ws: _geometric_channel(cfg, ws, "log_distance"),
}


def compute_channel_map(cfg: ScenarioConfig, ws: Workspace) -> ChannelMap:
    """Evaluate the scenario's channel model on every cell and derive both SNR maps."""
    arrays = CHANNEL_MODELS[cfg.channel.model](cfg, ws)
    h = arrays["h"]
    radio = cfg.radio
    return ChannelMap(
        x_m=ws.x_m,
        y_m=ws.y_m,
        snr_db=gain_to_snr_db(reference_gain(h), radio.tx_power_dbm, radio.noise_power_dbm),
        snr_zf_db=gain_to_snr_db(zf_gain(h), radio.tx_power_dbm, radio.noise_power_dbm),
        model=cfg.channel.model,
        tx_power_dbm=radio.tx_power_dbm,
        noise_power_dbm=radio.noise_power_dbm,
        frequency_hz=radio.frequency_hz,
        resolution_m=ws.resolution_m,
        **arrays,
    )
