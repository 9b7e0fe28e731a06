"""Large-scale path loss [dB] and the obstacle losses along the straight BS-to-point ray.

- Free space (Friis): ``PL = 20 log10(4 pi d / lambda)``.
- WINNER II A1 (indoor office, D1.1.2 Table 4-4): ``PL = A log10 d + B + C log10(f / 5 GHz)``
  with (A, B, C) = (18.7, 46.8, 20) in LOS and (36.8, 43.8, 20) in NLOS (the corridor-to-room
  fit), valid for 3 m < d < 100 m.
- Obstacles crossed by the ray BS -> p add their ``loss_db`` (:func:`wall_crossings`).
"""

from __future__ import annotations

import numpy as np

from hpfcan.radio.antenna import wavelength_m
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.geometry import crossed_by_rays

__all__ = [
    "A1_LOS",
    "A1_NLOS",
    "A1_MIN_VALID_DISTANCE_M",
    "free_space_path_loss_db",
    "winner_a1_path_loss_db",
    "wall_crossings",
]

#: WINNER II A1 path-loss coefficients (A, B, C): PL = A log10 d + B + C log10(f / 5 GHz) [dB].
A1_LOS = (18.7, 46.8, 20.0)
A1_NLOS = (36.8, 43.8, 20.0)
#: Lower end of the A1 validity range [m]; closer cells are flagged `near_field`.
A1_MIN_VALID_DISTANCE_M = 3.0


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
