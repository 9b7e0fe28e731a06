"""Measuring the channel: the one place that reads the true map for the channel predictor.

:func:`measure` returns the SNR the robot would measure at given points, as a
:class:`~hpfcan.radio.prediction.Measurements` object (nothing else of the map leaves this
function): the true SNR of the map's `kind` (``reference`` or ``zf``), read at cell centres
from the map itself and elsewhere as the path metrics read it
(:meth:`~hpfcan.radio.channel.ChannelMap.sample_snr_db`), plus white Gaussian noise of std
`noise_db` [dB] drawn from `rng`.
"""

from __future__ import annotations

import numpy as np

from hpfcan.radio.channel import ChannelMap
from hpfcan.radio.prediction import Measurements

__all__ = ["measure", "measure_cells"]


def measure(
    channel: ChannelMap, xy_m: np.ndarray, kind: str, noise_db: float, rng: np.random.Generator
) -> Measurements:
    """Noisy SNR measurements [dB] at points (N, 2) [m]."""
    xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    return _noisy(xy, channel.sample_snr_db(xy, kind), noise_db, rng)


def measure_cells(
    channel: ChannelMap,
    cells: tuple[np.ndarray, np.ndarray],
    kind: str,
    noise_db: float,
    rng: np.random.Generator,
) -> Measurements:
    """Noisy SNR measurements at the centres of cells ``(iy, ix)``: the map's own values."""
    iy, ix = (np.asarray(c, dtype=int) for c in cells)
    xy = np.column_stack([channel.x_m[ix], channel.y_m[iy]])
    return _noisy(xy, channel.snr_field_db(kind)[iy, ix], noise_db, rng)


def _noisy(xy, snr_db, noise_db: float, rng: np.random.Generator) -> Measurements:
    noise = rng.normal(0.0, noise_db, len(xy)) if noise_db > 0 else 0.0
    return Measurements(xy, np.asarray(snr_db, dtype=float) + noise, noise_db)
