"""Paths from a potential field: the start circle S, rho on it, and the streamline to the goal.

Gradient interpolation: d phi/dx lives on vertical faces and d phi/dy on horizontal faces
(a staggered, MAC-style layout, see :class:`~hpfcan.planning.potential.PotentialField`);
each component is interpolated bilinearly on its own staggered grid. A closed face (obstacle,
other region or room border) carries a zero normal derivative, so the interpolated normal
velocity vanishes on every wall face (except within half a cell of a convex corner, where the
tracer slides).

Start point (eqs. 7-9): rho on the start circle S is sampled by
:mod:`hpfcan.planning.start_circle`; the path starts at the free point of S with the largest rho.

Streamline (eq. 10): ``dp/ds = -grad phi / |grad phi|`` in arc length s, classical RK4 with a
fixed step (`step_m`, default h/4). A step whose straight segment would enter a blocked cell
first slides along the wall (the component that enters the blocked cell is dropped: near a
convex corner the interpolated field is not exactly wall-tangent), then is halved (up to 8
times); the trace stops with a status:

- ``reached``: within `goal_tolerance_m` of the goal (the goal is then appended),
- ``stagnated``: |grad phi| vanished, or the path made no net progress over 256 steps,
- ``max_steps``: longer than `max_path_factor` x (width + height),
- ``blocked``: no step size avoids an obstacle (should not happen on a converged field),
- ``start_blocked``: no point of S is free.

Path safety, exact: every segment of a path (the start to its point of S, each streamline
step, the last step to the goal) is tested against the blocked cells by separating axes
(:func:`_segment_free`), not by sampling points on it, so no segment ever enters the interior
of a blocked cell, a cut corner included; a segment through the very corner of a blocked cell
is refused too (see `CORNER_MARGIN`), one along its face is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from hpfcan.planning.potential import PotentialField

if TYPE_CHECKING:
    from hpfcan.planning.start_circle import StartCircle

__all__ = [
    "Trajectory",
    "interpolate_face_gradients",
    "trace_streamline",
    "trace_from_best_start",
    "resample_by_arc_length",
    "arc_length_m",
    "point_at_arc_length",
    "gradient_at",
    "segment_is_free",
    "STATUS",
    "jit_cache_is_warm",
]

STATUS = ("reached", "stagnated", "max_steps", "blocked", "start_blocked")
_PROGRESS_WINDOW = 256


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A traced path.

    Attributes
    ----------
    xy_m : (T, 2) ndarray
        Points of the path [m], from the point on S to the goal (if reached).
    status : str
        One of :data:`STATUS`.
    start_angle_deg : float
        Angle of the chosen point of S, counter-clockwise from +x [deg].
    rho_start : float
        rho = gamma |grad phi| at that point [1/m, times the conductivity unit].
    """

    xy_m: np.ndarray
    status: str
    start_angle_deg: float
    rho_start: float

    @property
    def reached(self) -> bool:
        """True when the trace ended at the goal."""
        return self.status == "reached"

    @property
    def length_m(self) -> float:
        """Arc length of the polyline [m]."""
        return float(np.sum(np.hypot(*np.diff(self.xy_m, axis=0).T)))


@njit(cache=True)
def _interp_faces(gx, gy, h, x, y):
    """Bilinear interpolation of the staggered face gradients at (x, y)."""
    ny = gx.shape[0]
    nx = gy.shape[1]
    # d/dx at (ix h, (iy + 0.5) h), ix = 0..nx, iy = 0..ny-1
    fx = min(max(x / h, 0.0), float(nx))
    fy = min(max(y / h - 0.5, 0.0), float(ny - 1))
    i = min(int(fx), nx - 1)
    j = min(int(fy), max(ny - 2, 0))
    tx = fx - i
    ty = fy - j
    j1 = min(j + 1, ny - 1)
    vx = (
        gx[j, i] * (1 - tx) * (1 - ty)
        + gx[j, i + 1] * tx * (1 - ty)
        + gx[j1, i] * (1 - tx) * ty
        + gx[j1, i + 1] * tx * ty
    )
    # d/dy at ((ix + 0.5) h, iy h), ix = 0..nx-1, iy = 0..ny
    fx = min(max(x / h - 0.5, 0.0), float(nx - 1))
    fy = min(max(y / h, 0.0), float(ny))
    i = min(int(fx), max(nx - 2, 0))
    j = min(int(fy), ny - 1)
    tx = fx - i
    ty = fy - j
    i1 = min(i + 1, nx - 1)
    vy = (
        gy[j, i] * (1 - tx) * (1 - ty)
        + gy[j, i1] * tx * (1 - ty)
        + gy[j + 1, i] * (1 - tx) * ty
        + gy[j + 1, i1] * tx * ty
    )
    return vx, vy


