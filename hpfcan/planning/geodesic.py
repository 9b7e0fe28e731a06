"""The optimal-Upsilon baseline: the obstacle-free path that minimises ``integral ds / eta``.

Metric. The cost of a path q is ``U[q] = integral c(q(s)) ds`` with ``c = 1 / eta``,
``eta = log2(1 + gamma)`` [bit/s/Hz] (`metric: eta`, the summary's ``upsilon``), or
``c = 1 / gamma`` (`metric: gamma`, ``upsilon_gamma``), where gamma is the linear SNR of the
map the aware planner uses (``planner.plan_on``). The raw SNR is used, without the planner's
conductivity floor, because the summary integrates the raw SNR too.

Eikonal. The value function ``T(p) = min_q U[q]`` over paths from the start to p inside the
planner's free region solves ``|grad T| = c`` with ``T = 0`` at the start. It is computed by
fast marching (:mod:`hpfcan.planning.fast_marching`, second order by default) on a grid `refinement`
times finer than the workspace (default 2), with every fine cell of a cell outside the region
masked, so no path crosses an obstacle. The cost at the fine cell centres is the SNR sampled
exactly as the path metrics sample it (bilinear in dB,
:meth:`~hpfcan.radio.channel.ChannelMap.sample_snr_db`): on the workspace grid itself the march
would see only cell-centre values and put the geodesic along shadow edges and walls, where the
metrics' interpolation blends in the dark side, so that the reported ``upsilon`` of the
"optimum" exceeded the HPF path's in about 2 % of random pairs; at refinement 2 the march and
the metric agree.

Dynamic range. ``eta = log1p(gamma) / ln 2`` keeps eta accurate for any gamma (``log2(1 +
gamma)`` is 0 below gamma = 1e-16, i.e. -160 dB), and the march keeps its steps on any T (its
module docstring): on maps whose cost spans 1e7 and more, a fast-marching code that forms the
upwind quadratic in absolute values loses every step behind a dark region, and the descent
stagnates on the flat T it leaves. The cost is capped at :data:`MAX_COST_RATIO` times its
smallest value on the region: beyond that ratio a step of the cheapest cell falls below the
32 digits of T on the largest grid. The cap binds only where eta is 20 orders of magnitude
below its best value (an SNR about 200 dB under the best cell's);
:attr:`GeodesicPath.capped_cells` counts the cells it changed.

Backtracking. The minimiser ends at the goal and is recovered by descending T from the goal,
``dp/ds = -grad T / |grad T|``, until it is within the goal tolerance of the start. The face
differences of T between two cells of the region form a staggered gradient, the layout of
:class:`~hpfcan.planning.potential.PotentialField` (zero on closed faces, so the descent cannot
cross a wall), and the descent reuses the streamline kernel of :mod:`hpfcan.planning.trajectory`
(fixed-step RK4, step halving at walls); its status has the same meaning. At a convex obstacle
corner, where the geodesic wraps around the cone tip of T, that kernel stops as ``blocked``;
the trace then takes :data:`CORNER_HOPS` steps of discrete descent over cell values (to the lowest
8-neighbour, never cutting a blocked corner) and resumes. The path is returned from start
to goal.

"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hpfcan.planning.fast_marching import MarchedField, march
from hpfcan.planning.potential import interior_cells
from hpfcan.planning.trajectory import _trace
from hpfcan.scenario.grid import cell_index

__all__ = [
    "GeodesicPath",
    "METRICS",
    "MAX_COST_RATIO",
    "eikonal_speed",
    "marching_cost",
    "solve_travel_time",
    "trace_geodesic",
    "geodesic_path",
]

#: metric name -> summary column it minimises
METRICS = {"eta": "upsilon", "gamma": "upsilon_gamma"}
_STATUS = ("reached", "stagnated", "max_steps", "blocked", "start_blocked")
#: Cells of discrete descent taken past an obstacle corner before the continuous descent resumes.
CORNER_HOPS = 2
_MAX_RESTARTS = 1000
#: Largest ratio of the marching cost to its smallest value (see the module docstring).
MAX_COST_RATIO = 1e20


@dataclass(frozen=True, eq=False)
class GeodesicPath:
    """A minimiser of the path cost, from start to goal.

    Attributes
    ----------
    xy_m : (T, 2) ndarray
        Path points [m], from the start to the goal (if the descent reached the start).
    status : str
        Status of the descent, as for :class:`~hpfcan.planning.trajectory.Trajectory`.
    metric : str
        ``"eta"`` or ``"gamma"`` (see :data:`METRICS`).
    travel_time : float
        The fast-marching value ``T(goal)``: the eikonal's estimate of the minimum cost
        [m / (bit/s/Hz)] or [m].
    T : (ny r, nx r) ndarray
        The value function at the centres of the refined cells (refinement r; NaN outside the
        region).
    capped_cells : int
        Fine cells whose cost was capped at :data:`MAX_COST_RATIO` times the smallest.
    """

    xy_m: np.ndarray
    status: str
    metric: str
    travel_time: float
    T: np.ndarray
    capped_cells: int = 0

    @property
    def length_m(self) -> float:
        """Arc length of the polyline [m]."""
        return float(np.sum(np.hypot(*np.diff(self.xy_m, axis=0).T)))


def eikonal_speed(snr_db: np.ndarray, metric: str) -> np.ndarray:
    """The marching speed ``1 / c``: eta = log2(1 + gamma) or gamma, from SNR [dB] (ny, nx).

    eta is evaluated as ``log1p(gamma) / ln 2``, accurate down to the smallest float gamma.
    """
    gamma = 10.0 ** (np.asarray(snr_db, dtype=float) / 10.0)
    if metric == "eta":
        return np.log1p(gamma) / math.log(2.0)
    if metric == "gamma":
        return gamma
    raise ValueError(f"unknown geodesic metric {metric!r}; use one of {sorted(METRICS)}")


def marching_cost(speed: np.ndarray, in_region: np.ndarray) -> tuple[np.ndarray, int]:
    """The cost ``1 / speed`` capped at :data:`MAX_COST_RATIO` times its smallest value on the
    region, and the number of region cells the cap changed (a zero speed is capped too)."""
    in_region = np.asarray(in_region, dtype=bool)
    with np.errstate(divide="ignore"):
        cost = 1.0 / np.asarray(speed, dtype=float)
    cheapest = float(np.min(cost[in_region])) if np.any(in_region) else 1.0
    cap = cheapest * MAX_COST_RATIO
    capped = in_region & ~(cost <= cap)
    return np.where(capped, cap, cost), int(np.count_nonzero(capped))


def solve_travel_time(
    speed: np.ndarray, in_region: np.ndarray, resolution_m: float, source_m, order: int = 2
) -> MarchedField:
    """Value function T of ``|grad T| = 1 / speed`` with T = 0 at the point `source_m`.

    Cells outside `in_region` are obstacles; cells the front cannot reach are NaN. The cost is
    capped as :func:`marching_cost` says.
    """
    cost, _ = marching_cost(speed, in_region)
    return march(cost, in_region, resolution_m, source_m, order=order)


def _descend_cells(T: MarchedField, point, hops: int) -> np.ndarray | None:
    """Cell centres (k, 2) from the cell holding `point` down `hops` steps of T.

    Each step goes to the 8-neighbour with the smallest T below the current one; a diagonal
    step needs both cells beside it free, so the straight hop never cuts a blocked corner.
    Returns None when no neighbour is lower (the source).
    """
    ny, nx = T.hi.shape
    h = T.resolution_m
    free = np.isfinite(T.hi)
    iy, ix = (int(i) for i in cell_index(point, h, (ny, nx)))
    centres = [((ix + 0.5) * h, (iy + 0.5) * h)]
    for _ in range(hops):
        best, step = (iy, ix), None
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                jx, jy = ix + di, iy + dj
                if (di, dj) == (0, 0) or not (0 <= jx < nx and 0 <= jy < ny):
                    continue
                if di and dj and not (free[iy, jx] and free[jy, ix]):
                    continue
                if free[jy, jx] and T.lower((jy, jx), best):
                    best, step = (jy, jx), (jx, jy)
        if step is None:
            return None if len(centres) == 1 else np.asarray(centres)
        ix, iy = step
        centres.append(((ix + 0.5) * h, (iy + 0.5) * h))
    return np.asarray(centres)


def trace_geodesic(
    T: MarchedField,
    start_m,
    goal_m,
    step_m: float,
    tolerance_m: float,
    max_length_m: float,
) -> tuple[np.ndarray, str]:
    """Descend T from `goal_m` towards `start_m`; return the path (K, 2) ending at the goal and
    the status (``reached`` when it begins at the start).

    Where the continuous descent is blocked (the cone tip of T at a convex obstacle corner,
    which the geodesic wraps around) it continues :data:`CORNER_HOPS` cells by discrete
    descent on the cell values and resumes; on a converged march every cell but the source has
    a lower neighbour, so this always makes progress.
    """
    grad_x, grad_y = T.face_gradients()
    resolution_m = T.resolution_m
    blocked = ~np.isfinite(T.hi)
    interior = interior_cells(~blocked)
    max_steps = int(math.ceil(max_length_m / step_m))
    out = np.empty((max_steps + 2, 2))
    pieces = []
    point = np.asarray(goal_m, dtype=float)
    status = "max_steps"
    for _ in range(_MAX_RESTARTS):
        n, code = _trace(
            grad_x,
            grad_y,
            blocked,
            interior,
            float(resolution_m),
            float(point[0]),
            float(point[1]),
            float(start_m[0]),
            float(start_m[1]),
            float(step_m),
            float(tolerance_m),
            max_steps,
            out,
        )
        pieces.append(out[:n].copy())
        status = _STATUS[code]
        if status not in ("blocked", "stagnated"):
            break
        hops = _descend_cells(T, pieces[-1][-1], CORNER_HOPS)
        if hops is None:
            break
        pieces.append(hops)
        point = hops[-1]
        if math.dist(point, start_m) <= tolerance_m:
            pieces.append(np.asarray(start_m, dtype=float)[None, :])
            status = "reached"
            break
    # reached: the kernel ends exactly on its target, so the reversed path begins at the start;
    # otherwise it begins where the descent stopped
    return np.vstack(pieces)[::-1].copy(), status


def geodesic_path(ctx, start_m, goal_m) -> GeodesicPath:
    """The geodesic of the scenario's ``geodesic`` section for one pair of a planning context.

    `ctx` is the :class:`~hpfcan.pipeline.context.PlanningContext`; the free region is the aware
    operator's and the SNR map the aware planner's, sampled on the refined grid exactly as the
    path metrics sample it.
    """
    cfg = ctx.cfg
    metric = cfg.geodesic.metric
    refinement = cfg.geodesic.refinement
    kind = "zf" if cfg.planner.plan_on == "snr_zf" else "reference"
    ny, nx = ctx.workspace.shape
    h = ctx.workspace.resolution_m / refinement
    xx, yy = np.meshgrid(
        (np.arange(nx * refinement) + 0.5) * h, (np.arange(ny * refinement) + 0.5) * h
    )
    speed = eikonal_speed(ctx.channel.sample_snr_db(np.stack([xx, yy], axis=-1), kind), metric)
    in_region = np.repeat(
        np.repeat(ctx.operators["aware"].in_region, refinement, axis=0), refinement, axis=1
    )
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    cost, capped = marching_cost(speed, in_region)
    T = march(cost, in_region, h, start, order=cfg.geodesic.fmm_order)
    iy, ix = (int(i) for i in cell_index(goal, h, in_region.shape))
    xy, status = trace_geodesic(
        T, start, goal, ctx.step_m / refinement, ctx.goal_tolerance_m, ctx.max_length_m
    )
    return GeodesicPath(xy, status, metric, float(T.value[iy, ix]), T.value, capped)
