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
:func:`find_branches` traces every such point of S and returns one :class:`Branch` per route,
best first (the chosen path's route is branch 0); more than one branch is a fork.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    x0, y0 = xy_m[:-1, 0], xy_m[:-1, 1]
    x1, y1 = xy_m[1:, 0], xy_m[1:, 1]
    counts = []
    for qx, qy in anchors:
        if not np.isfinite(qx):
            counts.append(0)
            continue
        cross = (x0 < qx) != (x1 < qx)
        t = (qx - x0[cross]) / (x1[cross] - x0[cross])
        above = y0[cross] + t * (y1[cross] - y0[cross]) > qy
        counts.append(int(np.sum(np.where(x1[cross] > x0[cross], 1, -1)[above])))
    return tuple(counts)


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

    `chosen` is the path from the rho maximum; the other points with a merit of at least
    `merit` are traced (or taken from `candidates`, the paths from every point of S, when
    given). Paths that do not reach the goal are no route. Empty when `chosen` did not.
    """
    best = circle.best
    if best < 0 or not chosen.reached:
        return []
    rho = circle.rho
    span = rho[best] - np.nanmin(rho)
    merits = (rho - np.nanmin(rho)) / span if span > 0 else np.where(np.isfinite(rho), 1.0, 0.0)
    near = np.flatnonzero(np.nan_to_num(merits, nan=-np.inf) >= merit)
    near = sorted(near, key=lambda k: (-rho[k], k))
    routes: dict[tuple[int, ...], list[int]] = {}
    paths: dict[int, Trajectory] = {}
    for k in near:
        if k == best:
            path = chosen
        elif candidates is not None:
            path = candidates[k]
        else:
            path = trace_from_best_start(
                field, start_m, goal_m, circle, step_m, goal_tolerance_m, max_length_m, index=k
            )
        if path.reached:
            paths[k] = path
            routes.setdefault(route_signature(path.xy_m, anchors), []).append(k)
    return [
        Branch(
            sig, ks[0], paths[ks[0]], len(ks), float(rho[ks[0]] / rho[best]), float(merits[ks[0]])
        )
        for sig, ks in routes.items()
    ]