@njit(cache=True)
def _gradient_many(gx, gy, h, points):
    out = np.empty_like(points)
    for k in range(points.shape[0]):
        out[k, 0], out[k, 1] = _interp_faces(gx, gy, h, points[k, 0], points[k, 1])
    return out


@njit(cache=True)
def _is_free(blocked, h, x, y):
    ny, nx = blocked.shape
    if x < 0.0 or y < 0.0 or x >= nx * h or y >= ny * h:
        return False
    return not blocked[int(y / h), int(x / h)]


#: A corner of a blocked cell closer than this share of a cell to a segment's line counts as
#: touched (the line test is the only one computed with round-off; this keeps it on the safe side).
CORNER_MARGIN = 1e-9


@njit(cache=True)
def _segment_free(blocked, h, x0, y0, x1, y1):
    """True when the closed segment stays in the room and enters no blocked cell.

    Exact, by separating axes: the segment misses the open cell ``(a, b) x (c, d)`` iff its
    x-range ends at or before a or starts at or after b, or the same in y, or all four cell
    corners lie on one side of its line, ``s_k = dx (c_k,y - y0) - dy (c_k,x - x0)`` of one
    sign. A corner on the line (within ``CORNER_MARGIN h``) counts as touched, so a segment
    through a grid vertex next to a blocked cell is refused, and a segment along a cell face is
    allowed. Cost: the cells of the segment's bounding box (see :func:`_path_free`).
    """
    ny, nx = blocked.shape
    xmin, xmax = min(x0, x1), max(x0, x1)
    ymin, ymax = min(y0, y1), max(y0, y1)
    if xmin < 0.0 or ymin < 0.0 or xmax > nx * h or ymax > ny * h:
        return False
    dx, dy = x1 - x0, y1 - y0
    tol = CORNER_MARGIN * h * math.hypot(dx, dy)
    point = dx == 0.0 and dy == 0.0
    for j in range(max(int(ymin / h) - 1, 0), min(int(ymax / h) + 2, ny)):
        c, d = j * h, (j + 1) * h
        if ymax <= c or ymin >= d:
            continue
        for i in range(max(int(xmin / h) - 1, 0), min(int(xmax / h) + 2, nx)):
            if not blocked[j, i]:
                continue
            a, b = i * h, (i + 1) * h
            if xmax <= a or xmin >= b:
                continue
            if point:
                return False
            s_lo = min(dx * (c - y0) - dy * (a - x0), dx * (c - y0) - dy * (b - x0))
            s_hi = max(dx * (c - y0) - dy * (a - x0), dx * (c - y0) - dy * (b - x0))
            s_lo = min(s_lo, dx * (d - y0) - dy * (a - x0), dx * (d - y0) - dy * (b - x0))
            s_hi = max(s_hi, dx * (d - y0) - dy * (a - x0), dx * (d - y0) - dy * (b - x0))
            if s_lo >= tol or s_hi <= -tol:
                continue
            return False
    return True


#: Longest piece :func:`_path_free` hands to :func:`_segment_free` [cells] (bounds its cost).
_PIECE_CELLS = 4


@njit(cache=True)
def _path_free(blocked, h, x0, y0, x1, y1):
    """:func:`_segment_free` for a segment of any length, in pieces of at most 4 cells."""
    pieces = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (_PIECE_CELLS * h))))
    xa, ya = x0, y0
    for k in range(1, pieces + 1):
        t = k / pieces
        xb = x1 if k == pieces else x0 + t * (x1 - x0)
        yb = y1 if k == pieces else y0 + t * (y1 - y0)
        if not _segment_free(blocked, h, xa, ya, xb, yb):
            return False
        xa, ya = xb, yb
    return True


