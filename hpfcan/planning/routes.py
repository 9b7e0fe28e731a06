"""Routes around the obstacles: homotopy classes of paths, and forks of the planner's choice.

Two paths with the same start and goal take the same route when one can be deformed into
the other inside the free space. In the plane with holes H_1..H_k (the obstacles as the
planner sees them) this is decided, for the simple paths that streamlines are, by winding
numbers: paths A and B take the same route iff the closed loop A - B winds zero times around
every hole. Winding numbers are differences of crossing counts: with an anchor point q_i inside
hole i and the vertical ray from q_i upwards, the *signature* of a path is the vector of its
signed crossings of those rays (+1 moving in +x, -1 in -x), and ``wind_i(A - B) =
sig_i(A) - sig_i(B)`` (the loop crosses the ray once per turn around q_i). Equal signatures,
same route. A hole that touches the room border cannot be circled and always has the same
count. Anchors come from the scenario's obstacles (:func:`obstacle_anchors`), so signatures
compare across grids.

Fork (the planner's honest answer to "which corridor?"): the HPF path starts at the point of
S with the largest rho = gamma |grad phi| (eq. 8), the steepest descent of the potential
towards the goal. On the small circle S, rho is dominated by the isotropic point source
(``rho ~ q / (2 pi r)``, the same in every direction); only its small anisotropic part, of
relative size ``~ r |grad phi_far| 2 pi / q`` (a few per cent to a few tens of per cent on the
shipped scenarios), says where the goal lies. The *merit* of a point k of S is therefore
measured on that part, ``m_k = (rho_k - min rho) / (max rho - min rho)`` (1 at the chosen
point). The points with ``m_k >= FORK_MERIT`` are the near-best starts; when they lead along
more than one corridor, two corridors have nearly equal merit in the planner's own measure,
and which one wins is decided by discretisation error (the grid, the number of S
directions), not by the physics.

Corridors: two near-best starts that are neighbours on S belong to one branch when their
paths take the same route *and* the path changes continuously between them (:func:`_jumps`:
the Hausdorff distance of the two paths is at most `CONTINUITY_CELLS` cells, or it halves with
the angle interval). A route signature alone misses forks at a stagnation point: a
streamline that meets a wall head-on splits there, and the streamlines on its two sides go
different ways round, with one signature when the wall or the room's border closes the loop
(measured on the default room at 0.025 m: an aware pair whose paths from starts 1 deg apart
take one route 0.67 m apart, and a near-best sample of S on the other side). The path is then
a discontinuous function of the start direction: halving the angle interval leaves the
distance of the two paths unchanged, where a continuous fan of streamlines halves it. (A dead
zone, low gamma, is no such split: the streamlines cross it, refracted, continuously.) Each
connected run of near-best starts is one :class:`Branch`; :func:`find_branches` returns them
best first (the chosen path's branch is branch 0); more than one branch is a fork.

The sandwich (what the check need not trace): streamlines do not cross, so the paths from the
starts between two near-best starts i and j lie between the paths from i and j. When those
two arrive on one route and the loop they close (start, path i, goal, path j back) passes
through and encloses only free cells of smooth conductivity (:func:`_smooth_free`), no wall,
hole, border or shadow edge lies between them: every start between i and j arrives on that
route and the path changes continuously, so the pairs between i and j are joined untraced.
A wall may bound the region (paths i and j may slide along it; their segments never enter a
blocked cell): the paths from between them stay in the region too, and what could split them,
an obstacle or a conductivity step, would lie inside it. :func:`find_branches` tries the ends
of the near-best run first and halves it where the sandwich fails, down to neighbours, which
get the check above. The conductivity condition is needed: across a shadow edge of the aware
map the staggered interpolant of the lattice field can turn sharply, and a path from 0.25 deg
beside another lies 0.14 m from it in open space (the default room's Monte-Carlo pair 485).
Measured against tracing every near-best start: identical branches (count, signature, index,
starts, rho share, merit, path) on 1000 Monte-Carlo pairs each of paper-cluttered (seeds 0 and
7), office-rooms, smoke, paper-winner and warehouse, and 250 each of paper-cluttered and
office-rooms at 0.025 m (3107 forked planners among the 13000). Keeping the region a cell
away from every wall as well (3 x 3 blocks of free cells) was never needed on these pairs and
made the default room's fork check trace 17.0 streamlines a pair instead of 13.1 (blind 7.2
instead of 3.4).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.potential import PotentialField
from hpfcan.planning.start_circle import StartCircle
from hpfcan.planning.trajectory import (
    Trajectory,
    resample_by_arc_length,
    segment_is_free,
    trace_from_best_start,
    trace_streamline,
)
from hpfcan.scenario.config import CircleObstacle, RectangleObstacle
from hpfcan.scenario.geometry import contains, polygon_vertices

__all__ = [
    "FORK_MERIT",
    "CONTINUITY_CELLS",
    "Branch",
    "obstacle_anchors",
    "route_signature",
    "find_branches",
]

#: A point of S whose merit (the anisotropic part of rho, see the module docstring) is at
#: least this share of the best is a near-best start; the routes these points lead to are the
#: branches. For rho ~ A + B cos(theta - theta_goal) this is a cone of +-26 deg around the
#: steepest direction.
FORK_MERIT = 0.95
#: Paths of neighbouring near-best starts closer than this many cells (Hausdorff) are one branch.
CONTINUITY_CELLS = 2
#: Halvings of the angle interval before a distance that does not shrink counts as a jump.
JUMP_BISECTIONS = 4
#: A halving "shrinks" the distance when both halves are at most this share of the whole.
_SHRINK = 0.75


@dataclass(frozen=True, eq=False)
class Branch:
    """One branch: a connected run of near-best starts of S along one route (module docstring).

    Attributes
    ----------
    signature : tuple of int
        Signed crossings of the anchors' rays (see the module docstring).
    index : int
        The point of S with the largest rho on this branch.
    trajectory : Trajectory
        The path traced from that point.
    starts : int
        How many near-best points of S belong to this branch.
    rho_share : float
        rho at `index` over the largest rho on S (1 for the chosen route).
    merit : float
        The merit ``(rho - min rho) / (max rho - min rho)`` on S at `index` (1: chosen route).
    """

    signature: tuple[int, ...]
    index: int
    trajectory: Trajectory
    starts: int
    rho_share: float
    merit: float


def _inside_point(shape) -> np.ndarray:
    if isinstance(shape, CircleObstacle):
        return np.asarray(shape.center_m, dtype=float)
    if isinstance(shape, RectangleObstacle):
        return 0.5 * (np.asarray(shape.min_m) + np.asarray(shape.max_m))
    return polygon_vertices(shape).mean(axis=0)


def obstacle_anchors(workspace, in_region: np.ndarray) -> np.ndarray:
    """One anchor (x, y) [m] per obstacle of `workspace`, inside the hole it makes (k, 2),
    then one per hole the map's cells make (:meth:`RasterObstacles.anchors`).

    The obstacle's centre (vertex mean for polygons) when it lies in a cell outside
    `in_region`, else the nearest such cell centre inside the shape; NaN for an obstacle the
    grid does not see (no cell of it outside the region).
    """

    anchors = np.full((len(workspace.obstacles), 2), np.nan)
    outside = ~np.asarray(in_region, dtype=bool)
    for k, shape in enumerate(workspace.obstacles):
        centre = _inside_point(shape)
        iy, ix = workspace.cell_of(centre)
        if outside[iy, ix] and contains(shape, centre[0], centre[1]):
            anchors[k] = centre
            continue
        xx, yy = np.meshgrid(workspace.x_m, workspace.y_m)
        cells = outside & contains(shape, xx, yy)
        if cells.any():
            px, py = xx[cells], yy[cells]
            nearest = int(np.argmin(np.hypot(px - centre[0], py - centre[1])))
            anchors[k] = (px[nearest], py[nearest])
    if workspace.raster is not None:
        holes = workspace.raster.anchors(workspace.resolution_m, in_region)
        anchors = np.vstack([anchors, holes])
    return anchors


def route_signature(xy_m: np.ndarray, anchors: np.ndarray) -> tuple[int, ...]:
    """Signed crossings (k,) of the upward rays from `anchors` (k, 2) by the polyline (T, 2).

    A segment crosses the ray of q when its ends lie on different sides of x = q_x (half-open:
    ``x < q_x`` against ``x >= q_x``) and the crossing is above q_y. NaN anchors count 0.
    """
    xy = np.ascontiguousarray(xy_m, dtype=float)
    return tuple(int(c) for c in _ray_crossings(xy, np.ascontiguousarray(anchors, dtype=float)))


@njit(cache=True)
def _ray_crossings(xy, anchors):
    """:func:`route_signature`'s counts, one compiled pass over the segments per anchor."""
    counts = np.zeros(anchors.shape[0], dtype=np.int64)
    for i in range(anchors.shape[0]):
        qx, qy = anchors[i, 0], anchors[i, 1]
        if not np.isfinite(qx):
            continue
        for k in range(xy.shape[0] - 1):
            x0, y0, x1, y1 = xy[k, 0], xy[k, 1], xy[k + 1, 0], xy[k + 1, 1]
            if (x0 < qx) != (x1 < qx):
                t = (qx - x0) / (x1 - x0)
                if y0 + t * (y1 - y0) > qy:
                    counts[i] += 1 if x1 > x0 else -1
    return counts


