"""Quantities the paper's propositions are about, measured along traced paths.

- ``rho(p) = gamma(p) |grad phi(p)|`` (eq. 9) along a path: Proposition 1 claims it is constant
  along every streamline of eq. 10. `docs/method.md` ("What holds and
  what does not") shows that ``d rho / ds = -rho div(t)`` instead, so it is constant only where the
  equipotentials are straight and parallel; :func:`rho_along_path` measures it.
- ``Upsilon_gamma = integral ds / gamma`` equals ``integral_0^1 dphi / rho`` exactly along a
  streamline (since ``dphi = -|grad phi| ds``); :func:`upsilon_phi_integral` evaluates the
  right-hand side from phi and rho sampled on the path, an independent check of the
  ``integral ds / gamma`` of :mod:`hpfcan.pipeline.metrics`.
- :func:`hausdorff_m` (path convergence) and :func:`dcz_exit` (how far a path started in a dead
  zone travels before it leaves it for good).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage

from hpfcan.planning.potential import PotentialField
from hpfcan.planning.trajectory import gradient_at
from hpfcan.scenario.grid import bilinear, cell_index

__all__ = [
    "phi_along_path",
    "rho_along_path",
    "RhoVariation",
    "rho_variation",
    "upsilon_phi_integral",
    "hausdorff_m",
    "dcz_exit",
]


def _filled_phi(field: PotentialField) -> np.ndarray:
    """phi with every cell outside the region given its nearest region value (Neumann-like)."""
    outside = np.isnan(field.phi)
    if not outside.any():
        return field.phi
    _, (iy, ix) = ndimage.distance_transform_edt(outside, return_indices=True)
    return field.phi[iy, ix]


def phi_along_path(field: PotentialField, xy_m: np.ndarray) -> np.ndarray:
    """Bilinear phi at the points (K, 2) of a path (cells off the region extended by nearest)."""
    return bilinear(_filled_phi(field), field.operator.resolution_m, xy_m)


def rho_along_path(field: PotentialField, xy_m: np.ndarray) -> np.ndarray:
    """rho = gamma |grad phi| at the points (K, 2): gamma of the cell, interpolated gradient."""
    op = field.operator
    grad = gradient_at(field, xy_m)
    iy, ix = cell_index(xy_m, op.resolution_m, op.shape)
    return op.gamma[iy, ix] * np.hypot(grad[:, 0], grad[:, 1])


@dataclass(frozen=True)
class RhoVariation:
    """rho along one path, away from the point source and sink (phi in [phi_low, phi_high])."""

    rho_min: float
    rho_max: float
    rho_start: float
    ratio_max_min: float
    relative_std: float
    phi_low: float
    phi_high: float


def rho_variation(
    field: PotentialField, xy_m: np.ndarray, phi_low: float = 0.05, phi_high: float = 0.95
) -> RhoVariation:
    """Range and relative spread of rho along a path, trimmed to phi_low <= phi <= phi_high.

    The trim removes the neighbourhoods of the single-cell start and goal, where
    |grad phi| is singular in the continuum and grid-dependent in the discretisation.
    """
    phi = phi_along_path(field, xy_m)
    rho = rho_along_path(field, xy_m)
    keep = (phi >= phi_low) & (phi <= phi_high) & np.isfinite(rho)
    core = rho[keep]
    return RhoVariation(
        rho_min=float(core.min()),
        rho_max=float(core.max()),
        rho_start=float(rho[1]) if len(rho) > 1 else float("nan"),
        ratio_max_min=float(core.max() / core.min()),
        relative_std=float(core.std() / core.mean()),
        phi_low=phi_low,
        phi_high=phi_high,
    )


def upsilon_phi_integral(field: PotentialField, xy_m: np.ndarray) -> tuple[float, float]:
    """(integral ds / gamma, integral dphi / rho) along a densely traced streamline.

    Both use the trapezoid rule on the trace points; gamma is the planner's conductivity (linear
    SNR with its floor, as in the potential), so the two agree when the path follows
    -grad phi. The interval next to each end is excluded (the point source and sink).
    """
    from scipy.integrate import trapezoid  # here, not at the top: slow to import

    op = field.operator
    inner = xy_m[1:-1]
    iy, ix = cell_index(inner, op.resolution_m, op.shape)
    gamma = op.gamma[iy, ix]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(inner, axis=0).T))])
    by_length = float(trapezoid(1.0 / gamma, s))
    phi = phi_along_path(field, inner)
    rho = rho_along_path(field, inner)
    by_potential = float(trapezoid(1.0 / rho, -phi))
    return by_length, by_potential


#: Every this many points of a are scanned first (:func:`_directed_hausdorff_sq`).
_HAUSDORFF_STRIDE = 16


@njit(cache=True)
def _nearest_sq(x, y, b, origin, bound):
    """(squared distance, index) of the point of b nearest (x, y), scanning outwards from
    `origin`; stops early at the first point within `bound` (squared)."""
    m = b.shape[0]
    if m == 0:
        return np.inf, origin
    nearest = (x - b[origin, 0]) ** 2 + (y - b[origin, 1]) ** 2
    nearest_j = origin
    if nearest <= bound:
        return nearest, nearest_j
    for t in range(1, m):
        up, down = origin + t, origin - t
        if up >= m and down < 0:
            break
        for j in (up, down):
            if 0 <= j < m:
                d = (x - b[j, 0]) ** 2 + (y - b[j, 1]) ** 2
                if d < nearest:
                    nearest = d
                    nearest_j = j
                    if d <= bound:
                        return nearest, nearest_j
    return nearest, nearest_j


@njit(cache=True)
def _directed_hausdorff_sq(a, b, floor_sq):
    """``max(floor_sq, max_i min_j |a_i - b_j|^2)``, exact, with the early break of Taha &
    Hanbury.

    A point of a stops its scan of b as soon as some b_j is within the running maximum (it
    cannot raise it); the maximum starts at `floor_sq`. The scan runs outwards from the
    previous point's nearest b_j, which for two paths traversed in the same direction is
    usually next to this point's; every :data:`_HAUSDORFF_STRIDE`-th point of a goes first,
    so the running maximum is near the final one early (a point scanned before it would scan
    all of b). Neither order changes the result: each point's minimum is exact whenever it can
    raise the maximum.
    """
    worst = floor_sq
    for first in (True, False):
        origin = 0
        for i in range(a.shape[0]):
            if (i % _HAUSDORFF_STRIDE == 0) != first:
                continue
            nearest, origin = _nearest_sq(a[i, 0], a[i, 1], b, origin, worst)
            worst = max(worst, nearest)
    return worst


def hausdorff_m(a_xy: np.ndarray, b_xy: np.ndarray, at_least_m: float = 0.0) -> float:
    """Symmetric Hausdorff distance H [m] between two polylines given by their points, or
    `at_least_m` when H is not larger (a cheaper answer to "is H <= d?": each point's scan
    stops at the first point within d). The comparison is on squares, as the scans'; H above
    `at_least_m` is the exact value. The second directed distance starts from the first
    (only a larger one matters).
    """
    a = np.ascontiguousarray(a_xy, dtype=float)
    b = np.ascontiguousarray(b_xy, dtype=float)
    floor_sq = at_least_m * at_least_m
    worst = _directed_hausdorff_sq(b, a, _directed_hausdorff_sq(a, b, floor_sq))
    return at_least_m if worst <= floor_sq else float(np.sqrt(worst))


def dcz_exit(s_m: np.ndarray, in_dcz: np.ndarray) -> dict[str, float | bool]:
    """Where a path leaves the dead zone it starts in.

    Returns ``starts_in_dcz``, ``first_exit_m`` (arc length of the first sample outside),
    ``final_exit_m`` (arc length after which no sample is in a DCZ; NaN if the path ends in
    one) and ``reentries`` (how many times it enters a DCZ again after the first exit).
    """
    in_dcz = np.asarray(in_dcz, dtype=bool)
    outside = np.flatnonzero(~in_dcz)
    first = float(s_m[outside[0]]) if outside.size else float("nan")
    inside = np.flatnonzero(in_dcz)
    if not inside.size:
        final = 0.0
    elif inside[-1] == len(in_dcz) - 1:
        final = float("nan")
    else:
        final = float(s_m[inside[-1] + 1])
    entries = int(np.sum(in_dcz[1:] & ~in_dcz[:-1]))
    return {
        "starts_in_dcz": bool(in_dcz[0]),
        "first_exit_m": first,
        "final_exit_m": final,
        "reentries": entries,
    }
