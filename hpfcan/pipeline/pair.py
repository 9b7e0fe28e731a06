"""Start/goal pairs through every stage: :func:`solve_pairs`, and :func:`solve_pair` for one.

With a :class:`~hpfcan.pipeline.context.PlanningContext` (the map-level work, done once),
:func:`solve_pairs` solves both potentials of a block of pairs (one pass over each factor per
block), then for each pair samples rho on S, traces the streamlines and scores every method
(:mod:`hpfcan.pipeline.methods`). :func:`solve_pair` is its block of one: `hpfcan solve`
calls it; the Monte-Carlo engine calls :func:`solve_pairs` with the pairs of a chunk. Each
planner also reports its branches (:mod:`hpfcan.planning.routes`): the routes its near-best
points of S lead along; more than one is a fork, two corridors of nearly equal merit, reported
instead of letting the grid choose silently. Every method reports its clearance, the least
distance from its path to a physical obstacle or the room border. :func:`plan_path` is one
planner's part of a pair on any operator (the partial-CSI online method replans with it).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from hpfcan.errors import SolverError, WorkspaceError
from hpfcan.pipeline.context import PlanningContext
from hpfcan.pipeline.grid_error import NO_ESTIMATE, grid_error
from hpfcan.pipeline.methods import (
    EXTRA_METHODS,
    METHODS,
    PLANNERS,
    REACHED,
    MethodResult,
    PlannerResult,
    method_result,
    resample_path,
)
from hpfcan.planning.potential import PotentialField
from hpfcan.planning.routes import find_branches
from hpfcan.planning.start_circle import route_spread, sample_start_circle
from hpfcan.planning.trajectory import trace_from_best_start

__all__ = ["PairResult", "STAGES", "plan_path", "solve_pair", "solve_pairs"]

#: Stages timed by :func:`solve_pairs` (its `stage_s`): both potentials (the block solves and
#: each field), rho on S and the streamlines, the methods' SNR samples and metrics, the extra
#: methods.
STAGES = ("solve", "trace", "metrics", "extra_methods")


@dataclass(frozen=True, eq=False)
class PairResult:
    """Everything computed for one start/goal pair."""

    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    planners: dict[str, PlannerResult]
    methods: dict[str, MethodResult]
    #: raw result of each extra method (RobotRun for aware_robot, GeodesicPath for geodesic)
    extras: dict[str, object] = field(default_factory=dict)


def plan_path(
    ctx: PlanningContext, operator, planner: str, start_m, goal_m, with_candidates: bool = False
) -> PlannerResult:
    """One planner's potential between `start_m` and `goal_m` on `operator` (a factored
    :class:`~hpfcan.planning.potential.PotentialOperator`), rho on S, the path from its maximum
    (and, with `with_candidates`, from every point of S) and the routes of its near-best starts."""
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    return _plan_on_field(ctx, planner, operator.solve(start, goal), start, goal, with_candidates)


def _plan_on_field(
    ctx: PlanningContext,
    planner: str,
    potential: PotentialField,
    start: np.ndarray,
    goal: np.ndarray,
    with_candidates: bool,
    on_map: bool = False,
) -> PlannerResult:
    """Everything of :func:`plan_path` after the potential: rho on S, paths, branches, the
    route spread of the near-best arc; with `on_map` (the potential is the context's own
    planner's) and the context's grid error on, the chosen path's grid error."""
    planner_cfg = ctx.cfg.planner
    circle = sample_start_circle(
        potential, start, planner_cfg.start_radius_m, planner_cfg.start_directions
    )
    trace = {
        "field": potential,
        "start_m": start,
        "goal_m": goal,
        "circle": circle,
        "step_m": ctx.step_m,
        "goal_tolerance_m": ctx.goal_tolerance_m,
        "max_length_m": ctx.max_length_m,
    }
    chosen = trace_from_best_start(**trace)
    candidates = (
        [trace_from_best_start(**trace, index=k) for k in range(len(circle.rho))]
        if with_candidates
        else []
    )
    branches = find_branches(
        **trace, anchors=ctx.anchors, chosen=chosen, candidates=candidates or None
    )
    spread, edges = route_spread(
        potential, goal, circle, ctx.step_m, ctx.goal_tolerance_m, ctx.max_length_m
    )
    error = NO_ESTIMATE
    if on_map and ctx.grid_error:
        error = grid_error(
            ctx.coarse,
            planner,
            start,
            goal,
            chosen,
            planner_cfg.start_radius_m,
            planner_cfg.start_directions,
            ctx.max_length_m,
        )
    return PlannerResult(
        planner, potential, circle, chosen, candidates, branches, spread, edges, error
    )


def solve_pair(
    ctx: PlanningContext, start_m, goal_m, with_candidates: bool = False, extra_methods=()
) -> PairResult:
    """Plan both paths between `start_m` and `goal_m` and evaluate every method.

    The block of one of :func:`solve_pairs`; raises the pair's
    :class:`~hpfcan.errors.SolverError` if its potential cannot be solved.
    """
    (result,) = solve_pairs(ctx, [(start_m, goal_m)], with_candidates, extra_methods)
    if isinstance(result, SolverError):
        raise result
    return result


def solve_pairs(
    ctx: PlanningContext,
    pairs,
    with_candidates: bool = False,
    extra_methods=(),
    block_size: int | None = None,
    stage_s: dict[str, float] | None = None,
) -> Iterator[PairResult | SolverError]:
    """Plan and evaluate every (start_m, goal_m) of `pairs`, in order, potentials in blocks.

    Each planner's operator solves the potentials of `block_size` pairs per pass over its
    factor (:meth:`~hpfcan.planning.potential.PotentialOperator.solve_pairs`, default block
    :func:`~hpfcan.planning.potential.block_size_for`); every pair then goes through the
    per-pair stages (rho on S, streamlines, methods). Results are the same whatever the
    block. A pair whose potential or an extra method raises a
    :class:`~hpfcan.errors.SolverError` yields that error instead of a result.

    With `with_candidates`, also trace the path from every point of S (for figures and the
    rho-versus-Upsilon study); the chosen path is always the rho maximum (eq. 8).
    `extra_methods` adds registered extra methods (:mod:`hpfcan.methods`: ``aware_robot``,
    ``geodesic``). `stage_s`, if given, accumulates the seconds spent in each stage
    (:data:`STAGES`).
    """
    unknown = sorted(set(extra_methods) - set(EXTRA_METHODS))
    if unknown:
        raise ValueError(
            f"unknown extra methods {unknown}; registered: {sorted(EXTRA_METHODS)} "
            "(import hpfcan.methods to register the built-in ones)"
        )
    clock = _StageClock(stage_s)
    points = [_checked_pair(ctx, start_m, goal_m) for start_m, goal_m in pairs]
    fields = [ctx.operators[planner].solve_pairs(points, block_size) for planner in PLANNERS]
    for start, goal in points:
        with clock("solve"):
            potentials = [next(planner_fields) for planner_fields in fields]
        errors = [p for p in potentials if isinstance(p, SolverError)]
        if errors:
            yield errors[0]
            continue
        try:
            yield _evaluate_pair(
                ctx,
                start,
                goal,
                dict(zip(PLANNERS, potentials, strict=True)),
                with_candidates,
                extra_methods,
                clock,
            )
        except SolverError as err:
            yield err


def _checked_pair(ctx: PlanningContext, start_m, goal_m):
    """(start, goal) of a pair as arrays [m], both points checked to be in the region."""
    ws = ctx.workspace
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    for name, point in (("start", start), ("goal", goal)):
        if ws.region_of(point) != ctx.region_label or not ws.is_free(point):
            raise WorkspaceError(
                f"{name} ({point[0]:g}, {point[1]:g}) is not in the planning region"
            )
    return start, goal


def _evaluate_pair(
    ctx: PlanningContext,
    start: np.ndarray,
    goal: np.ndarray,
    potentials: dict[str, PotentialField],
    with_candidates: bool,
    extra_methods,
    clock: _StageClock,
) -> PairResult:
    """Every stage after the potentials: rho on S, streamlines, methods, extra methods."""
    with clock("trace"):
        planners = {
            planner: _plan_on_field(
                ctx, planner, potential, start, goal, with_candidates, on_map=True
            )
            for planner, potential in potentials.items()
        }
    methods = {}
    with clock("metrics"):
        reached = [name for name, r in planners.items() if r.trajectory.status == REACHED]
        # a planner's path is resampled and its clearance found once for both its SNR kinds
        samples = {name: resample_path(ctx, planners[name].trajectory.xy_m) for name in reached}
        clearances = {
            name: ctx.workspace.clearance_m(planners[name].trajectory.xy_m) for name in reached
        }
        for method in ctx.methods():
            planner, snr_kind = METHODS[method]
            path = planners[planner].trajectory
            methods[method] = method_result(
                ctx,
                method,
                planner,
                snr_kind,
                path.status,
                path.xy_m,
                path.rho_start,
                path.start_angle_deg,
                len(planners[planner].branches),
                resampled=samples.get(planner),
                clearance_m=clearances.get(planner),
                route_spread_m=planners[planner].route_spread_m,
                grid_error_m=planners[planner].grid_error.distance_m,
            )
    extras: dict[str, object] = {}
    with clock("extra_methods"):
        for name in (name for name in EXTRA_METHODS if name in extra_methods):
            methods[name], extras[name] = EXTRA_METHODS[name].solve(ctx, planners, start, goal)
    return PairResult(tuple(start), tuple(goal), planners, methods, extras)


class _StageClock:
    """Adds the wall seconds of each ``with clock(stage):`` block to ``seconds[stage]``."""

    def __init__(self, seconds: dict[str, float] | None):
        self._seconds = seconds
        self._stage = ""
        self._t0 = 0.0

    def __call__(self, stage: str) -> _StageClock:
        self._stage = stage
        return self

    def __enter__(self) -> None:
        self._t0 = time.perf_counter()

    def __exit__(self, *exc) -> None:
        if self._seconds is not None:
            elapsed = time.perf_counter() - self._t0
            self._seconds[self._stage] = self._seconds.get(self._stage, 0.0) + elapsed
