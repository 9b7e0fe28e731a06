"""Deterministic direct-ray channels: ``free_space`` and ``log_distance`` (no fading).

LOS/NLOS is decided by whether the straight ray from the BS array centre to the cell centre
crosses an obstacle; the wall term of the crossed obstacles (``channel.wall_rule`` for
``log_distance``, every wall for ``free_space``: Friis holds none) is added to the path loss of
:mod:`hpfcan.radio.pathloss`; each element carries the phase of the direct ray:
``h_s = 10^(-L/20) exp(-j k d) exp(j k x_s u_x)``.
"""

from __future__ import annotations

import numpy as np

from hpfcan.radio.antenna import steering_vector, wavelength_m
from hpfcan.radio.channel import register_channel_model
from hpfcan.radio.pathloss import (
    A1_MIN_VALID_DISTANCE_M,
    free_space_path_loss_db,
    wall_crossings,
    winner_a1_path_loss_db,
)
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.workspace import Workspace

__all__ = ["geometric_channel"]


def geometric_channel(cfg: ScenarioConfig, ws: Workspace, model: str) -> dict:
    """Deterministic direct-ray channel shared by `free_space` and `log_distance`."""
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    bs_x, bs_y = cfg.base_station.position_m
    dx, dy = xx - bs_x, yy - bs_y
    distance = np.hypot(dx, dy)
    clipped = np.maximum(distance, cfg.channel.min_distance_m)
    rule = "every_wall" if model == "free_space" else cfg.channel.wall_rule
    walls, wall_loss_db = wall_crossings(cfg, xx, yy, rule)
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


register_channel_model("free_space", lambda cfg, ws: geometric_channel(cfg, ws, "free_space"))
register_channel_model("log_distance", lambda cfg, ws: geometric_channel(cfg, ws, "log_distance"))