def _coarse(xy_m: np.ndarray, tol_m: float) -> np.ndarray:
    """The path resampled every ``tol_m / 4`` of arc length (for :func:`_jumps`)."""
    return resample_by_arc_length(xy_m, tol_m / 4)[1]


def _jumps(trace_at, a: tuple, b: tuple, tol_m: float) -> bool:
    """True when the path jumps between the starts `a` and `b` (angle [deg], path (T, 2)).

    With D the Hausdorff distance of the two paths: no jump when ``D <= tol_m``; else the
    angle interval is halved: when both halves' distances are at most ``_SHRINK D`` the
    change is continuous (a fan of streamlines); otherwise the half that keeps the distance
    is halved again, up to :data:`JUMP_BISECTIONS` times, and a distance still above `tol_m`
    is a jump (a separatrix of the field between the two starts). A middle start whose
    path does not reach the goal (`trace_at` gives None) is a jump too. The paths come
    resampled every `tol_m` / 4 of arc length (:func:`_coarse`): the distances are then
    within `tol_m` / 8 of the exact ones at a sixteenth of the cost.
    """
    (ta, pa), (tb, pb) = a, b
    # each distance is needed only above the threshold it is compared with (hausdorff_m's
    # `at_least_m`): below it, both halves shrink, or the larger half is the other one
    distance = hausdorff_m(pa, pb, tol_m)
    for _ in range(JUMP_BISECTIONS):
        if distance <= tol_m:
            return False
        tm = 0.5 * (ta + tb)
        pm = trace_at(tm)
        if pm is None:
            return True
        shrunk = _SHRINK * distance
        da, db = hausdorff_m(pa, pm, shrunk), hausdorff_m(pm, pb, shrunk)
        if max(da, db) <= shrunk:
            return False
        if da >= db:
            tb, pb, distance = tm, pm, da
        else:
            ta, pa, distance = tm, pm, db
    return distance > tol_m


