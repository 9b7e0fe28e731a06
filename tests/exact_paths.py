"""An exact, independent check that a polyline never enters a blocked cell.

Cell ``(iy, ix)`` is the open box ``(ix h, (ix+1) h) x (iy h, (iy+1) h)``; the room is the
closed box ``[0, nx h] x [0, ny h]``. A closed segment enters a cell when it shares a point with
the open box, a corner cut included. Decided in rational arithmetic (every float is a rational)
by Liang-Barsky clipping: the segment ``p + t d``, ``0 <= t <= 1``, meets the open box iff the
open parameter intervals of the two slabs and ``[0, 1]`` overlap. Floats only pre-select the
cells near each segment (every cell a segment can touch lies within one cell of its ends).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np


def _enters_cell(p0, p1, ix: int, iy: int, h: float) -> bool:
    lower, upper = [], []
    for start, end, lo, hi in (
        (p0[0], p1[0], Fraction(ix * h), Fraction((ix + 1) * h)),
        (p0[1], p1[1], Fraction(iy * h), Fraction((iy + 1) * h)),
    ):
        delta = end - start
        if delta == 0:
            if not lo < start < hi:
                return False
            continue
        t_lo, t_hi = (lo - start) / delta, (hi - start) / delta
        lower.append(min(t_lo, t_hi))
        upper.append(max(t_lo, t_hi))
    # the closed [0, 1] meets the open slab intersection (a, b)
    a, b = max(lower, default=Fraction(-1)), min(upper, default=Fraction(2))
    return a < b and a < 1 and b > 0


def first_violation(blocked: np.ndarray, h: float, xy_m: np.ndarray):
    """The first segment (index, a, b) of the polyline that leaves the room or enters a cell
    where `blocked` is True; None when there is none."""
    ny, nx = blocked.shape
    width, height = Fraction(nx * h), Fraction(ny * h)
    points = [(Fraction(float(x)), Fraction(float(y))) for x, y in xy_m]
    for k, (p0, p1) in enumerate(zip(points[:-1], points[1:], strict=True)):
        if min(p0[0], p1[0]) < 0 or min(p0[1], p1[1]) < 0:
            return k, xy_m[k], xy_m[k + 1]
        if max(p0[0], p1[0]) > width or max(p0[1], p1[1]) > height:
            return k, xy_m[k], xy_m[k + 1]
        lo = np.floor(np.minimum(xy_m[k], xy_m[k + 1]) / h).astype(int) - 1
        hi = np.floor(np.maximum(xy_m[k], xy_m[k + 1]) / h).astype(int) + 1
        for iy in range(max(lo[1], 0), min(hi[1], ny - 1) + 1):
            for ix in range(max(lo[0], 0), min(hi[0], nx - 1) + 1):
                if blocked[iy, ix] and _enters_cell(p0, p1, ix, iy, h):
                    return k, xy_m[k], xy_m[k + 1]
    return None
