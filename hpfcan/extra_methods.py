"""Methods beyond the four HPF rows of :mod:`hpfcan.pipeline`, each opt-in per call.

=============  =========================================  =====================================
method         path                                       SNR along it
=============  =========================================  =====================================
aware_robot    the robot of :mod:`hpfcan.robot` driven    reference antenna
               by the aware field (realised trajectory)
geodesic       the minimiser of ``integral ds / eta`` (or  the aware planner's map (reference,
               ``/ gamma``) of :mod:`hpfcan.geodesic`     or ZF when ``plan_on: snr_zf``)
=============  =========================================  =====================================

:func:`~hpfcan.pipeline.solve_pair` calls :func:`solve_extra_methods` with the names it was
asked for (``extra_methods=``): `hpfcan solve` asks for all of them, the Monte-Carlo engine
chooses. Each returns a :class:`~hpfcan.pipeline.MethodResult` (its path evaluated exactly as
the other methods') and the raw result (:class:`~hpfcan.robot.RobotRun`,
:class:`~hpfcan.geodesic.GeodesicPath`) that the solve outputs and figures use.
"""

from __future__ import annotations

import numpy as np

from hpfcan.geodesic import fmm_available, geodesic_path
from hpfcan.pipeline import MethodResult, PlannerResult, PlanningContext, method_result
from hpfcan.robot import run_robot_on_planner

__all__ = ["EXTRA_METHODS", "available_extra_methods", "solve_extra_methods"]

#: extra method -> planner whose field or map it uses
EXTRA_METHODS: dict[str, str] = {"aware_robot": "aware", "geodesic": "geodesic"}


def available_extra_methods() -> tuple[str, ...]:
    """Extra methods whose optional dependencies are installed (geodesic needs scikit-fmm)."""
    return tuple(m for m in EXTRA_METHODS if m != "geodesic" or fmm_available())


def solve_extra_methods(
    ctx: PlanningContext,
    planners: dict[str, PlannerResult],
    start_m,
    goal_m,
    methods,
) -> tuple[dict[str, MethodResult], dict[str, object]]:
    """Evaluate the extra `methods` for one pair; return (method results, raw results).

    `planners` are the pair's :class:`~hpfcan.pipeline.PlannerResult` (the robot follows the
    aware field and launches towards its chosen point of S).
    """
    unknown = sorted(set(methods) - set(EXTRA_METHODS))
    if unknown:
        raise ValueError(f"unknown extra methods {unknown}; choose from {sorted(EXTRA_METHODS)}")
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    results: dict[str, MethodResult] = {}
    raw: dict[str, object] = {}
    if "aware_robot" in methods:
        aware = planners["aware"]
        run = run_robot_on_planner(ctx, aware, start, goal)
        raw["aware_robot"] = run
        results["aware_robot"] = method_result(
            ctx,
            "aware_robot",
            "aware",
            "reference",
            run.status,
            run.xy_m,
            aware.trajectory.rho_start,
            aware.trajectory.start_angle_deg,
        )
    if "geodesic" in methods:
        path = geodesic_path(ctx, start, goal)
        raw["geodesic"] = path
        kind = "zf" if ctx.cfg.planner.plan_on == "snr_zf" else "reference"
        results["geodesic"] = method_result(
            ctx, "geodesic", "geodesic", kind, path.status, path.xy_m, float("nan"), float("nan")
        )
    return results, raw
