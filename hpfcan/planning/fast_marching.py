"""Fast marching for ``|grad T| = c`` with the value function held in double-double.

Why not a plain fast-marching code. The classic update solves the upwind quadratic in the
absolute values, ``sum_d (T - T_d)^2 = (h c)^2``: with T of order 1e6 and a step h c of 1e-3
the squares differ in the 18th digit and the step is lost (scikit-fmm leaves whole bright
regions at one constant T behind a dark one, where the descent then stagnates). Here the
update is solved for the increment ``delta = T - m`` over the smallest upwind value m, with
the other upwind values entering only as differences ``T_d - m``, so no square of a large
number is formed; and T itself is a double-double ``hi + lo`` (Dekker's two-sum), about 32
significant digits, so that a step of 1e-3 survives on a T of 1e25. The descent reads only
differences of T, which are exact to the same digits.

Scheme. Sethian's fast marching on the 4-neighbour grid: cells are accepted in increasing T
from a heap; a cell's trial value uses, along each axis, the smaller accepted neighbour T1
(first order, ``(T - T1) / h``) or, with ``order = 2`` and the next cell along that axis
accepted and ``T2 <= T1``, the second-order one-sided difference ``(3T - 4T1 + T2) / (2h)``;
the quadratic ``sum_d a_d (delta - b_d)^2 = (h c)^2`` (``a = 1, b = T1 - m`` or
``a = 9/4, b = (4 (T1 - m) - (T2 - m)) / 3``) takes its larger root when it is upwind
(``delta >= max b_d``), else the best one-axis update. Cells within ``SOURCE_RADIUS_CELLS`` of
the source start accepted with ``T = c |p - source|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.errors import SolverError

__all__ = ["MarchedField", "SOURCE_RADIUS_CELLS", "march"]

#: Cells whose centre lies within this many cells of the source (and sees it along a straight
#: segment inside the region) start accepted with the segment's cost. Second-order marching is
#: first order at a point source; a disc of 4 cells brings the error on a 4.6 m segment at
#: h = 0.05 m from 0.56 % (1.5 cells) to 0.14 %.
SOURCE_RADIUS_CELLS = 4.0
#: Midpoint-rule pieces of the cost integral along a source segment.
SOURCE_SAMPLES = 16


@njit(cache=True, inline="always")
def _two_sum(a, b):
    s = a + b
    bb = s - a
    err = (a - (s - bb)) + (b - bb)
    return s, err


@njit(cache=True, inline="always")
def _less(h1, l1, h2, l2):
    return h1 < h2 or (h1 == h2 and l1 < l2)


@njit(cache=True)
def _heap_push(keys_hi, keys_lo, cells, size, hi, lo, cell):
    i = size
    keys_hi[i] = hi
    keys_lo[i] = lo
    cells[i] = cell
    while i > 0:
        parent = (i - 1) // 2
        if _less(keys_hi[i], keys_lo[i], keys_hi[parent], keys_lo[parent]):
            keys_hi[i], keys_hi[parent] = keys_hi[parent], keys_hi[i]
            keys_lo[i], keys_lo[parent] = keys_lo[parent], keys_lo[i]
            cells[i], cells[parent] = cells[parent], cells[i]
            i = parent
        else:
            break
    return size + 1


@njit(cache=True)
def _heap_pop(keys_hi, keys_lo, cells, size):
    cell = cells[0]
    size -= 1
    keys_hi[0] = keys_hi[size]
    keys_lo[0] = keys_lo[size]
    cells[0] = cells[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        right = left + 1
        if right < size and _less(keys_hi[right], keys_lo[right], keys_hi[left], keys_lo[left]):
            child = right
        if _less(keys_hi[child], keys_lo[child], keys_hi[i], keys_lo[i]):
            keys_hi[i], keys_hi[child] = keys_hi[child], keys_hi[i]
            keys_lo[i], keys_lo[child] = keys_lo[child], keys_lo[i]
            cells[i], cells[child] = cells[child], cells[i]
            i = child
        else:
            break
    return cell, size


@njit(cache=True, inline="always")
def _upwind(hi, lo, known, iy, ix, dy, dx, order):
    """Along one axis (dy, dx): the smaller accepted neighbour T1 of cell (iy, ix) and, for
    second order, T2 beyond it when accepted and not above T1; as (has1, T1 hi, T1 lo, has2,
    T2 hi, T2 lo)."""
    ny, nx = hi.shape
    has1 = False
    has2 = False
    t1h = t1l = t2h = t2l = 0.0
    for step in (-1, 1):
        jy = iy + step * dy
        jx = ix + step * dx
        if jy < 0 or jy >= ny or jx < 0 or jx >= nx or not known[jy, jx]:
            continue
        if has1 and not _less(hi[jy, jx], lo[jy, jx], t1h, t1l):
            continue
        has1 = True
        t1h = hi[jy, jx]
        t1l = lo[jy, jx]
        has2 = False
        if order == 2:
            ky = jy + step * dy
            kx = jx + step * dx
            if (
                0 <= ky < ny
                and 0 <= kx < nx
                and known[ky, kx]
                and not _less(t1h, t1l, hi[ky, kx], lo[ky, kx])
            ):
                has2 = True
                t2h = hi[ky, kx]
                t2l = lo[ky, kx]
    return has1, t1h, t1l, has2, t2h, t2l


@njit(cache=True, inline="always")
def _coefficients(has1, t1h, t1l, has2, t2h, t2l, mh, ml):
    """(a, b) of one axis' term ``a (delta - b)^2`` relative to the reference m (a = 0: none)."""
    if not has1:
        return 0.0, 0.0
    u1 = (t1h - mh) + (t1l - ml)
    if has2:
        u2 = (t2h - mh) + (t2l - ml)
        return 2.25, (4.0 * u1 - u2) / 3.0
    return 1.0, u1


