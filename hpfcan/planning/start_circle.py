"""The start circle S (eqs. 7-9): rho = gamma |grad phi| on it, the singular part exact.

Why a correction is needed: on S (radius eps, 2 cells at the default 0.1 m / 0.05 m) the
potential of a point source is dominated by its singular part ``-ln(r) / (2 pi k)``, the
same in every direction; the start rule (eq. 8) is decided by the O(1) regular part on top
of it, a relative modulation of only O(eps / distance) (``rho max / min = 1.07`` for a 3 m
pair at eps = 0.1 m). The 5-point discrete source is not isotropic: its lattice Green's
function has a ``cos(4 theta) / (24 pi r^2)`` term (:mod:`hpfcan.planning.lattice_green`), a few per
cent of the gradient at 2 cells, and bilinear interpolation of a 1/r gradient adds an error
of the same order. Both exceed the physical modulation, and the argmax snapped to the grid
axes whatever the grid.

Method (singularity subtraction with the lattice Green's function): the solve injects the
current as a bilinear spread over the cell centres around the start point
(:class:`~hpfcan.planning.potential.PointSource`); near the source the discrete potential is

    phi_h = sigma sum_i w_i G_lat(. - c_i) + w_h,

with ``sigma = strength`` (``1 / (k span)``) and G_lat the exact lattice Green's function, so
that w_h, the discrete regular part (the field of the goal and the walls, plus the
``r ln r`` term of a varying conductivity), is smooth and well interpolated. On S we
evaluate

    grad phi(p) = -sigma (p - p_s) / (2 pi |p - p_s|^2) + I_h[grad_h w_h](p),

the continuum singular part of a source exactly at the start point plus the staggered
bilinear interpolation I_h of the face differences of w_h. The sink at the goal is treated
the same way when it lies within :data:`MAX_OFFSET_CELLS` of S. On a closed face (wall) the
regular part gets the normal derivative that makes grad phi . n = 0. gamma(p) is the bilinear
interpolation of ln gamma between the free cell centres (not the value of the cell holding
p, which jumps by a whole cell's change of SNR). The remaining error is the interpolation
error of the smooth w_h, O(h^2), and the regular part's own discretisation error: rho on S
then converges to the continuum rho at the configured radius (tests/test_start_circle.py).

Alternatives considered: a local refined solve around S (a second, nested solve per pair:
more code and cost for the same asymptotics); Dirichlet conditions on a disc of radius eps
through a low-rank capacitance update of the factor (one extra solve per disc node, and a
different start model: phi = 1 on the whole disc doubles the regular modulation on S, while
the paper's start is a point with S a sampling circle). The subtraction costs a table
look-up per window cell and keeps factor-once and one sparse solve per pair.

Measured (tests/test_start_circle.py): blind, rho(theta) / mean within 2e-4 of the
Neumann rectangle's image series and the argmax within half a direction step at 0.1, 0.05 and
0.025 m; aware (gamma = exp(2 x / m)), within 3.4 %, 0.85 %, 0.2 % of the closed form (S is a
single cell wide at 0.1 m). Before, 10 to 60 % and start directions snapped to the axes.

The path follows -grad phi of the (lattice) field from its point of S, without a near-source
correction: the traced path stays within about h/4 of the continuum streamline from the same
point (Hausdorff 24, 12, 6 mm at 0.1, 0.05, 0.025 m, blind rectangle), first-order
convergent, well inside the grid's own resolution.

Start rule: the rho maximum (eq. 8), and how well it is determined. On the aware maps that
maximum is flat: the *merit* ``m = (rho - min) / (max - min)`` falls like
``1 - dtheta^2 / 4`` from it, while the path moves about 0.1 m per 5 deg of start, so two
cells (0.05 m at 0.025 m) need the direction to about 2.5 deg, i.e. the merit to 5e-4.
Measured between the 0.025 m and 0.0125 m grids on random pairs, the merit on S changes by
0.02 (median of the largest change over S, paper-winner; 0.002 on office-rooms), which moves
the maximum by 4 to 20 deg on one continuous branch. The cause on paper-winner is gamma on S:
its local-mean map changes by 1 to 2 % between grids (the disc average over cell centres) and
decides the shift in 8 of the 9 unexplained pairs (swapping one grid's gamma on S for the
other's moves the maximum with it); evaluating the channel model exactly on S does not apply
to a local-mean map, and changes nothing on the log-distance maps (ln-gamma interpolation is
exact there to 1e-4), where the maxima of the two grids lie 1 to 2 deg apart and the 5 deg
sampling makes 5 of it. :func:`near_best_arc` gives the arc of S around the best sample where
``m >= 1 - delta``, delta the accuracy of rho in merit units (:func:`merit_tolerance`:
``eps max / (max - min)``, eps :data:`RHO_ACCURACY_UNIFORM` or :data:`RHO_ACCURACY_MAP`).
(Starting at the arc's centre instead converged better on the grid study's pairs, aware agree
66.7 -> 83.3 % on paper-winner, but its start can sit where the robot's path leaves the arc's
band on the default room with every wall charged; not adopted.)

S next to a wall (:func:`wall_corrected_speed`): when the start is closer to a wall than
about the radius, the evaluation above is far from eps, on any grid. The wall's image of the
source stays in the regular part with the stencil's anisotropy, and within half a cell of the
wall the tangential gradient is interpolated towards a node inside the blocked cells, where
the wall condition makes the total gradient 0, so rho is cut to 0 over the last half cell.
Where S meets a wall the rho maximum is usually at the wall, and each grid picked the last
sample before its own cut: against the Neumann rectangle's image series, rho / mean was off
by 2 to 15 % and the start by 5 to 135 deg at 0.05 m. So next to a wall rho comes from a
second evaluation that subtracts the source's images in the straight walls near the start as
lattice Green's functions (a straight closed face line is an exact mirror of the 5-point
stencil), adds them back as continuum terms and extrapolates those blocked-cell nodes from
the free side: within 6e-4 of the image series at 0.1 to 0.0125 m, wall and corner starts
included (tests/test_start_circle.py). Each sample keeps an a-posteriori error
(`StartCircle.uncertainty`, merit units, exactly 0 away from walls): the size of its
correction, which bounds the error of the plain evaluation, and where every wall in the
window is one of the mirrors, at most :func:`wall_accuracy` of rho; a sample joins the arc
when its rho and the best's differ by less than delta plus both errors (:func:`near_best_arc`).
Not treated exactly: an obstacle's convex corner, a staircase edge, a wall's end or a second
wall in the window ("other"). There the field is singular or the lattice wall moves with the
grid, and each sample keeps the larger of its correction and the measured envelope of
:func:`other_wall_error`: the arc is then wide, as the grid does not decide the start.

A shadow edge crossing S (:func:`conductivity_uncertainty`): the grid knows the map at cell
centres, so an edge lies anywhere between the two centres that straddle it, while gamma on S
ramps across that interval; a sample there may have the gamma of either side, and that
error, ``rho (exp(e) - 1)``, joins its uncertainty (0 on a uniform map, O(h^2) on a smooth
one). Measured on 300 Monte-Carlo pairs of the default room (aware, 0.05 -> 0.025 m): the
start moves by 15 deg or more on 28; the finer start lies in either grid's arc for 7 of them,
1 without this term. For 14 of the 28 a 10-15 dB edge crosses S. The one examined closely
(pair 26) starts in a narrow lit strip between two shadows, a jump a cell or two from the
start that acts on the lattice field like a soft wall: rho on S is rough at 0.05 m (samples
5 deg apart differ by 30 %) and has several maxima of similar height, and the grid picks
among them. That error has no estimate here; the Branch check (:mod:`hpfcan.planning.routes`)
still reports a fork when the maxima lead to different routes, and the grid error of the path
(:mod:`hpfcan.pipeline.grid_error`) measures the move.

Route spread: within the arc, rho on S cannot tell the starts apart. The paths from its two
ends bound every path from inside it (streamlines do not cross); their Hausdorff distance
(:func:`route_spread`, the tables' ``route_spread_m``) is how far the route stays undecided by
the physics the planner sees, reported instead of being resolved silently by the grid.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.lattice_green import potential_kernel
from hpfcan.planning.potential import PointSource, PotentialField
from hpfcan.planning.trajectory import (
    Trajectory,
    _rays_free,
    gradient_at,
    interpolate_face_gradients,
    segment_is_free,
    trace_from_best_start,
)

__all__ = [
    "StartCircle",
    "sample_start_circle",
    "near_field_gradient",
    "near_best_arc",
    "route_spread",
    "MAX_OFFSET_CELLS",
    "RHO_ACCURACY_MAP",
    "RHO_ACCURACY_UNIFORM",
    "merit_tolerance",
    "wall_corrected_speed",
    "wall_accuracy",
    "RHO_ACCURACY_WALL",
    "other_wall_error",
    "RHO_ERROR_OTHER",
]

#: Sources farther than this from the S window [cells] keep their lattice field: there the
#: anisotropy, ``1 / (6 r^2)`` of the gradient, is below 4e-5.
MAX_OFFSET_CELLS = 64
#: Cells of margin around the points in the window of the regular part.
_MARGIN = 3
#: Relative accuracy of rho on S, uniform conductivity (blind): rho / mean within 2e-4 of the
#: Neumann rectangle's image series at 0.1, 0.05 and 0.025 m (tests/test_start_circle.py).
RHO_ACCURACY_UNIFORM = 2e-4
#: Relative accuracy of rho on S on a conductivity map (aware): the median over random pairs
#: of the largest change of rho / mean on S from the 0.025 m to the 0.0125 m grid, 0.007 on
#: paper-winner (local-mean fading map), 0.0008 on office-rooms (log-distance); the larger.
RHO_ACCURACY_MAP = 0.007
#: Relative accuracy of rho next to straight walls after :func:`wall_corrected_speed`, at
#: S one cell wide (h = radius); it falls like (h / radius)^1.5 (:func:`wall_accuracy`).
RHO_ACCURACY_WALL = 0.03
#: Error of rho at a sample of S next to walls the images do not treat exactly ("other": an
#: obstacle's corner, a staircase edge, a wall's end, a second wall), at d from the nearest
#: blocked cell: ``min(1, RHO_ERROR_OTHER (h / (d + h))^2)`` of the mean rho on S
#: (:func:`other_wall_error`). The arc compares each sample with the best one, so this bounds
#: the change of their difference: from each grid to one four times finer (blind; 0.05 ->
#: 0.0125 m on paper-cluttered, office-rooms, paper-winner and smoke, 0.025 -> 0.00625 m on
#: paper-cluttered and office-rooms: 122 starts, 7,842 samples) ``|change of (rho_k - rho_best)
#: / mean| <= C (e_k + e_best)`` needed C = 1.26 at most (the samples' own values: 1.72).
RHO_ERROR_OTHER = 1.3
#: Cells beyond the look window searched for the blocked cell nearest a sample of S.
_ERROR_REACH = 8
_UNIFORM: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: ln gamma of each operator's cells (0 outside the region), for :func:`conductivity_at`
_LOG_GAMMA: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: each operator's second differences of ln gamma, for :func:`conductivity_uncertainty`
_LOG_GAMMA_JUMP: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class StartCircle:
    """rho sampled on S: angles (k,) [deg], points (k, 2) [m], rho (k,) (NaN where blocked).

    `arc_deg` (lo, hi) is the near-best arc around the best sample (:func:`near_best_arc`,
    ``hi`` may exceed 360), `start_m` and `radius_m` the circle's centre and radius,
    `uncertainty` (k,) each sample's a-posteriori error of rho next to a wall and where a
    shadow edge crosses S, in merit units (:func:`sample_start_circle`; 0 away from both, NaN
    where blocked), `walls` the walls near S (:func:`wall_corrected_speed`: "none",
    "mirrored" or "other").
    """

    angles_deg: np.ndarray
    points_m: np.ndarray
    rho: np.ndarray
    start_m: np.ndarray | None = None
    radius_m: float = float("nan")
    arc_deg: tuple[float, float] = (float("nan"), float("nan"))
    uncertainty: np.ndarray | None = None
    walls: str = "none"

    @cached_property
    def best(self) -> int:
        """Index of the largest rho among free points (-1 if none is free)."""
        if not np.any(np.isfinite(self.rho)):
            return -1
        return int(np.nanargmax(self.rho))

    def point_at(self, angle_deg: float) -> np.ndarray:
        """The point (2,) [m] of S at `angle_deg`."""
        theta = np.deg2rad(angle_deg)
        return np.asarray(self.start_m) + self.radius_m * np.array([np.cos(theta), np.sin(theta)])


def _singular_gradient(sources: list[PointSource], xy: np.ndarray) -> np.ndarray:
    """``sum -strength (p - p_s) / (2 pi |p - p_s|^2)`` (..., 2) [1/m] (0 at p = p_s)."""
    total = np.zeros(xy.shape)
    for src in sources:
        d = xy - src.point_m
        r2 = np.sum(d * d, axis=-1, keepdims=True)
        total -= src.strength / (2 * np.pi) * np.divide(d, r2, out=np.zeros_like(d), where=r2 > 0)
    return total


def _points_window(pts: np.ndarray, h: float) -> tuple[int, int, int, int]:
    """Cells (ix0, iy0, ix1, iy1), half-open and not clipped to the grid, of the window
    around `pts` (k, 2) [m] whose faces :func:`_regular_faces` differentiates."""
    return (
        int(np.floor(pts[:, 0].min() / h)) - _MARGIN,
        int(np.floor(pts[:, 1].min() / h)) - _MARGIN,
        int(np.floor(pts[:, 0].max() / h)) + _MARGIN + 1,
        int(np.floor(pts[:, 1].max() / h)) + _MARGIN + 1,
    )


def _source_reach(field: PotentialField, radius_m: float) -> tuple[int, int, int]:
    """(iy, ix) of the start's cell and how many cells from it :func:`_wall_images` looks
    for a wall."""
    h = field.operator.resolution_m
    iy, ix = (int(v) for v in np.floor(field.source.point_m[::-1] / h))
    return iy, ix, int(np.ceil(radius_m / h)) + _MARGIN


def _regular_faces(field: PotentialField, pts: np.ndarray, images=()):
    """The face gradients of the regular part around `pts` (k, 2) [m]: (face_x, face_y,
    window origin (ix0, iy0), region mask of the window, the sources subtracted); None when
    no source lies within :data:`MAX_OFFSET_CELLS` (the lattice field is used as it is).
    `images` (point sources) are subtracted with the source and sink."""
    op = field.operator
    h = op.resolution_m
    ny, nx = op.shape
    ix0, iy0, ix1, iy1 = _points_window(pts, h)
    ix0, iy0, ix1, iy1 = max(ix0, 0), max(iy0, 0), min(ix1, nx), min(iy1, ny)
    iy, ix = np.mgrid[iy0:iy1, ix0:ix1]
    regular = field.phi[iy0:iy1, ix0:ix1].copy()
    included = []
    for src in (field.source, field.sink, *images):
        dy = np.abs(iy[..., None] - src.cells[:, 0])
        dx = np.abs(ix[..., None] - src.cells[:, 1])
        reach = int(max(dx.max(), dy.max()))
        if reach > MAX_OFFSET_CELLS:
            continue
        kernel = potential_kernel(reach)
        # phi_h - sigma sum_i w_i G_lat(. - c_i), with G_lat = -a
        regular += src.strength * (kernel[dy, dx] @ src.weights)
        included.append(src)
    if not included:
        return None
    points = np.array([src.point_m for src in included], dtype=float)
    strengths = np.array([src.strength for src in included], dtype=float)
    face_x, face_y = _regular_face_gradients(
        regular, op.weight_x, op.weight_y, h, ix0, iy0, points, strengths
    )
    return face_x, face_y, (ix0, iy0), op.in_region[iy0:iy1, ix0:ix1], included


@njit(cache=True)
def _singular_at(points, strengths, x, y):
    """``sum -strength (p - p_s) / (2 pi |p - p_s|^2)`` at (x, y) (0 from a source at p)."""
    gx, gy = 0.0, 0.0
    for s in range(points.shape[0]):
        dx, dy = x - points[s, 0], y - points[s, 1]
        r2 = dx * dx + dy * dy
        if r2 > 0:
            gx -= strengths[s] / (2 * np.pi) * (dx / r2)
            gy -= strengths[s] / (2 * np.pi) * (dy / r2)
    return gx, gy


@njit(cache=True)
def _regular_face_gradients(regular, weight_x, weight_y, h, ix0, iy0, points, strengths):
    """:func:`_regular_faces`' face gradients of the regular part `regular` (the window's
    cells from (ix0, iy0)): on an open face its difference over h, on a closed face
    ``-d(singular)/dn`` of the subtracted sources (so that grad phi . n = 0 there); numpy's
    operations in numpy's order."""
    height, width = regular.shape
    face_x = np.empty((height, width + 1))
    for r in range(height):
        y = (iy0 + r + 0.5) * h
        for c in range(width + 1):
            if 0 < c < width and weight_x[iy0 + r, ix0 + c - 1] > 0:
                face_x[r, c] = (regular[r, c] - regular[r, c - 1]) / h
            else:
                face_x[r, c] = -_singular_at(points, strengths, (ix0 + c) * h, y)[0]
    face_y = np.empty((height + 1, width))
    for r in range(height + 1):
        y = (iy0 + r) * h
        for c in range(width):
            if 0 < r < height and weight_y[iy0 + r - 1, ix0 + c] > 0:
                face_y[r, c] = (regular[r, c] - regular[r - 1, c]) / h
            else:
                face_y[r, c] = -_singular_at(points, strengths, (ix0 + c + 0.5) * h, y)[1]
    return face_x, face_y


