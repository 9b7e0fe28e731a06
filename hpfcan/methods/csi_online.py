"""Extra method ``aware_online``: plan on the prediction, measure while driving, re-plan.

The agent starts with the prior measurements and the ``aware_predicted`` field. It follows its
current path, measures the SNR (the planning map's kind, noise ``csi.noise_db``) at every
``csi.measure_every_m`` of arc length it has travelled, and after every ``csi.replan_every_m``
re-fits the predictor to all its measurements (trend, variogram and kriging, as
:func:`~hpfcan.radio.prediction.fit_predictor`), predicts the mean map again, assembles and
factors the aware operator on it (a new map is a new factor) and re-plans from where it is
(:func:`hpfcan.pipeline.plan_path`: rho on S around the current point, then the streamline).
It stops when a path ends within the ``replan_every_m`` it follows (its status is the run's)
or after the planner's longest path (``max_steps``). The whole travelled polyline is scored
on the true channel (reference antenna).

The noise of a pair's online measurements comes from ``SeedSequence(seed, spawn_key=(CSI_STREAM,
1, *w))``, w the eight 32-bit words of the start and goal coordinates (float64): a function of
the scenario seed and the pair only, never of workers or chunks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hpfcan.methods.csi import (
    CSI_STREAM,
    csi_state,
    enabled,
    planning_kind,
    predicted_operator,
)
from hpfcan.pipeline import PlanningContext, method_result, plan_path, register_extra_method
from hpfcan.pipeline.methods import MethodResult
from hpfcan.planning.start_circle import sample_start_circle
from hpfcan.planning.trajectory import Trajectory, point_at_arc_length, trace_from_best_start
from hpfcan.radio.measurement import measure
from hpfcan.radio.prediction import Measurements, fit_predictor

__all__ = ["OnlineRun", "online_seed", "solve_aware_online"]

#: Spawn-key word after CSI_STREAM of the online measurements.
ONLINE_STREAM = 1


@dataclass(frozen=True, eq=False)
class OnlineRun:
    """What ``aware_online`` did for one pair.

    Attributes
    ----------
    xy_m : (T, 2) ndarray
        The travelled path [m].
    status : str
        Status of its last planned path (or ``max_steps``).
    measurements : Measurements
        Prior plus online measurements.
    online_xy_m : (K, 2) ndarray
        Where it measured while driving [m].
    replan_xy_m : (R, 2) ndarray
        Where it re-planned [m].
    predict_s, factor_s, plan_s : float
        Seconds spent re-fitting and re-predicting, assembling and factoring the operators,
        and solving and tracing, summed over the re-plans (the first plan uses the shared
        ``aware_predicted`` operator and costs no factor).
    """

    xy_m: np.ndarray
    status: str
    measurements: Measurements
    online_xy_m: np.ndarray
    replan_xy_m: np.ndarray
    predict_s: float
    factor_s: float
    plan_s: float

    @property
    def replans(self) -> int:
        """Number of re-plans (each a new prediction and a new factor)."""
        return len(self.replan_xy_m)


def online_seed(seed: int, start_m, goal_m) -> np.random.SeedSequence:
    """The seed of a pair's online measurement noise (see the module docstring)."""
    words = np.asarray([*start_m, *goal_m], dtype="<f8").view("<u4")
    return np.random.SeedSequence(seed, spawn_key=(CSI_STREAM, ONLINE_STREAM, *map(int, words)))


