"""Communication metrics of one path sampled uniformly in arc length.

With SNR samples gamma_i (linear) at arc lengths s_i [m] and eta = log2(1 + gamma) [bit/s/Hz]:

- ``mean_snr_db``: mean of the samples in dB; ``min_snr_db``: their minimum,
- ``dcz_fraction``: share of samples with SNR <= eps_D (the dead-zone threshold, dB),
- ``mean_cse_bps_hz``: mean of eta,
- ``upsilon``: the functional of eq. 19, ``integral ds / eta`` [m / (bit/s/Hz)], trapezoidal,
- ``upsilon_gamma``: ``integral ds / gamma`` [m], the form for which
  ``Upsilon = integral dphi / rho`` holds exactly along a streamline (`docs/method.md`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["path_metrics", "METRIC_COLUMNS"]

METRIC_COLUMNS = (
    "length_m",
    "mean_snr_db",
    "min_snr_db",
    "dcz_fraction",
    "mean_cse_bps_hz",
    "upsilon",
    "upsilon_gamma",
)


def _trapezoid(f: np.ndarray, s_m: np.ndarray) -> float:
    """``sum (s_i+1 - s_i) (f_i+1 + f_i) / 2``, the trapezoidal rule (scipy's operations)."""
    return float(np.sum((s_m[1:] - s_m[:-1]) * (f[1:] + f[:-1]) / 2.0))


def path_metrics(s_m: np.ndarray, snr_db: np.ndarray, dcz_threshold_db: float) -> dict[str, float]:
    """Metrics of :data:`METRIC_COLUMNS` for samples `snr_db` (K,) at arc lengths `s_m` (K,)."""
    gamma = 10.0 ** (np.asarray(snr_db) / 10.0)
    eta = np.log2(1.0 + gamma)
    with np.errstate(divide="ignore"):
        return {
            "length_m": float(s_m[-1] - s_m[0]),
            "mean_snr_db": float(np.mean(snr_db)),
            "min_snr_db": float(np.min(snr_db)),
            "dcz_fraction": float(np.mean(snr_db <= dcz_threshold_db)),
            "mean_cse_bps_hz": float(np.mean(eta)),
            "upsilon": _trapezoid(1.0 / eta, s_m) if len(s_m) > 1 else 0.0,
            "upsilon_gamma": _trapezoid(1.0 / gamma, s_m) if len(s_m) > 1 else 0.0,
        }