@njit(cache=True)
def _rays_free(blocked, h, x0, y0, points):
    out = np.empty(points.shape[0], dtype=np.bool_)
    for k in range(points.shape[0]):
        out[k] = _path_free(blocked, h, x0, y0, points[k, 0], points[k, 1])
    return out


@njit(cache=True)
def _direction(gx, gy, h, x, y):
    """The unit descent direction -grad phi / |grad phi| at (x, y), and |grad phi| [1/m].

    |grad phi| is ``sqrt(vx^2 + vy^2)``, within an ulp of math.hypot, which cost the tracer's
    serial chain of four of these a step a third of its time. Below 1e-150 (the squares'
    underflow range) the field counts as stagnant: (0, 0, 0)."""
    vx, vy = _interp_faces(gx, gy, h, x, y)
    squares = vx * vx + vy * vy
    if squares < 1e-300:
        return 0.0, 0.0, 0.0
    norm = math.sqrt(squares)
    return -vx / norm, -vy / norm, norm


@njit(cache=True)
def _step_free(blocked, interior, h, x0, y0, x1, y1):
    """:func:`_path_free` of a streamline step, at once True for a step shorter than half a
    cell from a cell of `interior` (it stays inside that cell's 3 x 3 block of free cells,
    with half a cell to spare for the round-off of the cell index)."""
    ny, nx = interior.shape
    iy, ix = int(y0 / h), int(x0 / h)
    short = (x1 - x0) ** 2 + (y1 - y0) ** 2 < 0.25 * h * h
    if short and 0 <= iy < ny and 0 <= ix < nx and interior[iy, ix]:
        return True
    return _path_free(blocked, h, x0, y0, x1, y1)


@njit(cache=True)
def _trace(gx, gy, blocked, interior, h, x0, y0, xg, yg, step, tol, max_steps, out):
    """Fill `out` with the streamline; return (number of points, status code)."""
    out[0, 0] = x0
    out[0, 1] = y0
    n = 1
    x, y = x0, y0
    for it in range(max_steps):
        if math.hypot(x - xg, y - yg) <= tol and _path_free(blocked, h, x, y, xg, yg):
            out[n, 0] = xg
            out[n, 1] = yg
            return n + 1, 0
        if it >= _PROGRESS_WINDOW and it % _PROGRESS_WINDOW == 0:
            back = n - 1 - _PROGRESS_WINDOW
            if math.hypot(x - out[back, 0], y - out[back, 1]) < 4 * step:
                return n, 1
        d1x, d1y, norm = _direction(gx, gy, h, x, y)
        if norm == 0.0:
            return n, 1
        ds = step
        moved = False
        for _ in range(8):
            d2x, d2y, n2 = _direction(gx, gy, h, x + 0.5 * ds * d1x, y + 0.5 * ds * d1y)
            d3x, d3y, n3 = _direction(gx, gy, h, x + 0.5 * ds * d2x, y + 0.5 * ds * d2y)
            d4x, d4y, n4 = _direction(gx, gy, h, x + ds * d3x, y + ds * d3y)
            if n2 == 0.0 or n3 == 0.0 or n4 == 0.0:
                xn = x + ds * d1x
                yn = y + ds * d1y
            else:
                xn = x + ds * (d1x + 2 * d2x + 2 * d3x + d4x) / 6
                yn = y + ds * (d1y + 2 * d2y + 2 * d3y + d4y) / 6
            if _step_free(blocked, interior, h, x, y, xn, yn):
                moved = True
                break
            # slide along the wall: drop the component of the step that enters the blocked
            # cell (within half a cell of a convex corner the interpolant is not wall-tangent)
            if abs(xn - x) >= abs(yn - y):
                first_x, first_y, second_x, second_y = xn, y, x, yn
            else:
                first_x, first_y, second_x, second_y = x, yn, xn, y
            if _step_free(blocked, interior, h, x, y, first_x, first_y):
                xn, yn = first_x, first_y
                moved = True
                break
            if _step_free(blocked, interior, h, x, y, second_x, second_y):
                xn, yn = second_x, second_y
                moved = True
                break
            ds *= 0.5
        if not moved:
            return n, 3
        if xn == x and yn == y:  # pressed straight into a wall: a stagnation point
            return n, 1
        x, y = xn, yn
        out[n, 0] = x
        out[n, 1] = y
        n += 1
    return n, 2