def near_field_gradient(field: PotentialField, points_m: np.ndarray) -> np.ndarray:
    """grad phi (k, 2) [1/m] at `points_m` (k, 2), the singular parts of source and sink exact."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 2)
    faces = _regular_faces(field, pts)
    if faces is None:
        return gradient_at(field, pts)
    face_x, face_y, (ix0, iy0), _, included = faces
    h = field.operator.resolution_m
    local = pts - np.array([ix0 * h, iy0 * h])
    return interpolate_face_gradients(face_x, face_y, h, local) + _singular_gradient(included, pts)


def _ghost_extrapolated(face: np.ndarray, ghost: np.ndarray, axis: int) -> np.ndarray:
    """`face` with each ghost value replaced by the mean of its non-ghost neighbours along
    `axis` (one node across the wall, from the free side); ghosts without one stay."""
    pad = [(0, 0)] * face.ndim
    pad[axis] = (1, 1)
    values = np.pad(np.where(ghost, 0.0, face), pad)
    count = np.pad((~ghost).astype(float), pad)
    n = face.shape[axis]
    total = values.take(range(0, n), axis=axis) + values.take(range(2, n + 2), axis=axis)
    number = count.take(range(0, n), axis=axis) + count.take(range(2, n + 2), axis=axis)
    fill = np.divide(total, number, out=face.copy(), where=number > 0)
    return np.where(ghost & (number > 0), fill, face)


def _wall_mirrors(field: PotentialField, radius_m: float) -> dict[int, tuple[int, int, int]]:
    """The straight walls near the start that mirror its source: axis (1: x, 0: y) ->
    (distance [cells], index of the wall's first face, direction -1 / +1 from the start).

    The nearest wall in each axis direction within S's window counts when it is straight over
    the window (every face of the line closed); of two in one axis, the nearer.
    """
    op = field.operator
    ny, nx = op.shape
    iy0, ix0, reach = _source_reach(field, radius_m)
    rows = slice(max(iy0 - reach, 0), min(iy0 + reach + 1, ny))
    cols = slice(max(ix0 - reach, 0), min(ix0 + reach + 1, nx))
    mirrors: dict[int, tuple[int, int, int]] = {}
    for axis, home, size in ((1, ix0, nx), (0, iy0, ny)):
        for direction in (-1, 1):
            for offset in range(1, reach + 1):
                cell = home + direction * offset
                inside = 0 <= cell < size
                if inside and op.in_region[(iy0, cell) if axis else (cell, ix0)]:
                    continue
                # the room border, or a closed face line straight over the window
                straight = (
                    not inside
                    or not (
                        op.in_region[rows, cell] if axis == 1 else op.in_region[cell, cols]
                    ).any()
                )
                if straight and offset < mirrors.get(axis, (reach + 1,))[0]:
                    face = cell if direction > 0 else cell + 1
                    mirrors[axis] = (offset, face, direction)
                break
    return mirrors


def _wall_images(field: PotentialField, mirrors: dict) -> list[PointSource]:
    """The lattice images of the start's source in the walls `mirrors` (:func:`_wall_mirrors`).

    A closed cell-face line is a mirror of the 5-point stencil with zero face flux: near a
    straight wall the discrete field of a source is exactly that of the source plus its
    mirror image (cell c -> 2 c_w - 1 - c); two perpendicular walls add their corner image.
    """
    h = field.operator.resolution_m
    src = field.source
    images = []
    for axes in ([1], [0], [1, 0]):
        if not all(a in mirrors for a in axes):
            continue
        cells, point = src.cells.copy(), src.point_m.copy()
        for a in axes:
            face = mirrors[a][1]
            cells[:, a] = 2 * face - 1 - cells[:, a]
            point[1 - a] = 2 * face * h - point[1 - a]
        images.append(PointSource(point, cells, src.weights, src.current, src.strength))
    return images


def _look_window(field: PotentialField, pts: np.ndarray, radius_m: float):
    """Cells (x0, y0, x1, y1), half-open and not clipped to the grid, that
    :func:`_wall_mirrors` and :func:`_regular_faces` look at for the points `pts` of S."""
    iy, ix, reach = _source_reach(field, radius_m)
    x0, y0, x1, y1 = _points_window(pts, field.operator.resolution_m)
    return (
        min(x0, ix - reach),
        min(y0, iy - reach),
        max(x1, ix + reach + 1),
        max(y1, iy + reach + 1),
    )


def _wall_within_reach(field: PotentialField, window) -> bool:
    """False when every cell of `window` (:func:`_look_window`) is in the region and none
    reaches the room border: no image, no ghost node, no correction (the common case,
    decided without building the faces)."""
    op = field.operator
    ny, nx = op.shape
    x0, y0, x1, y1 = window
    if x0 < 0 or y0 < 0 or x1 > nx or y1 > ny:
        return True
    return not op.in_region[y0:y1, x0:x1].all()


def _outside_cells(op, window):
    """(iy, ix, outside): the cell indices of `window` (x0, y0, x1, y1), half-open and not
    clipped to the grid, and which of them lie outside the region (off the grid included)."""
    ny, nx = op.shape
    x0, y0, x1, y1 = window
    iy, ix = np.mgrid[y0:y1, x0:x1]
    on_grid = (iy >= 0) & (iy < ny) & (ix >= 0) & (ix < nx)
    outside = ~on_grid
    outside[on_grid] = ~op.in_region[iy[on_grid], ix[on_grid]]
    return iy, ix, outside


def _walls_are_mirrored(field: PotentialField, window, mirrors) -> bool:
    """True when every cell of `window` (:func:`_look_window`) outside the region (room border
    included) lies behind one of the `mirrors`' face lines: the walls near S are one straight
    wall or two meeting in a concave corner, which the images treat exactly."""
    iy, ix, outside = _outside_cells(field.operator, window)
    behind = np.zeros_like(outside)
    for axis, (_, face, direction) in mirrors.items():
        index = ix if axis == 1 else iy
        behind |= index >= face if direction > 0 else index < face
    return bool(np.all(behind | ~outside))


def other_wall_error(field: PotentialField, points_m: np.ndarray, window) -> np.ndarray:
    """Error (k,) of rho at the points of S next to walls the images do not treat, in units of
    the mean rho on S:
    ``min(1, RHO_ERROR_OTHER (h / (d + h))^2)``, d [m] the distance from the point to the
    nearest cell outside the region (room border included) within :data:`_ERROR_REACH`
    cells of `window` (:func:`_look_window`), or to that search box's edge.

    Near a convex corner the field is singular (``|grad phi| ~ r^(-1/3)``) and a staircase
    edge moves with the grid, so the lattice field there is not that of the physical room and
    no local correction applies: a grid four times finer changed rho / mean by up to 1 within
    a cell of such a wall, 0.1 at two cells and 0.02 at six, and moved the start by 15 deg
    or more for 26 of 122 such starts, by up to 165 deg (:data:`RHO_ERROR_OTHER`)."""
    op = field.operator
    h = op.resolution_m
    x0, y0, x1, y1 = box = tuple(
        end + side * _ERROR_REACH for end, side in zip(window, (-1, -1, 1, 1), strict=True)
    )
    iy, ix, outside = _outside_cells(op, box)
    pts = np.asarray(points_m, dtype=float).reshape(-1, 2)
    px, py = pts[:, :1], pts[:, 1:]
    distance = np.minimum.reduce(
        [px[:, 0] - x0 * h, x1 * h - px[:, 0], py[:, 0] - y0 * h, y1 * h - py[:, 0]]
    )
    if outside.any():
        left, bottom = ix[outside] * h, iy[outside] * h
        gap_x = np.maximum(np.maximum(left - px, px - (left + h)), 0.0)
        gap_y = np.maximum(np.maximum(bottom - py, py - (bottom + h)), 0.0)
        distance = np.minimum(distance, np.hypot(gap_x, gap_y).min(axis=1))
    return np.minimum(1.0, RHO_ERROR_OTHER * (h / (distance + h)) ** 2)


def wall_corrected_speed(
    field: PotentialField, points_m: np.ndarray, radius_m: float, plain: np.ndarray
) -> tuple[np.ndarray, str]:
    """(|grad phi| (k,) [1/m] at the points of S (`points_m`, radius `radius_m`) with the walls
    near the start treated, the walls: "none", "mirrored" (treated exactly) or "other").

    `plain` (k,) is the |grad phi| of :func:`near_field_gradient`, returned as it is when
    no wall is near ("none") or none changes it. Two parts of it are not accurate next to a
    wall. (1) The wall's image of the source (at twice the start's distance to the wall, as
    close to S as that distance minus the radius) stays in the regular part with the 5-point
    stencil's anisotropy and the interpolation error of a near-singular field. (2) At a point
    within half a cell of a wall the staggered interpolation takes the tangential face
    gradient of a node inside the blocked cells, where the wall condition makes the total
    gradient 0, so |grad phi| falls to 0 over the last half cell whatever the field does.
    Here the images in the straight walls (:func:`_wall_images`) are subtracted as lattice
    Green's functions and added back as continuum ``-ln r / (2 pi)`` terms, and those ghost
    nodes are extrapolated from the free side (the mean of the non-ghost neighbours along
    the wall).

    "mirrored": every wall in the window is one of those mirrors (:func:`_walls_are_mirrored`);
    "other": a corner of an obstacle or a second wall is in the window too.
    """
    pts = np.asarray(points_m, dtype=float).reshape(-1, 2)
    window = _look_window(field, pts, radius_m)
    if not _wall_within_reach(field, window):
        return plain, "none"
    mirrors = _wall_mirrors(field, radius_m)
    images = _wall_images(field, mirrors)
    faces = _regular_faces(field, pts, images)
    if faces is None:
        return plain, "other"
    face_x, face_y, (ix0, iy0), region, included = faces
    outside = np.pad(~region, 1, constant_values=False)
    # a ghost node: a face with no region cell on either side (inside an obstacle)
    ghost_x = outside[1:-1, :-1] & outside[1:-1, 1:]
    ghost_y = outside[:-1, 1:-1] & outside[1:, 1:-1]
    walls = "mirrored" if _walls_are_mirrored(field, window, mirrors) else "other"
    if not images and not (ghost_x.any() or ghost_y.any()):
        return plain, walls
    h = field.operator.resolution_m
    local = pts - np.array([ix0 * h, iy0 * h])
    corrected = interpolate_face_gradients(
        _ghost_extrapolated(face_x, ghost_x, 0), _ghost_extrapolated(face_y, ghost_y, 1), h, local
    ) + _singular_gradient(included, pts)
    return np.hypot(*corrected.T), walls


def _log_gamma(op) -> np.ndarray:
    """ln gamma (ny, nx) of the operator's cells, 0 outside the region (cached)."""
    if op not in _LOG_GAMMA:
        with np.errstate(invalid="ignore", divide="ignore"):
            _LOG_GAMMA[op] = np.log(np.where(op.in_region, op.gamma, 1.0))
    return _LOG_GAMMA[op]