#: The most the conductivity may change over a cell's 3 x 3 block (its free cells) [dB] for
#: the sandwich of :func:`find_branches` (:func:`_smooth_free`).
SMOOTH_DB = 1.0
_SMOOTH_FREE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _smooth_free(op) -> np.ndarray:
    """Free cells (ny, nx) bool whose conductivity changes by at most :data:`SMOOTH_DB` over
    the free cells of their 3 x 3 block. Across a conductivity step (a shadow edge of the
    aware map) the staggered interpolant of the lattice field can turn sharply: on the default
    room's aware map a path from 0.25 deg beside another lies 0.14 m from it in open space, a
    cut the fork check finds, so the sandwich does not skip starts across such a step."""
    if op not in _SMOOTH_FREE:
        ny, nx = op.shape
        log_gamma = np.full((ny + 2, nx + 2), np.nan)
        log_gamma[1:-1, 1:-1] = np.log(np.where(op.in_region, op.gamma, np.nan))
        blocks = np.stack(
            [
                log_gamma[1 + dy : ny + 1 + dy, 1 + dx : nx + 1 + dx]
                for dy in (-1, 0, 1)
                for dx in (-1, 0, 1)
            ]
        )
        # fmax / fmin leave out the NaN of blocked cells; a free cell's own value is never NaN
        spread = np.fmax.reduce(blocks, axis=0) - np.fmin.reduce(blocks, axis=0)
        _SMOOTH_FREE[op] = op.in_region & (spread <= SMOOTH_DB * np.log(10) / 10)
    return _SMOOTH_FREE[op]


def _near_run(near: np.ndarray, best: int, n: int) -> tuple[int, int] | None:
    """(first, last) index of S (``last`` may exceed n) of the run of consecutive near-best
    points that holds `best`, when it holds every near-best point and is not all of S; else
    None."""
    members = set(near.tolist())
    if len(members) == n:
        return None
    first, last = best, best
    while (first - 1) % n in members:
        first -= 1
    while (last + 1) % n in members:
        last += 1
    return (first % n, first % n + last - first) if last - first + 1 == len(members) else None


