"""Extra method ``geodesic``: the path that minimises Upsilon on the aware planner's map.

The fast-marching minimiser of ``integral ds / eta`` (or ``/ gamma``) of
:mod:`hpfcan.planning.geodesic`, scored on the aware planner's map (reference antenna, or ZF
when ``plan_on: snr_zf``).
"""

from __future__ import annotations

import numpy as np

from hpfcan.pipeline.context import PlanningContext
from hpfcan.pipeline.methods import (
    MethodResult,
    PlannerResult,
    method_result,
    register_extra_method,
)
from hpfcan.planning.geodesic import GeodesicPath, geodesic_path

__all__ = ["solve_geodesic"]


def solve_geodesic(
    ctx: PlanningContext, planners: dict[str, PlannerResult], start_m, goal_m
) -> tuple[MethodResult, GeodesicPath]:
    """March the eikonal equation between start and goal and score the optimal path."""
    path = geodesic_path(ctx, np.asarray(start_m, dtype=float), np.asarray(goal_m, dtype=float))
    kind = "zf" if ctx.cfg.planner.plan_on == "snr_zf" else "reference"
    result = method_result(
        ctx, "geodesic", "geodesic", kind, path.status, path.xy_m, float("nan"), float("nan")
    )
    return result, path


register_extra_method("geodesic", "geodesic", solve_geodesic)