def conductivity_at(field: PotentialField, points_m: np.ndarray) -> np.ndarray:
    """gamma (k,) at points: bilinear interpolation of ln gamma between free cell centres.

    At p, with the four cell centres around it weighted bilinearly (w_c) and only the cells of
    the region counted, ``gamma = exp(sum w_c ln gamma_c / sum w_c)``; the gamma of p's own
    cell where none of the four is in the region.
    """
    op = field.operator
    pts = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 2))
    log_sum, weight_sum, home = _log_gamma_sums(
        op.in_region, _log_gamma(op), op.gamma, op.resolution_m, pts
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight_sum > 0, np.exp(log_sum / weight_sum), home)


@njit(cache=True)
def _log_gamma_sums(in_region, log_gamma, gamma, h, pts):
    """:func:`conductivity_at`'s sums ``sum w_c ln gamma_c`` and ``sum w_c`` (k,) over the
    cells of the region, and the gamma of each point's own cell (k,), in numpy's order."""
    ny, nx = in_region.shape
    k = pts.shape[0]
    log_sum = np.zeros(k)
    weight_sum = np.zeros(k)
    home = np.empty(k)
    for p in range(k):
        fx = pts[p, 0] / h - 0.5
        fy = pts[p, 1] / h - 0.5
        ix0 = int(np.floor(fx))
        iy0 = int(np.floor(fy))
        tx, ty = fx - ix0, fy - iy0
        for dy in range(2):
            wy = ty if dy else 1 - ty
            for dx in range(2):
                wx = tx if dx else 1 - tx
                cy, cx = iy0 + dy, ix0 + dx
                if 0 <= cy < ny and 0 <= cx < nx and in_region[cy, cx]:
                    w = wx * wy
                    log_sum[p] += w * log_gamma[cy, cx]
                    weight_sum[p] += w
        hx = min(max(int(np.floor(pts[p, 0] / h)), 0), nx - 1)
        hy = min(max(int(np.floor(pts[p, 1] / h)), 0), ny - 1)
        home[p] = gamma[hy, hx]
    return log_sum, weight_sum, home