def segment_is_free(in_region: np.ndarray, resolution_m: float, a_m, b_m) -> bool:
    """True when the closed segment a -> b stays in the room and enters no cell outside
    `in_region` (exactly, a cut corner included; see :func:`_segment_free`)."""
    blocked = ~np.asarray(in_region, dtype=bool)
    (x0, y0), (x1, y1) = np.asarray(a_m, dtype=float), np.asarray(b_m, dtype=float)
    return bool(_path_free(blocked, float(resolution_m), x0, y0, x1, y1))


def gradient_at(field: PotentialField, xy_m: np.ndarray) -> np.ndarray:
    """Interpolated grad phi (..., 2) [1/m] at points (..., 2)."""
    h = field.operator.resolution_m
    return interpolate_face_gradients(field.grad_x, field.grad_y, h, xy_m).reshape(np.shape(xy_m))


def interpolate_face_gradients(grad_x, grad_y, h: float, xy_m) -> np.ndarray:
    """Staggered bilinear interpolation (k, 2) of face gradients (as in a PotentialField)."""
    pts = np.ascontiguousarray(np.asarray(xy_m, dtype=float).reshape(-1, 2))
    return _gradient_many(grad_x, grad_y, h, pts)


def trace_streamline(
    field: PotentialField,
    from_m,
    goal_m,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
    prefix_m=None,
) -> tuple[np.ndarray, str]:
    """Integrate ``dp/ds = -grad phi/|grad phi|`` from `from_m`; return points (T, 2) and status.

    With `prefix_m`, that point comes first (the start, for a path from a point of S).
    """
    op = field.operator
    max_steps = int(math.ceil(max_length_m / step_m))
    first = 0 if prefix_m is None else 1
    out = np.empty((max_steps + 2 + first, 2))
    if first:
        out[0] = prefix_m
    n, code = _trace(
        field.grad_x,
        field.grad_y,
        op.blocked,
        op.interior,
        op.resolution_m,
        float(from_m[0]),
        float(from_m[1]),
        float(goal_m[0]),
        float(goal_m[1]),
        step_m,
        goal_tolerance_m,
        max_steps,
        out[first:],
    )
    return out[: first + n].copy(), STATUS[code]


def trace_from_best_start(
    field: PotentialField,
    start_m,
    goal_m,
    circle: StartCircle,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
    index: int | None = None,
    angle_deg: float | None = None,
) -> Trajectory:
    """The path from point `index` of S, or from S at `angle_deg`, prefixed with the start.

    Default: the circle's rho maximum (eq. 8). A path from `angle_deg` (the edge paths of
    :func:`~hpfcan.planning.start_circle.route_spread`) has a NaN `rho_start`.
    """
    start = np.asarray(start_m, dtype=float)
    if angle_deg is not None:
        point, angle, rho = circle.point_at(angle_deg), float(angle_deg) % 360, float("nan")
    else:
        index = circle.best if index is None else index
        if index < 0 or not np.isfinite(circle.rho[index]):
            return Trajectory(start[None, :], "start_blocked", float("nan"), float("nan"))
        point, angle = circle.points_m[index], float(circle.angles_deg[index])
        rho = float(circle.rho[index])
    xy, status = trace_streamline(
        field, point, goal_m, step_m, goal_tolerance_m, max_length_m, prefix_m=start
    )
    return Trajectory(xy, status, angle, rho)