def _follow(xy_m: np.ndarray, length_m: float) -> tuple[np.ndarray, bool]:
    """The first `length_m` of arc length of a polyline, and whether that is all of it."""
    seg = np.hypot(*np.diff(xy_m, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= length_m:
        return xy_m, True
    k = int(np.searchsorted(s, length_m, side="right"))
    t = (length_m - s[k - 1]) / seg[k - 1]
    end = xy_m[k - 1] + t * (xy_m[k] - xy_m[k - 1])
    return np.vstack([xy_m[:k], end]), False


def _heading(xy_m: np.ndarray) -> np.ndarray:
    """Unit direction of the last non-degenerate segment of a polyline."""
    steps = np.diff(xy_m, axis=0)
    lengths = np.hypot(*steps.T)
    last = steps[np.flatnonzero(lengths > 0)[-1]]
    return last / np.hypot(*last)


def _replan(ctx: PlanningContext, operator, position, goal, heading: np.ndarray) -> Trajectory:
    """The path from `position`: the streamline from the point of S nearest the heading.

    Every streamline that leaves the source cell ends at the goal, so continuing in the
    direction of travel keeps the motion smooth (the rho maximum of eq. 8 could point back).
    """
    planner = ctx.cfg.planner
    field = operator.solve(np.asarray(position, float), np.asarray(goal, float))
    circle = sample_start_circle(field, position, planner.start_radius_m, planner.start_directions)
    direction = circle.points_m - position
    alignment = np.where(np.isfinite(circle.rho), direction @ heading, -np.inf)
    index = int(np.argmax(alignment)) if np.any(np.isfinite(circle.rho)) else -1
    return trace_from_best_start(
        field,
        position,
        goal,
        circle,
        ctx.step_m,
        ctx.goal_tolerance_m,
        ctx.max_length_m,
        index=index,
    )


def solve_aware_online(
    ctx: PlanningContext, planners, start_m, goal_m
) -> tuple[MethodResult, OnlineRun]:
    """Drive, measure and re-plan from start to goal (see the module docstring)."""
    csi = ctx.cfg.csi
    state = csi_state(ctx)
    operator = state.operator("aware_predicted")
    site = state.site
    kind = planning_kind(ctx)
    rng = np.random.default_rng(online_seed(ctx.cfg.seed, start_m, goal_m))
    measurements = state.prior
    position = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    pieces = [position[None, :]]
    online, replans = [], []
    travelled = 0.0
    next_measure = csi.measure_every_m
    timings = {"predict": 0.0, "factor": 0.0, "plan": 0.0}
    first = plan_path(ctx, operator, "aware_online", position, goal).trajectory
    path = first
    while True:
        if path.status == "start_blocked":
            status = path.status
            break
        piece, finished = _follow(path.xy_m, csi.replan_every_m)
        length = float(np.sum(np.hypot(*np.diff(piece, axis=0).T)))
        arcs = np.arange(next_measure, travelled + length + 1e-12, csi.measure_every_m)
        if len(arcs):
            points = point_at_arc_length(piece, arcs - travelled)
            measurements = measurements.extended(
                points, measure(ctx.channel, points, kind, csi.noise_db, rng).snr_db
            )
            online.append(points)
            next_measure = arcs[-1] + csi.measure_every_m
        pieces.append(piece[1:])
        travelled += length
        position = piece[-1]
        if finished:
            status = path.status
            break
        if travelled >= ctx.max_length_m:
            status = "max_steps"
            break
        if np.array_equal(ctx.workspace.cell_of(position), ctx.workspace.cell_of(goal)):
            status = "reached"  # inside the goal cell: closer than the goal tolerance
            break
        replans.append(position)
        t0 = time.perf_counter()
        mean = fit_predictor(site, measurements).predict_grid(with_std=False).mean_snr_db
        t1 = time.perf_counter()
        operator = predicted_operator(ctx, mean, "aware_online")
        t2 = time.perf_counter()
        path = _replan(ctx, operator, position, goal, _heading(piece))
        timings["predict"] += t1 - t0
        timings["factor"] += t2 - t1
        timings["plan"] += time.perf_counter() - t2
    xy = np.vstack(pieces)
    run = OnlineRun(
        xy,
        status,
        measurements,
        np.vstack(online) if online else np.empty((0, 2)),
        np.array(replans).reshape(-1, 2),
        timings["predict"],
        timings["factor"],
        timings["plan"],
    )
    result = method_result(
        ctx,
        "aware_online",
        "aware_online",
        "reference",
        status,
        xy,
        first.rho_start,
        first.start_angle_deg,
    )
    return result, run


register_extra_method(
    "aware_online", "aware_online", solve_aware_online, enabled_by=enabled("aware_online")
)