@njit(cache=True)
def _trial(hi, lo, known, cost, h, iy, ix, order):
    """Trial value (hi, lo) of cell (iy, ix) from its accepted neighbours (module docstring)."""
    xh1, xt1h, xt1l, xh2, xt2h, xt2l = _upwind(hi, lo, known, iy, ix, 0, 1, order)
    yh1, yt1h, yt1l, yh2, yt2h, yt2l = _upwind(hi, lo, known, iy, ix, 1, 0, order)
    # reference m: the smallest T1
    if xh1 and (not yh1 or _less(xt1h, xt1l, yt1h, yt1l)):
        mh, ml = xt1h, xt1l
    else:
        mh, ml = yt1h, yt1l
    ax, bx = _coefficients(xh1, xt1h, xt1l, xh2, xt2h, xt2l, mh, ml)
    ay, by = _coefficients(yh1, yt1h, yt1l, yh2, yt2h, yt2l, mh, ml)
    f = h * cost[iy, ix]
    # best one-axis update
    delta = np.inf
    if ax > 0:
        delta = min(delta, bx + f / math.sqrt(ax))
    if ay > 0:
        delta = min(delta, by + f / math.sqrt(ay))
    if ax > 0 and ay > 0:
        big_a = ax + ay
        big_b = ax * bx + ay * by
        big_c = ax * bx**2 + ay * by**2 - f * f
        disc = big_b * big_b - big_a * big_c
        if disc >= 0.0:
            two = (big_b + math.sqrt(disc)) / big_a
            if two >= max(bx, by) and two < delta:
                delta = two
    return _two_sum(mh, ml + delta)