@njit(cache=True)
def _open_between(a, b, smooth, h):
    """True when the closed loop `a` then `b` reversed ((Ta, 2), (Tb, 2) [m], both from the
    start to the goal) passes through and encloses only `smooth` cells (free cells of a smooth
    conductivity, :func:`_smooth_free`): the region between the two paths holds no wall,
    border, hole or conductivity step.

    The loop's edges are the paths' segments, which never enter a blocked cell; they are
    checked every quarter cell for the conductivity (a point on a face between a free and a
    blocked cell may count in the blocked one, which only refuses the sandwich). Enclosed cells
    are found by the even-odd rule on the rows of cell centres (the crossings of each row,
    sorted, pair up).
    """
    ny, nx = smooth.shape
    na, nb = a.shape[0], b.shape[0]
    n = na + nb
    loop = np.empty((n, 2))
    loop[:na] = a
    loop[na:] = b[::-1]
    capacity = n
    for k in range(n):
        capacity += int(abs(loop[(k + 1) % n, 1] - loop[k, 1]) / h) + 1
    rows = np.empty(capacity, dtype=np.int64)
    xs = np.empty(capacity)
    count = 0
    for k in range(n):
        x0, y0 = loop[k, 0], loop[k, 1]
        x1, y1 = loop[(k + 1) % n, 0], loop[(k + 1) % n, 1]
        pieces = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (0.25 * h))))
        for t in range(pieces + 1):
            x = x0 + (x1 - x0) * (t / pieces)
            y = y0 + (y1 - y0) * (t / pieces)
            ix, iy = int(math.floor(x / h)), int(math.floor(y / h))
            if not (0 <= ix < nx and 0 <= iy < ny and smooth[iy, ix]):
                return False
        # rows of cell centres y_c = (iy + 0.5) h the edge crosses (half-open in y)
        lo, hi = min(y0, y1), max(y0, y1)
        for iy in range(max(int(math.floor(lo / h - 0.5)), 0), min(int(math.ceil(hi / h)), ny)):
            yc = (iy + 0.5) * h
            if (y0 > yc) != (y1 > yc):
                rows[count] = iy
                xs[count] = x0 + (yc - y0) * (x1 - x0) / (y1 - y0)
                count += 1
    if count % 2:
        return False
    # every crossing lies in the grid (its edge was checked): sort by row, then by x
    order = np.argsort(rows[:count] * (nx + 1.0) * h + xs[:count])
    for k in range(0, count, 2):
        row, x_lo, x_hi = rows[order[k]], xs[order[k]], xs[order[k + 1]]
        if rows[order[k + 1]] != row:
            return False
        for ix in range(max(int(math.ceil(x_lo / h - 0.5)), 0), nx):
            if (ix + 0.5) * h > x_hi:
                break
            if not smooth[row, ix]:
                return False
    return True


def find_branches(
    field: PotentialField,
    start_m,
    goal_m,
    circle: StartCircle,
    anchors: np.ndarray,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
    chosen: Trajectory,
    candidates: list[Trajectory] | None = None,
    merit: float = FORK_MERIT,
) -> list[Branch]:
    """The branches of the near-best points of S, the chosen path's first (module docstring).

    `chosen` is the path from the rho maximum; the other points with a merit of at least
    `merit` are traced (or taken from `candidates`, the paths from every point of S, when
    given). Paths that do not reach the goal are no route. Neighbouring near-best points are
    one branch when they take the same route and the path is continuous between them
    (:func:`_jumps`, with `CONTINUITY_CELLS` cells of the field's grid). Empty when `chosen`
    did not reach the goal.
    """
    best = circle.best
    if best < 0 or not chosen.reached:
        return []
    traced: dict[int, Trajectory] = {best: chosen}
    trace = (field, start_m, goal_m, circle, anchors, step_m, goal_tolerance_m, max_length_m)
    branches = _branches(*trace, traced, candidates, merit, sandwich=True)
    if branches is None:
        # a sandwiched start's path did not arrive after all: decide with every start traced
        branches = _branches(*trace, traced, candidates, merit, sandwich=False)
    return branches


