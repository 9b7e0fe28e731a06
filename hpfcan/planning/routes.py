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
point). When a point of S with ``m_k >= FORK_MERIT`` leads along another route, two corridors
have nearly equal merit in the planner's own measure, and which one wins is decided by
discretisation error (the grid, the number of S directions), not by the physics.
:func:`find_branches` finds the route of every such point of S and returns one :class:`Branch`
per route, best first (the chosen path's route is branch 0); more than one branch is a fork.
Streamlines do not cross, so the near-best points between two whose paths take one route take
it too: each arc of near-best points is bisected, a few traces a planner instead of one per
point (the best point of each route is always traced, and if it contradicts the bisection
every point is).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.planning.potential import PotentialField
from hpfcan.planning.start_circle import StartCircle
from hpfcan.planning.trajectory import Trajectory, trace_from_best_start
from hpfcan.scenario.config import CircleObstacle, RectangleObstacle
from hpfcan.scenario.geometry import contains, polygon_vertices

__all__ = [
    "FORK_MERIT",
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
#: Relative distance outside S of the probe that tells the inside of a bisection loop.
PROBE_OFFSET = 1e-6


@dataclass(frozen=True, eq=False)
class Branch:
    """One route among the near-best starts of S.

    Attributes
    ----------
    signature : tuple of int
        Signed crossings of the anchors' rays (see the module docstring).
    index : int
        The point of S with the largest rho on this route.
    trajectory : Trajectory
        The path traced from that point.
    starts : int
        How many near-best points of S lead along this route.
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
    """The routes of the near-best points of S, the chosen path's first (see module docstring).

    `chosen` is the path from the rho maximum; the routes of the other points with a merit of
    at least `merit` are found by bisection of each arc of S they form
    (:func:`_arc_routes`: two traced ends on one route settle the points between them), and
    the best point of every route is traced. Paths come from `candidates` (the paths from
    every point of S) when given. Paths that do not reach the goal are no route. Empty when
    `chosen` did not.
    """
    best = circle.best
    if best < 0 or not chosen.reached:
        return []
    rho = circle.rho
    span = rho[best] - np.nanmin(rho)
    merits = (rho - np.nanmin(rho)) / span if span > 0 else np.where(np.isfinite(rho), 1.0, 0.0)
    near = np.flatnonzero(np.nan_to_num(merits, nan=-np.inf) >= merit)
    paths: dict[int, Trajectory] = {best: chosen}

    def route(k: int) -> tuple[int, ...] | None:
        if k not in paths:
            paths[k] = (
                candidates[k]
                if candidates is not None
                else trace_from_best_start(
                    field, start_m, goal_m, circle, step_m, goal_tolerance_m, max_length_m, index=k
                )
            )
        path = paths[k]
        return route_signature(path.xy_m, anchors) if path.reached else None

    def caught(piece: list[int]) -> bool:
        """True when the loop (arc `piece` of S, the path of its last point, the path of its
        first point back) winds around a probe just outside the arc's middle point: the
        streamlines from the points between start on the loop's inside."""
        first, last = paths[piece[0]].xy_m[1:], paths[piece[-1]].xy_m[1:]
        arc = circle.points_m[piece]
        loop = np.vstack([arc, last, first[::-1], arc[:1]])
        centre = np.asarray(start_m, dtype=float)
        probe = centre + (circle.points_m[piece[len(piece) // 2]] - centre) * (1 + PROBE_OFFSET)
        return route_signature(loop, probe[None, :])[0] != 0

    routes = _group(_arc_routes(near, len(rho), route, caught), rho)
    # each route's best point carries its branch: trace it if it was settled by bisection; a
    # route it does not confirm (a crossing of discrete streamlines) means every point is traced
    if any(route(ks[0]) != sig for sig, ks in routes.items()):
        routes = _group(_arc_routes(near, len(rho), route, lambda piece: False), rho)
    return [
        Branch(
            sig, ks[0], paths[ks[0]], len(ks), float(rho[ks[0]] / rho[best]), float(merits[ks[0]])
        )
        for sig, ks in routes.items()
    ]


def _arcs(indices: np.ndarray, n: int) -> list[list[int]]:
    """The sorted `indices` of the n points of S split into runs of neighbours around S."""
    runs: list[list[int]] = []
    for k in indices.tolist():
        if runs and k == runs[-1][-1] + 1:
            runs[-1].append(k)
        else:
            runs.append([k])
    if len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
        runs[0] = runs.pop() + runs[0]
    return runs


def _arc_routes(near: np.ndarray, n: int, route, caught) -> dict[int, tuple | None]:
    """The route (signature, None: no route) of every point of `near` (indices of S, n points).

    `route(k)` traces point k. Streamlines of the potential do not cross, so when the paths
    from the two ends of a piece of arc take one route, the loop they close with the arc
    encloses no obstacle, and the streamlines from the points between, if they start on its
    inside (`caught(piece)`), stay there and take that route too. Each arc of `near` is
    bisected until its pieces are settled so or have no point between their ends.
    """
    route_of: dict[int, tuple | None] = {}

    def settle(arc: list[int], lo: int, hi: int) -> None:
        if hi - lo < 2:
            return
        ends = route_of[arc[lo]]
        if ends is not None and ends == route_of[arc[hi]] and caught(arc[lo : hi + 1]):
            route_of.update(dict.fromkeys(arc[lo + 1 : hi], ends))
            return
        mid = (lo + hi) // 2
        route_of[arc[mid]] = route(arc[mid])
        settle(arc, lo, mid)
        settle(arc, mid, hi)

    for arc in _arcs(near, n):
        for end in {arc[0], arc[-1]}:
            route_of[end] = route(end)
        settle(arc, 0, len(arc) - 1)
    return route_of


def _group(route_of: dict[int, tuple | None], rho: np.ndarray) -> dict[tuple, list[int]]:
    """Points by route, routes in the order of their best point, points by falling rho."""
    routes: dict[tuple, list[int]] = {}
    for k in sorted(route_of, key=lambda k: (-rho[k], k)):
        if route_of[k] is not None:
            routes.setdefault(route_of[k], []).append(k)
    return routes
