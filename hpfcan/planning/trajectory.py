"""Paths from a potential field: the start circle S, rho on it, and the streamline to the goal.

Gradient interpolation: d phi/dx lives on vertical faces and d phi/dy on horizontal faces
(a staggered, MAC-style layout, see :class:`~hpfcan.planning.potential.PotentialField`);
each component is interpolated bilinearly on its own staggered grid. A closed face (obstacle,
other region or room border) carries a zero normal derivative, so the interpolated normal
velocity vanishes on every wall face (except within half a cell of a convex corner, where the
tracer slides).

Start point (eqs. 7-9): `start_directions` points ``p_k = p_S + r (cos a_k, sin a_k)`` on the
circle S of radius `start_radius_m`; ``rho_k = gamma(p_k) |grad phi(p_k)|`` (gamma of the cell
holding p_k); the path starts at the free point with the largest rho.

Streamline (eq. 10): ``dp/ds = -grad phi / |grad phi|`` in arc length s, classical RK4 with a
fixed step (`step_m`, default h/4, so a step never skips a cell). A step whose end, or whose
straight segment, would touch a blocked cell first slides along the wall (the component that
enters the blocked cell is dropped: near a convex corner the interpolated field is not exactly
wall-tangent), then is halved (up to 8 times); the trace stops with a status:

- ``reached``: within `goal_tolerance_m` of the goal (the goal is then appended),
- ``stagnated``: |grad phi| vanished, or the path made no net progress over 256 steps,
- ``max_steps``: longer than `max_path_factor` x (width + height),
- ``blocked``: no step size avoids an obstacle (should not happen on a converged field),
- ``start_blocked``: no point of S is free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.planning.potential import PotentialField
from hpfcan.scenario.grid import cell_index

__all__ = [
    "Trajectory",
    "StartCircle",
    "sample_start_circle",
    "trace_streamline",
    "trace_from_best_start",
    "resample_by_arc_length",
    "arc_length_m",
    "point_at_arc_length",
    "gradient_at",
    "STATUS",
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


@dataclass(frozen=True, eq=False)
class StartCircle:
    """rho sampled on S: angles (k,) [deg], points (k, 2) [m], rho (k,) (NaN where blocked)."""

    angles_deg: np.ndarray
    points_m: np.ndarray
    rho: np.ndarray

    @property
    def best(self) -> int:
        """Index of the largest rho among free points (-1 if none is free)."""
        if not np.any(np.isfinite(self.rho)):
            return -1
        return int(np.nanargmax(self.rho))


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


@njit(cache=True)
def _segment_free(blocked, h, x0, y0, x1, y1):
    """Both ends free and, for a diagonal cell change, the corner cell the segment passes too."""
    if not (_is_free(blocked, h, x0, y0) and _is_free(blocked, h, x1, y1)):
        return False
    i0, j0 = int(x0 / h), int(y0 / h)
    i1, j1 = int(x1 / h), int(y1 / h)
    if i0 == i1 or j0 == j1:
        return True
    # parameter t at which the segment crosses the vertical and the horizontal grid line
    gx_line = max(i0, i1) * h
    gy_line = max(j0, j1) * h
    tx = (gx_line - x0) / (x1 - x0)
    ty = (gy_line - y0) / (y1 - y0)
    if tx < ty:  # crosses x first: passes through cell (i1, j0)
        return not blocked[j0, i1]
    if ty < tx:
        return not blocked[j1, i0]
    return (not blocked[j0, i1]) and (not blocked[j1, i0])


@njit(cache=True)
def _path_free(blocked, h, x0, y0, x1, y1):
    """A segment of any length: checked in pieces of at most h/4 (each exact, see above)."""
    pieces = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.25 * h))))
    for k in range(pieces):
        ta = k / pieces
        tb = (k + 1) / pieces
        if not _segment_free(
            blocked,
            h,
            x0 + ta * (x1 - x0),
            y0 + ta * (y1 - y0),
            x0 + tb * (x1 - x0),
            y0 + tb * (y1 - y0),
        ):
            return False
    return True


@njit(cache=True)
def _direction(gx, gy, h, x, y):
    vx, vy = _interp_faces(gx, gy, h, x, y)
    norm = math.hypot(vx, vy)
    if norm < 1e-300:
        return 0.0, 0.0, 0.0
    return -vx / norm, -vy / norm, norm


@njit(cache=True)
def _trace(gx, gy, blocked, h, x0, y0, xg, yg, step, tol, max_steps, out):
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
            if _segment_free(blocked, h, x, y, xn, yn):
                moved = True
                break
            # slide along the wall: drop the component of the step that enters the blocked
            # cell (within half a cell of a convex corner the interpolant is not wall-tangent)
            if abs(xn - x) >= abs(yn - y):
                first_x, first_y, second_x, second_y = xn, y, x, yn
            else:
                first_x, first_y, second_x, second_y = x, yn, xn, y
            if _segment_free(blocked, h, x, y, first_x, first_y):
                xn, yn = first_x, first_y
                moved = True
                break
            if _segment_free(blocked, h, x, y, second_x, second_y):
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


def gradient_at(field: PotentialField, xy_m: np.ndarray) -> np.ndarray:
    """Interpolated grad phi (..., 2) [1/m] at points (..., 2)."""
    pts = np.ascontiguousarray(np.asarray(xy_m, dtype=float).reshape(-1, 2))
    grad = _gradient_many(field.grad_x, field.grad_y, field.operator.resolution_m, pts)
    return grad.reshape(np.shape(xy_m))


def sample_start_circle(
    field: PotentialField, start_m, radius_m: float, directions: int
) -> StartCircle:
    """rho = gamma |grad phi| at `directions` equally spaced points of S (eq. 9)."""
    op = field.operator
    angles = np.arange(directions) * 360.0 / directions
    rad = np.deg2rad(angles)
    points = np.asarray(start_m, dtype=float) + radius_m * np.column_stack(
        [np.cos(rad), np.sin(rad)]
    )
    h = op.resolution_m
    ny, nx = op.shape
    iy, ix = cell_index(points, h, op.shape)
    # a point of S counts only if the straight ray from the start to it stays in the region
    ray = np.asarray(start_m, dtype=float) + np.linspace(0, 1, 9)[:, None, None] * (
        points - np.asarray(start_m, dtype=float)
    )
    inside = (ray >= 0).all(axis=-1) & (ray[..., 0] < nx * h) & (ray[..., 1] < ny * h)
    ray_iy, ray_ix = cell_index(ray, h, op.shape)
    free = np.all(inside & op.in_region[ray_iy, ray_ix], axis=0)
    grad = gradient_at(field, points)
    rho = np.where(free, op.gamma[iy, ix] * np.hypot(grad[:, 0], grad[:, 1]), np.nan)
    return StartCircle(angles, points, rho)


def trace_streamline(
    field: PotentialField,
    from_m,
    goal_m,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
) -> tuple[np.ndarray, str]:
    """Integrate ``dp/ds = -grad phi/|grad phi|`` from `from_m`; return points (T, 2) and status."""
    op = field.operator
    max_steps = int(math.ceil(max_length_m / step_m))
    out = np.empty((max_steps + 2, 2))
    n, code = _trace(
        field.grad_x,
        field.grad_y,
        ~op.in_region,
        op.resolution_m,
        float(from_m[0]),
        float(from_m[1]),
        float(goal_m[0]),
        float(goal_m[1]),
        step_m,
        goal_tolerance_m,
        max_steps,
        out,
    )
    return out[:n].copy(), STATUS[code]


def trace_from_best_start(
    field: PotentialField,
    start_m,
    goal_m,
    circle: StartCircle,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
    index: int | None = None,
) -> Trajectory:
    """The path from point `index` of S (default: the rho maximum), prefixed with the start."""
    index = circle.best if index is None else index
    start = np.asarray(start_m, dtype=float)
    if index < 0 or not np.isfinite(circle.rho[index]):
        return Trajectory(start[None, :], "start_blocked", float("nan"), float("nan"))
    points, status = trace_streamline(
        field, circle.points_m[index], goal_m, step_m, goal_tolerance_m, max_length_m
    )
    return Trajectory(
        np.vstack([start, points]),
        status,
        float(circle.angles_deg[index]),
        float(circle.rho[index]),
    )


def arc_length_m(xy_m: np.ndarray) -> np.ndarray:
    """Cumulative arc length (T,) [m] at the vertices of a polyline (T, 2)."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy_m, axis=0).T))])


def point_at_arc_length(xy_m: np.ndarray, s_m: np.ndarray) -> np.ndarray:
    """Points (K, 2) at arc lengths `s_m` (K,) along the polyline (T, 2); clamped to its ends."""
    s_vertices = arc_length_m(xy_m)
    keep = np.concatenate([[True], np.diff(s_vertices) > 0])
    return np.column_stack(
        [
            np.interp(s_m, s_vertices[keep], xy_m[keep, 0]),
            np.interp(s_m, s_vertices[keep], xy_m[keep, 1]),
        ]
    )


def resample_by_arc_length(xy_m: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `spacing_m` of arc length, end point included: (s (K,), xy (K, 2))."""
    total = arc_length_m(xy_m)[-1]
    count = int(np.floor(total / spacing_m + 1e-9)) + 1
    s = np.arange(count) * spacing_m
    if total - s[-1] > 1e-9:
        s = np.append(s, total)
    return s, point_at_arc_length(xy_m, s)