def _branches(
    field: PotentialField,
    start_m,
    goal_m,
    circle: StartCircle,
    anchors: np.ndarray,
    step_m: float,
    goal_tolerance_m: float,
    max_length_m: float,
    traced: dict[int, Trajectory],
    candidates: list[Trajectory] | None,
    merit: float,
    sandwich: bool,
) -> list[Branch] | None:
    """:func:`find_branches` given the paths `traced` so far (index -> path, the chosen one
    among them); with `sandwich`, the starts between two paths that bound an open region are
    not traced (None when a branch's best start among them does not arrive after all)."""
    best = circle.best
    rho = circle.rho
    n = len(rho)
    span = rho[best] - np.nanmin(rho)
    merits = (rho - np.nanmin(rho)) / span if span > 0 else np.where(np.isfinite(rho), 1.0, 0.0)
    near = np.flatnonzero(np.nan_to_num(merits, nan=-np.inf) >= merit)

    def path_of(k: int) -> Trajectory:
        if k not in traced:
            traced[k] = (
                candidates[k]
                if candidates is not None
                else trace_from_best_start(
                    field, start_m, goal_m, circle, step_m, goal_tolerance_m, max_length_m, index=k
                )
            )
        return traced[k]

    signatures: dict[int, tuple[int, ...]] = {}

    def signature_of(k: int) -> tuple[int, ...]:
        if k not in signatures:
            signatures[k] = route_signature(path_of(k).xy_m, anchors)
        return signatures[k]

    # adjacent near-best pairs (k, k + 1) joined by the sandwich, with their route
    run = _near_run(near, best, n) if sandwich else None
    joined: dict[int, tuple[int, ...]] = {}
    if run is not None:
        smooth, h = _smooth_free(field.operator), field.operator.resolution_m

        def sandwich(i: int, j: int) -> None:
            # the paths from i and j bound every path from between them (streamlines do not
            # cross); both arriving on one route with only open cells between them, every
            # start between them arrives on that route, continuously: no cut between i and j
            a, b = path_of(i % n), path_of(j % n)
            if (
                a.reached
                and b.reached
                and signature_of(i % n) == signature_of(j % n)
                and _open_between(a.xy_m, b.xy_m, smooth, h)
            ):
                joined.update((k % n, signatures[i % n]) for k in range(i, j))
            elif j - i > 1:
                sandwich(i, (i + j) // 2)
                sandwich((i + j) // 2, j)

        if run[1] > run[0]:
            sandwich(*run)
    # the near-best points whose path arrives: traced, or between two sandwiching paths
    members = [
        int(k)
        for k in near
        if int(k) in joined or (int(k) - 1) % n in joined or path_of(int(k)).reached
    ]
    for k in members:
        if k not in traced:
            signatures[k] = joined.get(k, joined.get((k - 1) % n))
    paths = {k: traced[k] for k in members if k in traced}
    start = np.asarray(start_m, dtype=float)
    radius = float(np.hypot(*(circle.points_m[best] - start)))
    in_region = field.operator.in_region
    tol = CONTINUITY_CELLS * field.operator.resolution_m
    coarse: dict[int, np.ndarray] = {}

    def coarse_of(k: int) -> np.ndarray:
        if k not in coarse:
            coarse[k] = _coarse(paths[k].xy_m, tol)
        return coarse[k]

    def trace_at(angle_deg: float) -> np.ndarray | None:
        theta = np.deg2rad(angle_deg)
        point = start + radius * np.array([np.cos(theta), np.sin(theta)])
        if not segment_is_free(in_region, field.operator.resolution_m, start, point):
            return None
        xy, status = trace_streamline(
            field, point, goal_m, step_m, goal_tolerance_m, max_length_m, prefix_m=start
        )
        return _coarse(xy, tol) if status == "reached" else None

    # union of neighbouring near-best starts on one continuous route
    parent = {k: k for k in members}

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    step_deg = 360.0 / n
    for k in members:
        nxt = (k + 1) % n
        if nxt == k or nxt not in parent:
            continue
        if k not in joined:
            if signature_of(k) != signature_of(nxt):
                continue
            a = (float(circle.angles_deg[k]), coarse_of(k))
            b = (float(circle.angles_deg[k]) + step_deg, coarse_of(nxt))
            if _jumps(trace_at, a, b, tol):
                continue
        parent[root(nxt)] = root(k)
    groups: dict[int, list[int]] = {}
    for k in sorted(members, key=lambda k: (-rho[k], k)):
        groups.setdefault(root(k), []).append(k)
    if not all(path_of(ks[0]).reached for ks in groups.values()):
        return None
    return [
        Branch(
            signature_of(ks[0]),
            ks[0],
            path_of(ks[0]),
            len(ks),
            float(rho[ks[0]] / rho[best]),
            float(merits[ks[0]]),
        )
        for ks in groups.values()
    ]
