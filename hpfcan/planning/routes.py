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

Sandwich rule (which starts need a trace): streamlines of a potential field do not cross, so
the streamline from a point of S between two others stays in the strip their paths and the
arc of S between them enclose (for an arc under :data:`SANDWICH_MAX_DEG`, the side the two
paths enclose). When the two ends of an arc of near-best starts reach the goal along one
route within `CONTINUITY_CELLS` cells (Hausdorff) of each other, every start between them is
taken to reach the goal on that route, continuously, and is counted in the branch without a
trace (its rho is known from S; a start that would not reach the goal between two that do is
what the rule rules out: a streamline cannot leave the strip); otherwise the arc is halved at
its middle start, down to neighbours, which get the test above. The start with the best rho
of a branch is always traced (its path is the branch's path); should it contradict the rule
(not reach the goal, or take another route), every near-best start is traced instead.
Measured on Monte-Carlo pairs of the shipped scenarios: the same branches as tracing every
near-best start (tests/test_routes.py). It saves about a tenth of the traces on the default
room only: the paths of neighbouring starts of a fan are mostly more than 2 cells apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.planning.analysis import hausdorff_m, hausdorff_within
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
    "near_best_arcs",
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
#: Widest arc of S [deg] whose points the sandwich rule assigns from the arc's two ends.
SANDWICH_MAX_DEG = 90.0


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
    distance = hausdorff_m(pa, pb)
    for _ in range(JUMP_BISECTIONS):
        if distance <= tol_m:
            return False
        tm = 0.5 * (ta + tb)
        pm = trace_at(tm)
        if pm is None:
            return True
        da, db = hausdorff_m(pa, pm), hausdorff_m(pm, pb)
        if max(da, db) <= _SHRINK * distance:
            return False
        if da >= db:
            tb, pb, distance = tm, pm, da
        else:
            ta, pa, distance = tm, pm, db
    return distance > tol_m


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
    `merit` are traced where the sandwich rule (module docstring) needs them, or taken from
    `candidates`, the paths from every point of S, when given. Paths that do not reach the
    goal are no route. Neighbouring near-best points are one branch when they take the same
    route and the path is continuous between them (:func:`_jumps`, with `CONTINUITY_CELLS`
    cells of the field's grid). Empty when `chosen` did not reach the goal.
    """
    if circle.best < 0 or not chosen.reached:
        return []
    near_best = _NearBest(
        field,
        start_m,
        goal_m,
        circle,
        anchors,
        (step_m, goal_tolerance_m, max_length_m),
        chosen,
        candidates,
        merit,
    )
    branches = near_best.branches(sandwich=True)
    return branches if branches is not None else near_best.branches(sandwich=False)


def near_best_arcs(near: np.ndarray, n: int) -> list[tuple[list[int], bool]]:
    """The runs of consecutive indices of `near` (sorted, in 0..n-1) on a circle of `n` points.

    Each run is (indices in circle order, closed): a run through n-1 and 0 wraps around; a
    closed run is the whole circle (its last index neighbours its first).
    """
    runs: list[list[int]] = []
    for k in (int(k) for k in near):
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    if len(runs) == 1 and len(runs[0]) == n:
        return [(runs[0], n > 1)]
    if len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
        runs[0] = runs.pop() + runs[0]
    return [(run, False) for run in runs]


class _NearBest:
    """The near-best points of S of one pair, their paths traced on demand and cached."""

    def __init__(self, field, start_m, goal_m, circle, anchors, limits, chosen, candidates, merit):
        self.field, self.goal_m, self.circle, self.anchors = field, goal_m, circle, anchors
        self.start = np.asarray(start_m, dtype=float)
        self.limits = limits  # step, goal tolerance, max length [m]
        self.candidates = candidates
        rho = circle.rho
        self.n = len(rho)
        best = circle.best
        span = rho[best] - np.nanmin(rho)
        if span > 0:
            self.merits = (rho - np.nanmin(rho)) / span
        else:
            self.merits = np.where(np.isfinite(rho), 1.0, 0.0)
        self.near = np.flatnonzero(np.nan_to_num(self.merits, nan=-np.inf) >= merit)
        self.paths: dict[int, Trajectory] = {best: chosen}
        self.signatures: dict[int, tuple[int, ...]] = {}
        self.coarse: dict[int, np.ndarray] = {}
        self.radius = float(np.hypot(*(circle.points_m[best] - self.start)))
        self.tol = CONTINUITY_CELLS * field.operator.resolution_m

    def path(self, k: int) -> Trajectory:
        """The path from point `k` of S (traced once)."""
        if k not in self.paths:
            if self.candidates is not None:
                self.paths[k] = self.candidates[k]
            else:
                self.paths[k] = trace_from_best_start(
                    self.field, self.start, self.goal_m, self.circle, *self.limits, index=k
                )
        return self.paths[k]

    def reached(self, k: int) -> bool:
        return self.path(k).reached

    def signature(self, k: int) -> tuple[int, ...]:
        if k not in self.signatures:
            self.signatures[k] = route_signature(self.path(k).xy_m, self.anchors)
        return self.signatures[k]

    def coarse_path(self, k: int) -> np.ndarray:
        if k not in self.coarse:
            self.coarse[k] = _coarse(self.path(k).xy_m, self.tol)
        return self.coarse[k]

    def same_route(self, k: int, m: int) -> bool:
        """Both paths reach the goal along one route (signature)."""
        return self.reached(k) and self.reached(m) and self.signature(k) == self.signature(m)

    def trace_at(self, angle_deg: float) -> np.ndarray | None:
        """The coarse path from the point of S at `angle_deg` (None unless it reaches)."""
        op = self.field.operator
        theta = np.deg2rad(angle_deg)
        point = self.start + self.radius * np.array([np.cos(theta), np.sin(theta)])
        if not segment_is_free(op.in_region, op.resolution_m, self.start, point):
            return None
        xy, status = trace_streamline(self.field, point, self.goal_m, *self.limits)
        return _coarse(np.vstack([self.start, xy]), self.tol) if status == "reached" else None

    def neighbours_join(self, k: int, m: int) -> bool:
        """Neighbouring points `k`, `m` = k + 1 of S are one branch: one route, no jump."""
        if not self.same_route(k, m):
            return False
        angle = float(self.circle.angles_deg[k])
        a = (angle, self.coarse_path(k))
        b = (angle + 360.0 / self.n, self.coarse_path(m))
        return not _jumps(self.trace_at, a, b, self.tol)

    def sandwiched(self, k: int, m: int, steps: int) -> bool:
        """The paths from `k` and `m`, `steps` points of S apart counter-clockwise, enclose
        the points between them (a wedge under :data:`SANDWICH_MAX_DEG`) and take one route
        within the continuity distance."""
        if steps * 360.0 / self.n >= SANDWICH_MAX_DEG or not self.same_route(k, m):
            return False
        return hausdorff_within(self.coarse_path(k), self.coarse_path(m), self.tol)

    def branches(self, sandwich: bool) -> list[Branch] | None:
        """The branches; with `sandwich`, None when a traced path contradicts the rule."""
        parent = {int(k): int(k) for k in self.near}

        def root(k: int) -> int:
            while parent[k] != k:
                k = parent[k]
            return k

        def join(k: int, m: int) -> None:
            parent[root(m)] = root(k)

        inferred: set[int] = set()
        for run, closed in near_best_arcs(self.near, self.n):
            pending = [(0, len(run) - 1)]
            while pending:
                lo, hi = pending.pop()
                if hi - lo == 1:
                    if self.neighbours_join(run[lo], run[hi]):
                        join(run[lo], run[hi])
                elif hi - lo > 1 and sandwich and self.sandwiched(run[lo], run[hi], hi - lo):
                    between = run[lo + 1 : hi]
                    if any(not self.same_route(run[lo], k) for k in between if k in self.paths):
                        return None
                    for k in run[lo + 1 : hi + 1]:
                        join(run[lo], k)
                    inferred.update(k for k in between if k not in self.paths)
                elif hi - lo > 1:
                    mid = (lo + hi) // 2
                    pending += [(mid, hi), (lo, mid)]
            if closed and self.neighbours_join(run[-1], run[0]):
                join(run[-1], run[0])
        rho = self.circle.rho
        members = [k for k in parent if k in inferred or self.reached(k)]
        groups: dict[int, list[int]] = {}
        for k in sorted(members, key=lambda k: (-rho[k], k)):
            groups.setdefault(root(k), []).append(k)
        branches = []
        for ks in groups.values():
            top = ks[0]
            if top in inferred:
                traced = next(k for k in ks if k not in inferred)
                if not self.same_route(top, traced):
                    return None
            branches.append(
                Branch(
                    self.signature(top),
                    top,
                    self.path(top),
                    len(ks),
                    float(rho[top] / rho[self.circle.best]),
                    float(self.merits[top]),
                )
            )
        return branches