def conductivity_uncertainty(
    field: PotentialField, points_m: np.ndarray, gamma: np.ndarray
) -> np.ndarray:
    """e (k,): how far ln gamma at the points can be from `gamma` (k,), :func:`conductivity_at`'s
    value there, because the grid places the map's edges (shadow boundaries) only between two
    cell centres.

    Between the four cell centres around p the true ln gamma may lie anywhere between their
    values where the map jumps, while the interpolation ramps across:
    ``e = min(max_c |ln gamma_c - ln gamma(p)|, max_c J_c)``, J_c the cell's largest second
    difference of ln gamma along x or y (neighbours in the region; h^2 times the curvature on
    a smooth map, the jump itself at an edge), so a smooth map gives e = O(h^2) and a point
    between the two cells that straddle an edge up to the jump; 0 on a uniform map.
    """
    op = field.operator
    if op not in _LOG_GAMMA_JUMP:
        _LOG_GAMMA_JUMP[op] = _second_differences(op.in_region, _log_gamma(op))
    pts = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 2))
    log_gamma = np.log(np.asarray(gamma, dtype=float))
    return _edge_uncertainty(
        op.in_region, _log_gamma(op), _LOG_GAMMA_JUMP[op], op.resolution_m, pts, log_gamma
    )


@njit(cache=True)
def _second_differences(in_region, log_gamma):
    """J (ny, nx): the largest |second difference| of `log_gamma` along x or y at each cell of
    the region whose two neighbours on that axis are in the region too (0 elsewhere)."""
    ny, nx = in_region.shape
    jump = np.zeros((ny, nx))
    for y in range(ny):
        for x in range(nx):
            if not in_region[y, x]:
                continue
            if 0 < x < nx - 1 and in_region[y, x - 1] and in_region[y, x + 1]:
                d = abs(log_gamma[y, x - 1] - 2 * log_gamma[y, x] + log_gamma[y, x + 1])
                jump[y, x] = max(jump[y, x], d)
            if 0 < y < ny - 1 and in_region[y - 1, x] and in_region[y + 1, x]:
                d = abs(log_gamma[y - 1, x] - 2 * log_gamma[y, x] + log_gamma[y + 1, x])
                jump[y, x] = max(jump[y, x], d)
    return jump


