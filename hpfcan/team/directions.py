"""The unit direction ``h(p) / ||h(p)||`` of the channel from the BS array to any point p.

Multi-user SINR depends on the channels' directions (how far apart the robots' beams are),
not only on their gains. Where a direction comes from:

- the deterministic direct-ray models (``free_space``, ``log_distance``): the array steering
  vector towards p, ``a(u_x) / sqrt(n_T)`` (exact; the common phase of h is irrelevant),
- a model with an exact evaluator (``winner2_a1``, spatial mode): h at p, normalised,
- anything else (``winner2_a1`` independent mode, outside maps): the channel of the cell that
  holds p, normalised.

The channel's *gain* along a path is read off the map as every single-robot metric is
(:meth:`hpfcan.radio.channel.ChannelMap.sample_snr_db`), so a team of one robot reproduces
the single-robot numbers exactly.
"""

from __future__ import annotations

import numpy as np

from hpfcan.errors import ConfigError
from hpfcan.radio.antenna import steering_vector
from hpfcan.radio.channel import ChannelMap
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["DIRECT_RAY_MODELS", "channel_directions", "grid_directions"]

#: Models whose channel is the direct ray: its direction is the steering vector.
DIRECT_RAY_MODELS = ("free_space", "log_distance")


def _normalise(h: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(h, axis=-1, keepdims=True)
    return np.divide(h, norm, out=np.zeros_like(h), where=norm > 0)


def _steering_towards(cfg: ScenarioConfig, xy_m: np.ndarray) -> np.ndarray:
    bs = cfg.base_station
    d = np.asarray(xy_m, dtype=float) - np.asarray(bs.position_m)
    r = np.hypot(d[..., 0], d[..., 1])
    ux = np.divide(d[..., 0], r, out=np.zeros_like(r), where=r > 0)
    a = steering_vector(ux, bs.antennas, bs.spacing_wavelengths, cfg.radio.frequency_hz)
    return a / np.sqrt(bs.antennas)


def _require_per_antenna(channel: ChannelMap) -> None:
    if not channel.has_zf:
        raise ConfigError(
            "agents: a multi-robot scenario needs the per-antenna channel, and this map has "
            "none (an outside map without h{s}_re/h{s}_im columns)"
        )


def channel_directions(cfg: ScenarioConfig, channel: ChannelMap, xy_m: np.ndarray) -> np.ndarray:
    """Unit channel vectors (..., n_T) at points `xy_m` (..., 2) [m]."""
    if channel.model in DIRECT_RAY_MODELS:
        return _steering_towards(cfg, xy_m)
    _require_per_antenna(channel)
    if channel.sampling == "exact" and channel.evaluator is not None:
        return _normalise(channel.evaluator.channel_at(xy_m))
    xy = np.asarray(xy_m, dtype=float)
    ny, nx = channel.snr_db.shape
    ix = np.clip(np.floor(xy[..., 0] / channel.resolution_m).astype(int), 0, nx - 1)
    iy = np.clip(np.floor(xy[..., 1] / channel.resolution_m).astype(int), 0, ny - 1)
    return _normalise(channel.h[iy, ix])


def grid_directions(cfg: ScenarioConfig, channel: ChannelMap) -> np.ndarray:
    """Unit channel vectors (ny, nx, n_T) at every cell centre."""
    if channel.model in DIRECT_RAY_MODELS:
        xx, yy = np.meshgrid(channel.x_m, channel.y_m)
        return _steering_towards(cfg, np.stack([xx, yy], axis=-1))
    _require_per_antenna(channel)
    return _normalise(channel.h)
