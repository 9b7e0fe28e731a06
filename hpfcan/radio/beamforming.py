"""Transmit beamforming at the base station (paper sec. V) and the SNR it yields.

For a single-antenna user with channel h in C^{n_T}, the paper's zero-forcing precoder (eq. 20)

    w = h (h^H h)^{-1} / || h (h^H h)^{-1} ||_2

reduces to maximum-ratio transmission w = h / ||h||, and the received SNR is
``P |h^H w|^2 / sigma^2 = P ||h||^2 / sigma^2`` (the Cauchy-Schwarz maximum). Without
beamforming the BS transmits from its reference antenna (element 0): ``P |h_0|^2 / sigma^2``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["zf_precoder", "beamformed_gain", "reference_gain", "zf_gain", "gain_to_snr_db"]


def zf_precoder(H: np.ndarray) -> np.ndarray:
    """Zero-forcing precoder (eq. 20) for channels `H` (..., n_T, K): unit-norm columns.

    ``W~ = H (H^H H)^{-1}`` makes ``H^H W~`` diagonal (no inter-user interference); each column
    is then normalised to unit power.
    """
    H = np.asarray(H, dtype=complex)
    gram = np.conj(np.swapaxes(H, -1, -2)) @ H
    W = H @ np.linalg.inv(gram)
    return W / np.linalg.norm(W, axis=-2, keepdims=True)


def beamformed_gain(h: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Power gain ``|h^H w|^2`` of precoder `w` (..., n_T) on channel `h` (..., n_T)."""
    return np.abs(np.sum(np.conj(h) * w, axis=-1)) ** 2


def reference_gain(h: np.ndarray) -> np.ndarray:
    """``|h_0|^2``: the reference antenna alone, no beamforming."""
    return np.abs(np.asarray(h)[..., 0]) ** 2


def zf_gain(h: np.ndarray) -> np.ndarray:
    """``||h||^2``: the gain of eq. 20 for one user (equal to MRT), computed in closed form."""
    return np.sum(np.abs(np.asarray(h)) ** 2, axis=-1)


def gain_to_snr_db(gain: np.ndarray, tx_power_dbm: float, noise_power_dbm: float) -> np.ndarray:
    """SNR [dB] = tx power [dBm] + 10 log10(gain) - noise power [dBm]; a zero gain gives -inf."""
    with np.errstate(divide="ignore"):
        return tx_power_dbm + 10 * np.log10(gain) - noise_power_dbm