@njit(cache=True)
def _edge_uncertainty(in_region, log_gamma, jump, h, pts, log_gamma_at):
    """:func:`conductivity_uncertainty` over the (up to) four region cells around each point."""
    ny, nx = in_region.shape
    k = pts.shape[0]
    out = np.zeros(k)
    for p in range(k):
        ix0 = int(np.floor(pts[p, 0] / h - 0.5))
        iy0 = int(np.floor(pts[p, 1] / h - 0.5))
        spread, edge = 0.0, 0.0
        for cy in range(iy0, iy0 + 2):
            for cx in range(ix0, ix0 + 2):
                if 0 <= cy < ny and 0 <= cx < nx and in_region[cy, cx]:
                    spread = max(spread, abs(log_gamma[cy, cx] - log_gamma_at[p]))
                    edge = max(edge, jump[cy, cx])
        out[p] = min(spread, edge)
    return out


def wall_accuracy(resolution_m: float, radius_m: float) -> float:
    """Relative accuracy of rho on S after an exact wall correction:
    ``RHO_ACCURACY_WALL (h / radius)^1.5``, h the cell size.

    Measured against a 0.00625 m grid (blind, the smoke room's wall, S crossing it): at most
    6.5e-3, 2.2e-3, 6e-4 at h / radius = 0.5, 0.25, 0.125; against the Neumann rectangle's
    image series at most 6e-4 from h = radius down.
    """
    return RHO_ACCURACY_WALL * (resolution_m / radius_m) ** 1.5


