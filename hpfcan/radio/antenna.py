"""Base-station antenna array: a uniform linear array (ULA) along the x axis.

Element s = 0 .. n_T-1 sits at ``x_s = (s - (n_T - 1)/2) d`` relative to the array centre,
with spacing ``d = spacing_wavelengths * lambda``. For a plane wave leaving the array in the
unit direction u, element s sees the phase ``k r_s . u = k x_s u_x`` (k = 2 pi / lambda), the
convention of the WINNER II MATLAB code (`docs/channel-models.md`). Element 0 is
the reference antenna used for SNR without beamforming.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SPEED_OF_LIGHT_M_S", "wavelength_m", "element_offsets_m", "steering_vector"]

SPEED_OF_LIGHT_M_S = 299_792_458.0


def wavelength_m(frequency_hz: float) -> float:
    """lambda = c / f [m]."""
    return SPEED_OF_LIGHT_M_S / frequency_hz


def element_offsets_m(antennas: int, spacing_wavelengths: float, frequency_hz: float) -> np.ndarray:
    """x offsets (n_T,) of the elements from the array centre [m]."""
    spacing_m = spacing_wavelengths * wavelength_m(frequency_hz)
    return (np.arange(antennas) - (antennas - 1) / 2) * spacing_m


def steering_vector(
    ux: np.ndarray, antennas: int, spacing_wavelengths: float, frequency_hz: float
) -> np.ndarray:
    """Array response ``a_s = exp(j k x_s u_x)`` (..., n_T) for direction cosines `ux` along x."""
    k = 2 * np.pi / wavelength_m(frequency_hz)
    offsets = element_offsets_m(antennas, spacing_wavelengths, frequency_hz)
    return np.exp(1j * k * np.asarray(ux)[..., None] * offsets)
