"""Large-scale path loss [dB] and the obstacle losses along the straight BS-to-point ray.

- Free space (Friis): ``PL = 20 log10(4 pi d / lambda)``.
- WINNER II A1 (indoor office, D1.1.2 Table 4-4): ``PL = A log10 d + B + C log10(f / 5 GHz)``
  with (A, B, C) = (18.7, 46.8, 20) in LOS and (36.8, 43.8, 20) in NLOS (the corridor-to-room
  fit), valid for 3 m < d < 100 m.
- Obstacles crossed by the ray BS -> p add a wall term (:func:`wall_crossings`); with a robot
  map, every run of occupied map cells along the ray is one more crossed obstacle
  (:mod:`hpfcan.scenario.raster` gives the exact rule).

Wall rule (``channel.wall_rule``, :data:`WALL_RULES`). The A1 NLOS fit was measured through
walls and already holds the first one: A1 adds ``X_w (n_w - 1)`` for n_w walls. With ``a1``
(the default of ``log_distance`` and ``winner2_a1``) every crossed obstacle adds its `loss_db`
except the one with the largest loss, which the fit holds; with ``every_wall`` each crossed
obstacle adds its full `loss_db` (the first wall counted twice; the rule before issue 10).
A1's walls all have one X_w, so its tables cannot say which of several different obstacles is
"the first"; the largest is the choice that does not depend on the order along the ray (losses
in dB commute) and the only one under which adding an obstacle to a ray never costs more than
its own `loss_db` (were the first along the ray the one held, a 5 dB pillar put in front of a
12 dB wall would add 12 dB). ``free_space`` (Friis) holds no wall and charges every wall.
"""

from __future__ import annotations

import numpy as np

from hpfcan.radio.antenna import wavelength_m
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.geometry import crossed_by_rays
from hpfcan.scenario.workspace import map_raster

__all__ = [
    "A1_LOS",
    "A1_NLOS",
    "A1_MIN_VALID_DISTANCE_M",
    "free_space_path_loss_db",
    "winner_a1_path_loss_db",
    "wall_crossings",
    "WALL_RULES",
]

#: WINNER II A1 path-loss coefficients (A, B, C): PL = A log10 d + B + C log10(f / 5 GHz) [dB].
A1_LOS = (18.7, 46.8, 20.0)
A1_NLOS = (36.8, 43.8, 20.0)
#: Lower end of the A1 validity range [m]; closer cells are flagged `near_field`.
A1_MIN_VALID_DISTANCE_M = 3.0
#: ``channel.wall_rule`` values (module docstring): the largest crossed loss is in the NLOS fit
#: (``a1``), or none is (``every_wall``).
WALL_RULES = ("a1", "every_wall")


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


def wall_crossings(cfg: ScenarioConfig, x: np.ndarray, y: np.ndarray, rule: str = "every_wall"):
    """Count of the obstacles crossed by the rays BS -> (x, y) and their wall term [dB].

    `rule` (:data:`WALL_RULES`): ``every_wall`` sums the crossed `loss_db`; ``a1`` leaves out
    the largest of them, the wall the A1 NLOS fit holds (module docstring).
    """
    if rule not in WALL_RULES:
        raise ValueError(f"unknown wall rule {rule!r}; use one of {WALL_RULES}")
    walls = np.zeros(np.shape(x), dtype=np.int32)
    loss_db = np.zeros(np.shape(x))
    largest_db = np.zeros(np.shape(x))
    for shape in cfg.workspace.obstacles:
        crossed = crossed_by_rays(shape, cfg.base_station.position_m, x, y)
        walls += crossed
        loss_db += np.where(crossed, shape.loss_db, 0.0)
        largest_db = np.where(crossed, np.maximum(largest_db, shape.loss_db), largest_db)
    raster = map_raster(cfg.workspace)
    if raster is not None:
        map_walls, map_loss_db, map_largest_db = raster.wall_crossings(
            cfg.base_station.position_m, x, y
        )
        walls += map_walls
        loss_db += map_loss_db
        largest_db = np.maximum(largest_db, map_largest_db)
    return walls, loss_db - largest_db if rule == "a1" else loss_db