def merit_tolerance(rho: np.ndarray, accuracy: float) -> float:
    """delta: the merit difference that rho on S, accurate to `accuracy` relative, cannot
    resolve: ``accuracy max(rho) / (max(rho) - min(rho))`` (inf without spread in rho)."""
    high, low = np.nanmax(rho), np.nanmin(rho)
    return float(accuracy * high / (high - low)) if high > low else float("inf")


def _rho_accuracy(field: PotentialField) -> float:
    """:data:`RHO_ACCURACY_UNIFORM` for a uniform conductivity, else :data:`RHO_ACCURACY_MAP`."""
    op = field.operator
    if op not in _UNIFORM:
        gamma = op.gamma[op.in_region]
        _UNIFORM[op] = bool(gamma.size == 0 or np.ptp(gamma) == 0)
    return RHO_ACCURACY_UNIFORM if _UNIFORM[op] else RHO_ACCURACY_MAP


def near_best_arc(
    angles_deg: np.ndarray, rho: np.ndarray, tolerance: float, uncertainty=None
) -> tuple[float, float]:
    """The arc (lo, hi) [deg] of S around the best sample whose samples rho cannot tell from it.

    Merit ``m = (rho - min rho) / (max rho - min rho)`` on the samples (NaN: blocked, outside);
    `uncertainty` (k,) is each sample's own a-posteriori error of rho in merit units (default
    0). The arc runs from the best sample b over its neighbours k while
    ``m_k + u_k >= 1 - tolerance - u_b`` (their rho differ by less than the accuracy of both),
    its ends linearly interpolated to where that margin crosses 0 (``hi`` may exceed 360).
    A single sample gives (best, best); a circle with every free sample near-best, or one
    without spread in rho, gives (best, best) too (no direction is preferred).
    """
    finite = np.isfinite(rho)
    if not finite.any():
        return float("nan"), float("nan")
    best = int(np.nanargmax(rho))
    n = len(rho)
    step = 360.0 / n
    span = np.nanmax(rho) - np.nanmin(rho)
    centre = float(angles_deg[best])
    extra = np.zeros(n) if uncertainty is None else np.nan_to_num(np.asarray(uncertainty))
    if span <= 0 or not tolerance < 1:
        return centre, centre
    # margin >= 0: near-best; blocked samples get -inf
    margin = np.where(finite, (rho - np.nanmin(rho)) / span + extra, -np.inf)
    margin -= 1.0 - tolerance - extra[best]
    ends = []
    for direction in (-1, 1):
        inside = 0
        while inside < n - 1 and margin[(best + direction * (inside + 1)) % n] >= 0:
            inside += 1
        if inside == n - 1:
            return centre, centre
        last = margin[(best + direction * inside) % n]
        out = margin[(best + direction * (inside + 1)) % n]
        fraction = last / (last - out) if np.isfinite(out) else 0.0
        ends.append(centre + direction * (inside + fraction) * step)
    return ends[0], ends[1]


