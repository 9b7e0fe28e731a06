"""Downlink precoding for K single-antenna robots served at once by the n_T-element BS.

Robot k receives ``y_k = h_k^H x + n_k`` with ``x = sum_j sqrt(p_j) w_j s_j`` (unit-norm
beams ``w_j``, powers ``p_j`` summing to the total P, unit-power symbols, noise power
sigma^2), so its SINR is::

    SINR_k = p_k |h_k^H w_k|^2 / (sigma^2 + sum_{j != k} p_j |h_k^H w_j|^2).

- ``mrt``: ``w_k = h_k / ||h_k||`` (each robot's matched filter; the others' beams interfere).
- ``zf``: ``W = H^H (H H^H)^-1`` for the K x n_T matrix H of rows h_k^H, columns normalised
  (:func:`hpfcan.radio.beamforming.zf_precoder`): ``h_k^H w_j = 0`` for j != k, and
  ``|h_k^H w_k|^2 = 1 / [(H H^H)^-1]_kk = ||h_k||^2 eta_k`` with the ZF share
  ``eta_k = 1 - r^H R_o^+ r`` (:func:`zf_share`: R_o the Gram matrix of the other users' unit
  channels, r their inner products with user k's; a Schur complement). eta_k falls to 0 as
  user k's channel direction joins the others' span: ZF cannot serve users on one bearing,
  and :func:`zf_sinr` gives them SINR 0 where the explicit inverse would not exist. With one
  robot both precoders equal eq. 20.

Power split (``radio.power_allocation``): ``equal`` gives ``p_k = P / K``; ``max_min`` gives
the ZF powers that equalise the robots' SINR, ``p_k proportional to [(H H^H)^-1]_kk``
(the max-min fair split for ZF, where SINR_k = p_k / (sigma^2 [(H H^H)^-1]_kk); at instants
where ZF cannot serve some robot the split is equal). MRT uses the same split as ZF would,
so both precoders spend the same powers.

Channels here are in units where P = 1 and sigma^2 = 1: a channel of squared norm S has the
single-user ZF SNR S.
"""

from __future__ import annotations

import numpy as np

from hpfcan.radio.beamforming import zf_precoder

__all__ = ["PRECODERS", "mrt_precoder", "power_split", "precoder", "sinr", "zf_share", "zf_sinr"]

#: Singular values below this share of the largest count as zero in the ZF share.
ZF_RCOND = 1e-10

PRECODERS = ("mrt", "zf")


def mrt_precoder(H: np.ndarray) -> np.ndarray:
    """Matched-filter beams (..., n_T, K), unit-norm columns, for channel columns `H`."""
    H = np.asarray(H, dtype=complex)
    return H / np.linalg.norm(H, axis=-2, keepdims=True)


def precoder(kind: str, H: np.ndarray) -> np.ndarray:
    """Unit-norm beams (..., n_T, K) of precoder `kind` (``mrt`` or ``zf``) for channels `H`."""
    if kind == "mrt":
        return mrt_precoder(H)
    if kind == "zf":
        return zf_precoder(H)
    raise ValueError(f"unknown precoder {kind!r}; choose from {PRECODERS}")


def power_split(H: np.ndarray, allocation: str) -> np.ndarray:
    """Powers (..., K), summing to 1, of `allocation` for channel columns `H` (..., n_T, K)."""
    K = H.shape[-1]
    if allocation == "equal":
        return np.full(H.shape[:-2] + (K,), 1.0 / K)
    if allocation == "max_min":
        gain = np.sum(np.abs(H) ** 2, axis=-2) * zf_share(H)  # 1 / [(H^H H)^-1]_kk
        servable = (gain > 0).all(axis=-1, keepdims=True)  # else max-min is 0: split equally
        weight = np.where(servable, 1.0 / np.where(gain > 0, gain, 1.0), 1.0)
        return weight / weight.sum(axis=-1, keepdims=True)
    raise ValueError(f"unknown power allocation {allocation!r}; choose equal or max_min")


def sinr(H: np.ndarray, W: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """SINR (..., K) of every user for channels `H`, beams `W` (..., n_T, K) and `powers` (..., K).

    Units: total power 1, noise power 1 (see the module docstring).
    """
    coupling = np.abs(np.conj(np.swapaxes(H, -1, -2)) @ W) ** 2  # [k, j] = |h_k^H w_j|^2
    received = coupling * powers[..., None, :]
    signal = np.diagonal(received, axis1=-2, axis2=-1)
    return signal / (1.0 + received.sum(axis=-1) - signal)


def zf_share(H: np.ndarray) -> np.ndarray:
    """ZF share eta_k in [0, 1] (..., K) of every user for channel columns `H` (..., n_T, K)."""
    U = np.asarray(H, dtype=complex)
    U = U / np.linalg.norm(U, axis=-2, keepdims=True)
    K = U.shape[-1]
    share = np.ones(U.shape[:-2] + (K,))
    for k in range(K):
        others = np.delete(U, k, axis=-1)  # (..., n_T, K-1)
        if others.shape[-1] == 0:
            continue
        gram = np.conj(np.swapaxes(others, -1, -2)) @ others
        r = np.conj(np.swapaxes(others, -1, -2)) @ U[..., k : k + 1]  # (..., K-1, 1)
        projected = np.conj(np.swapaxes(r, -1, -2)) @ np.linalg.pinv(gram, rcond=ZF_RCOND) @ r
        share[..., k] = np.clip(1.0 - np.real(projected[..., 0, 0]), 0.0, 1.0)
    return share


def zf_sinr(H: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """ZF SINR (..., K) without forming W: ``p_k ||h_k||^2 eta_k`` (no interference)."""
    return powers * np.sum(np.abs(H) ** 2, axis=-2) * zf_share(H)
