"""Extra method ``aware_robot``: the differential-drive robot driven by the aware field.

The robot of :mod:`hpfcan.robot` launches towards the aware planner's chosen point of S and
follows ``-grad phi``; its realised trajectory is scored like every other path (reference
antenna). The raw :class:`~hpfcan.robot.simulate.RobotRun` feeds ``robot.parquet`` and Fig. 8.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hpfcan.pipeline.context import PlanningContext
from hpfcan.pipeline.methods import (
    MethodResult,
    PlannerResult,
    method_result,
    register_extra_method,
)
from hpfcan.robot.simulate import ROBOT_COLUMNS, RobotRun, control_period_s, simulate_robot

__all__ = ["run_robot_on_planner", "solve_aware_robot"]


def run_robot_on_planner(
    ctx: PlanningContext, planner_result: PlannerResult, start_m, goal_m
) -> RobotRun:
    """The robot of the scenario's ``robot`` section on one planner's field of a pair.

    It launches towards the planner's chosen point of S (the rho maximum, eq. 8). The field
    is solved in the configuration space of obstacles grown by ``planner.inflation_m``, so the
    robot's centre keeps only ``radius_m - inflation_m`` (at least 0) from its blocked cells;
    its reported clearance is measured to the physical obstacles.
    """
    cfg = ctx.cfg.robot
    path = planner_result.trajectory
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    if path.status == "start_blocked":
        state = np.zeros((1, len(ROBOT_COLUMNS)))
        state[0, 1:3] = start
        return RobotRun(
            state,
            "start_blocked",
            control_period_s(cfg, ctx.workspace.resolution_m),
            cfg.radius_m,
            0.0,
            float(np.hypot(*(start - goal))),
        )
    tolerance = cfg.goal_tolerance_m or ctx.goal_tolerance_m
    max_time = cfg.max_time_s or ctx.max_length_m / cfg.max_speed_m_s
    ws = ctx.workspace
    run = simulate_robot(
        planner_result.field,
        start,
        goal,
        math.radians(path.start_angle_deg),
        cfg,
        goal_tolerance_m=tolerance,
        max_time_s=max_time,
        launch_radius_m=ctx.cfg.planner.start_radius_m,
        body_margin_m=max(cfg.radius_m - ws.inflation_m, 0.0),
    )
    # the field's region is the configuration space: report the physical clearance instead
    return replace(run, min_clearance_m=ws.clearance_m(run.xy_m))


def solve_aware_robot(
    ctx: PlanningContext, planners: dict[str, PlannerResult], start_m, goal_m
) -> tuple[MethodResult, RobotRun]:
    """Drive the robot on the pair's aware field and score its realised path."""
    aware = planners["aware"]
    run = run_robot_on_planner(ctx, aware, start_m, goal_m)
    result = method_result(
        ctx,
        "aware_robot",
        "aware",
        "reference",
        run.status,
        run.xy_m,
        aware.trajectory.rho_start,
        aware.trajectory.start_angle_deg,
        len(aware.branches),
        route_spread_m=aware.route_spread_m,
    )
    return result, run


register_extra_method("aware_robot", "aware", solve_aware_robot)
