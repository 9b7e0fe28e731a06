"""One start/goal pair through every stage: :func:`solve_pair`.

With a :class:`~hpfcan.pipeline.context.PlanningContext` (the map-level work, done once),
:func:`solve_pair` solves both potentials, samples rho on S, traces the streamlines and scores
every method (:mod:`hpfcan.pipeline.methods`). Each planner also reports its branches
(:mod:`hpfcan.planning.routes`): the routes its near-best points of S lead along; more than one
is a fork, two corridors of nearly equal merit, reported instead of letting the grid choose
silently. Every method reports its clearance, the least distance from its path to a physical
obstacle or the room border. `hpfcan solve` calls it once; the Monte-Carlo
engine calls the same function for every pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpfcan.errors import WorkspaceError
from hpfcan.pipeline.context import PlanningContext
from hpfcan.pipeline.methods import (
    EXTRA_METHODS,
    METHODS,
    PLANNERS,
    MethodResult,
    PlannerResult,
    method_result,
)
from hpfcan.planning.routes import find_branches
from hpfcan.planning.start_circle import sample_start_circle
from hpfcan.planning.trajectory import trace_from_best_start

__all__ = ["PairResult", "plan_path", "solve_pair"]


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
    planner_cfg = ctx.cfg.planner
    potential = operator.solve(start, goal)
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
    return PlannerResult(planner, potential, circle, chosen, candidates, branches)


def solve_pair(
    ctx: PlanningContext, start_m, goal_m, with_candidates: bool = False, extra_methods=()
) -> PairResult:
    """Plan both paths between `start_m` and `goal_m` and evaluate every method.

    With `with_candidates`, also trace the path from every point of S (for figures and the
    rho-versus-Upsilon study); the chosen path is always the rho maximum (eq. 8).
    `extra_methods` adds registered extra methods (:mod:`hpfcan.methods`: ``aware_robot``,
    ``geodesic``).
    """
    ws = ctx.workspace
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    for name, point in (("start", start), ("goal", goal)):
        if ws.region_of(point) != ctx.region_label or not ws.is_free(point):
            raise WorkspaceError(
                f"{name} ({point[0]:g}, {point[1]:g}) is not in the planning region"
            )
    planners = {
        planner: plan_path(ctx, ctx.operators[planner], planner, start, goal, with_candidates)
        for planner in PLANNERS
    }
    methods = {}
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
        )
    unknown = sorted(set(extra_methods) - set(EXTRA_METHODS))
    if unknown:
        raise ValueError(
            f"unknown extra methods {unknown}; registered: {sorted(EXTRA_METHODS)} "
            "(import hpfcan.methods to register the built-in ones)"
        )
    extras: dict[str, object] = {}
    for name in (name for name in EXTRA_METHODS if name in extra_methods):
        methods[name], extras[name] = EXTRA_METHODS[name].solve(ctx, planners, start, goal)
    return PairResult(tuple(start), tuple(goal), planners, methods, extras)