@njit(cache=True)
def _march(cost, in_region, h, sx, sy, radius, order):
    ny, nx = cost.shape
    hi = np.full((ny, nx), np.inf)
    lo = np.zeros((ny, nx))
    known = np.zeros((ny, nx), dtype=np.bool_)
    # every acceptance (and every source cell) pushes at most 4 entries
    capacity = 4 * ny * nx + 16
    keys_hi = np.empty(capacity)
    keys_lo = np.empty(capacity)
    cells = np.empty(capacity, dtype=np.int64)
    size = 0
    n_source = 0
    for iy in range(ny):
        for ix in range(nx):
            if not in_region[iy, ix]:
                continue
            px = (ix + 0.5) * h
            py = (iy + 0.5) * h
            d = math.hypot(px - sx, py - sy)
            if d > radius:
                continue
            # the straight segment from the source, if it stays in the region: its cost by
            # the midpoint rule on SOURCE_SAMPLES pieces
            total = 0.0
            visible = True
            for k in range(SOURCE_SAMPLES):
                t = (k + 0.5) / SOURCE_SAMPLES
                qx = int(math.floor((sx + t * (px - sx)) / h))
                qy = int(math.floor((sy + t * (py - sy)) / h))
                if qx < 0 or qx >= nx or qy < 0 or qy >= ny or not in_region[qy, qx]:
                    visible = False
                    break
                total += cost[qy, qx]
            if visible:
                hi[iy, ix] = total / SOURCE_SAMPLES * d
                known[iy, ix] = True
                n_source += 1
    if n_source == 0:
        return hi, lo, n_source
    for iy in range(ny):
        for ix in range(nx):
            if not known[iy, ix]:
                continue
            for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
                jy = iy + dy
                jx = ix + dx
                if 0 <= jy < ny and 0 <= jx < nx and in_region[jy, jx] and not known[jy, jx]:
                    th, tl = _trial(hi, lo, known, cost, h, jy, jx, order)
                    if _less(th, tl, hi[jy, jx], lo[jy, jx]):
                        hi[jy, jx] = th
                        lo[jy, jx] = tl
                        size = _heap_push(keys_hi, keys_lo, cells, size, th, tl, jy * nx + jx)
    while size > 0:
        kh = keys_hi[0]
        kl = keys_lo[0]
        cell, size = _heap_pop(keys_hi, keys_lo, cells, size)
        iy = cell // nx
        ix = cell % nx
        if known[iy, ix] or kh != hi[iy, ix] or kl != lo[iy, ix]:
            continue  # a stale entry
        known[iy, ix] = True
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            jy = iy + dy
            jx = ix + dx
            if 0 <= jy < ny and 0 <= jx < nx and in_region[jy, jx] and not known[jy, jx]:
                th, tl = _trial(hi, lo, known, cost, h, jy, jx, order)
                if _less(th, tl, hi[jy, jx], lo[jy, jx]):
                    hi[jy, jx] = th
                    lo[jy, jx] = tl
                    size = _heap_push(keys_hi, keys_lo, cells, size, th, tl, jy * nx + jx)
    return hi, lo, n_source


@dataclass(frozen=True, eq=False)
class MarchedField:
    """The value function ``T = hi + lo`` (ny, nx) of a march; both arrays NaN outside it."""

    hi: np.ndarray
    lo: np.ndarray
    resolution_m: float

    @property
    def value(self) -> np.ndarray:
        """T rounded to float64 (NaN where the front did not go)."""
        return self.hi + self.lo

    def face_gradients(self) -> tuple[np.ndarray, np.ndarray]:
        """Staggered dT/dx (ny, nx + 1) and dT/dy (ny + 1, nx) from the double-double
        differences, zero on faces without two values (the layout of the potential field)."""
        ny, nx = self.hi.shape
        grad_x = np.zeros((ny, nx + 1))
        grad_y = np.zeros((ny + 1, nx))
        with np.errstate(invalid="ignore"):
            dx = (np.diff(self.hi, axis=1) + np.diff(self.lo, axis=1)) / self.resolution_m
            dy = (np.diff(self.hi, axis=0) + np.diff(self.lo, axis=0)) / self.resolution_m
        grad_x[:, 1:-1] = np.where(np.isfinite(dx), dx, 0.0)
        grad_y[1:-1, :] = np.where(np.isfinite(dy), dy, 0.0)
        return grad_x, grad_y

    def lower(self, a: tuple[int, int], b: tuple[int, int]) -> bool:
        """True when T at cell `a` (iy, ix) is below T at cell `b` (False if either is NaN)."""
        ha, hb = self.hi[a], self.hi[b]
        return bool(ha < hb or (ha == hb and self.lo[a] < self.lo[b]))


def march(
    cost: np.ndarray, in_region: np.ndarray, resolution_m: float, source_m, order: int = 2
) -> MarchedField:
    """Solve ``|grad T| = cost`` on the cells of `in_region`, T = 0 at the point `source_m`.

    `cost` (ny, nx) must be finite and positive on the region [cost unit per m]; cells outside
    it are obstacles. Raises :class:`~hpfcan.errors.SolverError` when no region cell sees
    the source.
    """
    in_region = np.ascontiguousarray(in_region, dtype=bool)
    cost = np.ascontiguousarray(np.where(in_region, cost, 1.0), dtype=float)
    if not np.all(np.isfinite(cost[in_region]) & (cost[in_region] > 0)):
        raise SolverError("the marching cost must be finite and positive on the region")
    h = float(resolution_m)
    hi, lo, sources = _march(
        cost, in_region, h, float(source_m[0]), float(source_m[1]), SOURCE_RADIUS_CELLS * h, order
    )
    if sources == 0:
        raise SolverError(
            f"the marching source ({source_m[0]:g}, {source_m[1]:g}) has no free cell around it"
        )
    reached = np.isfinite(hi)
    return MarchedField(np.where(reached, hi, np.nan), np.where(reached, lo, np.nan), h)