def arc_length_m(xy_m: np.ndarray) -> np.ndarray:
    """Cumulative arc length (T,) [m] at the vertices of a polyline (T, 2)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy_m, axis=0).T))])


def point_at_arc_length(xy_m: np.ndarray, s_m: np.ndarray) -> np.ndarray:
    """Points (K, 2) at arc lengths `s_m` (K,) along the polyline (T, 2); clamped to its ends."""
    return _points_at(xy_m, arc_length_m(xy_m), s_m)


def _points_at(xy_m: np.ndarray, s_vertices: np.ndarray, s_m: np.ndarray) -> np.ndarray:
    """:func:`point_at_arc_length` given the vertices' arc lengths `s_vertices` (T,)."""
    keep = np.concatenate([[True], np.diff(s_vertices) > 0])
    return np.column_stack(
        [
            np.interp(s_m, s_vertices[keep], xy_m[keep, 0]),
            np.interp(s_m, s_vertices[keep], xy_m[keep, 1]),
        ]
    )


def resample_by_arc_length(xy_m: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `spacing_m` of arc length, end point included: (s (K,), xy (K, 2)).

    The end point is appended when the path is more than 1e-9 m longer than the last
    multiple of `spacing_m`; each point is the linear interpolation along its segment (one
    compiled pass, :func:`_resample`, bit for bit the :func:`arc_length_m` and
    ``numpy.interp`` formulas).
    """
    xy = np.ascontiguousarray(xy_m, dtype=float)
    if not np.isfinite(xy).all():
        raise ValueError("cannot resample a path with non-finite points")
    return _resample(xy, float(spacing_m))


@njit(cache=True)
def _resample(xy, spacing):
    """:func:`resample_by_arc_length` of a finite path (T, 2).

    Arc length ``s_i = s_(i-1) + hypot(p_i - p_(i-1))`` (a running sum, as ``numpy.cumsum``);
    vertices without progress in s are skipped, as ``numpy.interp`` needs increasing
    abscissae; a sample at s in [s_a, s_b) gets ``p_a + (s - s_a) (p_b - p_a) / (s_b - s_a)``
    per coordinate, in ``numpy.interp``'s order of operations (and its NaN fallback).
    """
    t = xy.shape[0]
    s_vertices = np.empty(t)
    s_vertices[0] = 0.0
    for i in range(1, t):
        step = math.hypot(xy[i, 0] - xy[i - 1, 0], xy[i, 1] - xy[i - 1, 1])
        s_vertices[i] = s_vertices[i - 1] + step
    total = s_vertices[t - 1]
    count = int(math.floor(total / spacing + 1e-9)) + 1
    with_end = total - (count - 1) * spacing > 1e-9
    s = np.empty(count + 1 if with_end else count)
    for k in range(count):
        s[k] = k * spacing
    if with_end:
        s[count] = total
    kept = np.empty(t, dtype=np.int64)
    kept[0] = 0
    n_kept = 1
    for i in range(1, t):
        if s_vertices[i] - s_vertices[i - 1] > 0:
            kept[n_kept] = i
            n_kept += 1
    out = np.empty((s.size, 2))
    j = 0
    for k in range(s.size):
        at = s[k]
        while j + 1 < n_kept and s_vertices[kept[j + 1]] <= at:
            j += 1
        a = kept[j]
        if j == n_kept - 1 or s_vertices[a] == at:
            out[k, 0] = xy[a, 0]
            out[k, 1] = xy[a, 1]
            continue
        b = kept[j + 1]
        for c in range(2):
            slope = (xy[b, c] - xy[a, c]) / (s_vertices[b] - s_vertices[a])
            value = slope * (at - s_vertices[a]) + xy[a, c]
            if math.isnan(value):
                value = slope * (at - s_vertices[b]) + xy[b, c]
                if math.isnan(value) and xy[a, c] == xy[b, c]:
                    value = xy[a, c]
            out[k, c] = value
    return s, out


def jit_cache_is_warm() -> bool:
    """True when numba's on-disk cache already holds the compiled tracer (``_trace``).

    The first call of a ``cache=True`` function compiles it (tens of seconds) and writes an
    index file beside the module (or under ``NUMBA_CACHE_DIR``); later processes load it. A
    numba without that cache layout counts as warm, so no note is printed then.
    """
    try:
        index = Path(_trace._cache._cache_file._index_path)
    except AttributeError:
        return True
    return index.is_file()