def sample_start_circle(
    field: PotentialField, start_m, radius_m: float, directions: int
) -> StartCircle:
    """rho = gamma |grad phi| at `directions` equally spaced points of S (eq. 9), and the
    near-best arc around its maximum (:func:`near_best_arc`, for :func:`route_spread`)."""
    op = field.operator
    angles = np.arange(directions) * 360.0 / directions
    rad = np.deg2rad(angles)
    start = np.asarray(start_m, dtype=float)
    points = start + radius_m * np.column_stack([np.cos(rad), np.sin(rad)])
    h = op.resolution_m
    # a point of S counts only if the straight segment from the start to it stays in the region
    blocked = ~op.in_region
    free = _rays_free(blocked, h, float(start[0]), float(start[1]), points)
    # rho = gamma |grad phi| (near the start: the singular parts exact, walls near S too)
    gamma = conductivity_at(field, points)
    grad = near_field_gradient(field, points)
    plain = np.hypot(grad[:, 0], grad[:, 1])
    speed, walls = wall_corrected_speed(field, points, radius_m, plain)
    rho_all = gamma * speed
    rho = np.where(free, rho_all, np.nan)
    circle = StartCircle(angles, points, rho, start, float(radius_m))
    best = circle.best
    if best < 0:
        return circle
    span = np.nanmax(rho) - np.nanmin(rho)
    # each sample's error next to a wall: after an exact correction its accuracy; else the
    # size of the correction, and where a wall is no mirror at least the envelope of
    # other_wall_error (measured in units of the mean rho on S)
    if walls == "mirrored":
        error = gamma * wall_accuracy(h, radius_m) * speed
    else:
        error = gamma * np.abs(speed - plain)
    if walls == "other":
        envelope = other_wall_error(field, points, _look_window(field, points, radius_m))
        error = np.maximum(error, np.nanmean(rho) * envelope)
    # and where an edge of the conductivity map crosses S
    error += rho_all * np.expm1(conductivity_uncertainty(field, points, gamma))
    uncertainty = np.where(free, error / span if span > 0 else 0.0 * error, np.nan)
    lo, hi = near_best_arc(angles, rho, merit_tolerance(rho, _rho_accuracy(field)), uncertainty)
    # an end between two free samples may still cut a blocked corner: pull it back to the
    # best sample
    fallback = float(angles[best])
    lo, hi = (
        end if segment_is_free(op.in_region, h, start, circle.point_at(end)) else fallback
        for end in (lo, hi)
    )
    return StartCircle(angles, points, rho, start, float(radius_m), (lo, hi), uncertainty, walls)


def route_spread(
    field: PotentialField,
    goal_m,
    circle: StartCircle,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
) -> tuple[float, tuple[Trajectory, ...]]:
    """(spread [m], the two edge paths) of the near-best arc of S (`circle.arc_deg`).

    The paths from the arc's two ends bound every path from inside it (streamlines do not
    cross), so their Hausdorff distance is how far rho on S, to its accuracy, leaves the path
    undecided. 0 for an arc of one point; NaN when an edge path does not reach the goal (the
    arc then holds a fork, reported by :mod:`hpfcan.planning.routes`) or no point is free.
    """
    lo, hi = circle.arc_deg
    if not np.isfinite(lo):
        return float("nan"), ()
    if lo == hi:
        return 0.0, ()
    edges = tuple(
        trace_from_best_start(
            field,
            circle.start_m,
            goal_m,
            circle,
            step_m,
            goal_tolerance_m,
            max_length_m,
            angle_deg=end,
        )
        for end in (lo, hi)
    )
    if not all(edge.reached for edge in edges):
        return float("nan"), edges
    return hausdorff_m(edges[0].xy_m, edges[1].xy_m), edges
