"""Extra method ``aware_online``: plan on the prediction, measure while driving, re-plan.

The agent starts with the prior measurements and the ``aware_predicted`` field. It follows its
current path, measures the SNR (the planning map's kind, noise ``csi.noise_db``) at every
``csi.measure_every_m`` of arc length it has travelled, and after every ``csi.replan_every_m``
re-fits the predictor to all its measurements (trend, variogram and kriging, as
:func:`~hpfcan.radio.prediction.fit_predictor`), predicts the mean map again, assembles the
aware operator on it and re-plans from where it is (rho on S around the current point, then
the streamline). When the new map is close to the last factored one (at first the shared
``aware_predicted`` map; condition bound at most
:data:`~hpfcan.planning.preconditioned.MAX_KAPPA`) its operator is not factored: the
potential is solved by conjugate gradients preconditioned by that factor
(:mod:`hpfcan.planning.preconditioned`, 10 to 20 iterations) and passes the same
a-posteriori accuracy check as a factored solve (its ``max(A^-1 d)`` as an upper bound, a
third of the iterations). Otherwise (or when the iteration does not converge) the new map is
factored, on the fill-reducing ordering and grounded node of the last factor
(:func:`~hpfcan.planning.preconditioned.factor_like`), and preconditions the following
re-plans. Either way the field is the same to the solver's accuracy; only the cost differs
(tests/test_online_cost.py checks the paths against a reference that factors every re-plan).
It stops when a path ends within the ``replan_every_m`` it follows (its status is the run's)
or after the planner's longest path (``max_steps``). The whole travelled polyline is scored
on the true channel (reference antenna).

The noise of a pair's online measurements comes from ``SeedSequence(seed, spawn_key=(CSI_STREAM,
1, *w))``, w the eight 32-bit words of the start and goal coordinates (float64): a function of
the scenario seed and the pair only, never of workers or chunks.
"""

from __future__ import annotations

import contextlib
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
from hpfcan.planning.preconditioned import (
    MAX_KAPPA,
    NotConvergedError,
    condition_bound,
    factor_like,
    solve_on_factor,
)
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
    predict_s, solve_s, plan_s : float
        CPU seconds (``time.process_time``) summed over the re-plans: re-fitting and
        re-predicting the mean map; assembling the operator and solving the potential on it
        (conjugate gradients and their accuracy check, or a new factor); rho on S and the
        streamline. The first plan uses the shared ``aware_predicted`` operator and is not
        counted.
    cg_iterations : int
        Conjugate-gradient iterations summed over the re-plans' solves (the pair's potential
        and the accuracy check's ``A^-1 d``).
    factors : int
        Re-plans whose map was factored (too far from the last factored map, or the iteration
        did not converge).
    """

    xy_m: np.ndarray
    status: str
    measurements: Measurements
    online_xy_m: np.ndarray
    replan_xy_m: np.ndarray
    predict_s: float
    solve_s: float
    plan_s: float
    cg_iterations: int
    factors: int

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


def _replan(ctx: PlanningContext, field, position, goal, heading: np.ndarray) -> Trajectory:
    """The path from `position` on the potential `field`: the streamline from the point of S
    nearest the heading.

    Every streamline that leaves the source cell ends at the goal, so continuing in the
    direction of travel keeps the motion smooth (the rho maximum of eq. 8 could point back).
    """
    planner = ctx.cfg.planner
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
    ctx: PlanningContext, planners, start_m, goal_m, max_kappa: float = MAX_KAPPA
) -> tuple[MethodResult, OnlineRun]:
    """Drive, measure and re-plan from start to goal (see the module docstring).

    `max_kappa` is the largest condition bound solved by iteration (0: factor every re-plan's
    map, the reference the study compares the iteration with).
    """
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
    timings = {"predict": 0.0, "solve": 0.0, "plan": 0.0}
    factored, factors, iterations = operator, 0, 0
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
        t0 = time.process_time()
        mean = fit_predictor(site, measurements).predict_grid(with_std=False).mean_snr_db
        t1 = time.process_time()
        operator = predicted_operator(ctx, mean, "aware_online", factor=False)
        field = None
        if condition_bound(operator, factored) <= max_kappa:
            iterative = solve_on_factor(operator, factored)
            with contextlib.suppress(NotConvergedError):
                field = iterative.solve(position, goal)
            iterations += sum(iterative.factor.iterations)
        if field is None:
            factored, factors = factor_like(operator, factored), factors + 1
            field = factored.solve(position, goal)
        t2 = time.process_time()
        path = _replan(ctx, field, position, goal, _heading(piece))
        timings["predict"] += t1 - t0
        timings["solve"] += t2 - t1
        timings["plan"] += time.process_time() - t2
    xy = np.vstack(pieces)
    run = OnlineRun(
        xy,
        status,
        measurements,
        np.vstack(online) if online else np.empty((0, 2)),
        np.array(replans).reshape(-1, 2),
        timings["predict"],
        timings["solve"],
        timings["plan"],
        iterations,
        factors,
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
