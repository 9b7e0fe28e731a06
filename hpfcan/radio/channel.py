"""Channel maps: the complex BS-to-cell channel h(p) at every grid cell, and the SNR it gives.

`h` is the narrowband channel for unit transmit power, so that ``|h_s|^2`` is the power gain
of element s (``10^((-path_loss_db + shadow_fading_db)/10)`` on average). From it:

- ``snr_db = tx_power_dbm + 10 log10 |h_0|^2 - noise_power_dbm`` (reference antenna),
- ``snr_zf_db = tx_power_dbm + 10 log10 ||h||^2 - noise_power_dbm`` (ZF = MRT, eq. 20).

The models that fill a map live in :mod:`hpfcan.radio.models`; each registers a builder with
:func:`register_channel_model`, and :func:`compute_channel_map` calls the one the scenario's
``channel.model`` names.

Saved as ``channel.npz`` (:meth:`ChannelMap.save`): ``x_m`` (nx,), ``y_m`` (ny,) and arrays
indexed ``[iy, ix]``: ``h`` (ny, nx, n_T) complex128, ``snr_db``, ``snr_zf_db``,
``path_loss_db``, ``shadow_fading_db``, ``los`` (bool), ``walls`` (int; both absent for a map
from outside, ``file``, which knows nothing of the scenario's obstacles), ``near_field``
(bool: distance below the model's validity and clipped), plus scalars ``model``,
``tx_power_dbm``, ``noise_power_dbm``, ``frequency_hz``, ``resolution_m``, ``plan_map`` and
``sampling``; with ``plan_map = "local_mean"`` also ``snr_mean_db`` and ``snr_zf_mean_db``.

What the aware planner plans on is :meth:`ChannelMap.planning_snr_db`: the SNR map itself
(``plan_map = "instantaneous"``) or its local mean (``"local_mean"``, ``winner2_a1`` only).
How the SNR is read off at points of a path (:meth:`ChannelMap.sample_snr_db`) is
``sampling``: ``"bilinear"`` interpolation of the dB map (the deterministic models, whose maps
are smooth), ``"nearest"`` (the cell's own value: spatially white fading), ``"exact"``
(h evaluated at the points by the model's `evaluator`, for fading varying within a cell), or
``"source"`` (an outside map read at its own points by its `source`, never from the resampled
cells). An evaluator or a source is not saved, so a loaded map samples bilinearly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Protocol

import numpy as np

from hpfcan.errors import ConfigError, ResultsError
from hpfcan.radio.beamforming import gain_to_snr_db, reference_gain, zf_gain
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.grid import bilinear
from hpfcan.scenario.workspace import Workspace

__all__ = [
    "ChannelMap",
    "ChannelEvaluator",
    "CHANNEL_MODELS",
    "compute_channel_map",
    "register_channel_model",
]


class PointSampler(Protocol):
    """An outside map that gives its SNR at arbitrary points from its own data points."""

    def snr_db_at(self, xy_m: np.ndarray, kind: str) -> np.ndarray:
        """SNR [dB] of `kind` (``"reference"`` or ``"zf"``) at points `xy_m` (..., 2) [m]."""


class ChannelEvaluator(Protocol):
    """A channel model that can evaluate h exactly at arbitrary points."""

    def channel_at(self, xy_m: np.ndarray) -> np.ndarray:
        """h (..., n_T) for unit transmit power at points `xy_m` (..., 2) [m]."""


#: Fields of :class:`ChannelMap` that are optional in a saved ``channel.npz``.
_OPTIONAL_FIELDS = ("plan_map", "sampling", "snr_mean_db", "snr_zf_mean_db", "los", "walls")
#: Fields of :class:`ChannelMap` that hold code, not data, and are never saved.
_NOT_SAVED = ("evaluator", "source")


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
    los: np.ndarray | None
    walls: np.ndarray | None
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
    source: PointSampler | None = None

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
        if self.sampling == "source" and self.source is not None:
            return self.source.snr_db_at(xy_m, kind)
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
        geometry = (
            "an outside map (no LOS or wall data)"
            if self.los is None
            else f"{100 * np.mean(~self.los):.0f} % of cells NLOS"
        )
        return (
            f"channel {self.model}: SNR {np.min(self.snr_db[free]):.1f} .. "
            f"{np.max(self.snr_db[free]):.1f} dB (reference antenna), {geometry}"
        )

    def save(self, path: str | Path) -> None:
        """Write the map as a compressed ``.npz`` (documented in the module docstring)."""
        values = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name not in _NOT_SAVED and getattr(self, f.name) is not None
        }
        np.savez_compressed(path, **values)

    @classmethod
    def load(cls, path: str | Path) -> ChannelMap:
        """Read a map written by :meth:`save` (``exact`` sampling becomes ``bilinear``)."""
        names = [f.name for f in fields(cls) if f.name not in _NOT_SAVED]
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
        if values.get("sampling") in ("exact", "source"):
            values["sampling"] = "bilinear"
        for name in ("los", "walls"):
            values.setdefault(name, None)
        for name in ("tx_power_dbm", "noise_power_dbm", "frequency_hz", "resolution_m"):
            values[name] = float(values[name])
        return cls(**values)


#: Channel model name -> function(cfg, ws) returning the arrays h, path_loss_db,
#: shadow_fading_db, los, walls, near_field over the grid, and optionally any other
#: :class:`ChannelMap` field (``snr_db``/``snr_zf_db`` replace the maps derived from h).
#: Models add themselves with :func:`register_channel_model` (see :mod:`hpfcan.radio.models`).
CHANNEL_MODELS: dict[str, Callable[[ScenarioConfig, Workspace], dict]] = {}


def register_channel_model(name: str, build: Callable[[ScenarioConfig, Workspace], dict]) -> None:
    """Make `build` the channel model called `name` (the scenario's ``channel.model``)."""
    if name in CHANNEL_MODELS:
        raise ValueError(f"channel model {name!r} is registered twice")
    CHANNEL_MODELS[name] = build


def compute_channel_map(cfg: ScenarioConfig, ws: Workspace) -> ChannelMap:
    """Evaluate the scenario's channel model on every cell and derive both SNR maps."""
    try:
        build = CHANNEL_MODELS[cfg.channel.model]
    except KeyError:
        raise ConfigError(
            f"channel.model: {cfg.channel.model!r} is not a registered channel model "
            f"(registered: {', '.join(sorted(CHANNEL_MODELS))})"
        ) from None
    arrays = build(cfg, ws)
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
