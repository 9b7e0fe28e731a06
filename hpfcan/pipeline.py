"""The stages wired together: map-level context once, then one call per start/goal pair.

:func:`build_context` does everything that depends on the map only (workspace, channel map,
the factored aware and blind operators). :func:`solve_pair` answers one start/goal pair with
it: potentials, rho on S, streamlines, SNR samples and metrics for every method. `hpfcan
solve` calls it once; the Monte-Carlo engine calls the same function for every pair.

Methods (a planner, whose path is followed, and the SNR evaluated along that path):

=========  =======  ============================================
method     path     SNR along it
=========  =======  ============================================
blind      blind    reference antenna (no beamforming)
blind_zf   blind    ZF beamforming (eq. 20)
aware      aware    reference antenna
aware_zf   aware    ZF beamforming
=========  =======  ============================================

Opt-in extra methods (``solve_pair(..., extra_methods=...)``, see :mod:`hpfcan.extra_methods`):
``aware_robot`` (the differential-drive robot's realised path on the aware field) and
``geodesic`` (the optimal-Upsilon path from a fast-marching solve).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpfcan.channel import ChannelMap, compute_channel_map
from hpfcan.config import ScenarioConfig
from hpfcan.errors import WorkspaceError
from hpfcan.metrics import path_metrics
from hpfcan.potential import PotentialField, PotentialOperator, aware_conductivity, build_operator
from hpfcan.trajectory import (
    StartCircle,
    Trajectory,
    resample_by_arc_length,
    sample_start_circle,
    trace_from_best_start,
)
from hpfcan.workspace import Workspace, build_workspace, check_agent

__all__ = [
    "METHODS",
    "PLANNERS",
    "PlanningContext",
    "MethodResult",
    "PlannerResult",
    "PairResult",
    "build_context",
    "evaluate_path",
    "method_result",
    "solve_pair",
]

#: method -> (planner whose path is followed, SNR kind evaluated along it)
METHODS: dict[str, tuple[str, str]] = {
    "blind": ("blind", "reference"),
    "blind_zf": ("blind", "zf"),
    "aware": ("aware", "reference"),
    "aware_zf": ("aware", "zf"),
}
PLANNERS = ("blind", "aware")


@dataclass(frozen=True, eq=False)
class PlanningContext:
    """Everything that depends on the map only, shared by every start/goal pair."""

    cfg: ScenarioConfig
    workspace: Workspace
    channel: ChannelMap
    operators: dict[str, PotentialOperator]
    region_label: int

    @property
    def step_m(self) -> float:
        """Streamline step [m]."""
        return self.cfg.planner.step_m or self.workspace.resolution_m / 4

    @property
    def goal_tolerance_m(self) -> float:
        """Distance to the goal at which a trace counts as arrived [m]."""
        return self.cfg.planner.goal_tolerance_m or 1.5 * self.workspace.resolution_m

    @property
    def max_length_m(self) -> float:
        """Longest trace before it stops as ``max_steps`` [m]."""
        width, height = self.workspace.size_m
        return self.cfg.planner.max_path_factor * (width + height)

    def methods(self) -> list[str]:
        """Methods this map supports (no ZF rows without a per-antenna channel)."""
        return [m for m, (_, kind) in METHODS.items() if kind != "zf" or self.channel.has_zf]


def build_context(
    cfg: ScenarioConfig,
    channel: ChannelMap | None = None,
    region_label: int | None = None,
) -> PlanningContext:
    """Build the workspace, channel map and both factored operators.

    `region_label` selects the free region to plan in; by default the region that holds the
    scenario's start (which must also hold its goal).
    """
    ws = build_workspace(cfg.workspace)
    if region_label is None:
        check_agent(ws, cfg)
        region_label = int(ws.region_of(np.asarray(cfg.agent.start_m)))
    channel = compute_channel_map(cfg, ws) if channel is None else channel
    in_region = ws.region == region_label
    plan_kind = "zf" if cfg.planner.plan_on == "snr_zf" else "reference"
    snr_for_planning = channel.planning_snr_db(plan_kind)
    operators = {
        "aware": build_operator(
            aware_conductivity(snr_for_planning, cfg.planner.gamma_floor_db),
            in_region,
            ws.resolution_m,
            "aware",
        ),
        "blind": build_operator(np.ones(ws.shape), in_region, ws.resolution_m, "blind"),
    }
    return PlanningContext(cfg, ws, channel, operators, region_label)


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """One planner's potential, start circle and chosen path for a pair."""

    planner: str
    field: PotentialField
    circle: StartCircle
    trajectory: Trajectory
    candidates: list[Trajectory] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class MethodResult:
    """SNR samples and metrics of one method along its planner's path."""

    method: str
    planner: str
    snr_kind: str
    status: str
    s_m: np.ndarray
    xy_m: np.ndarray
    snr_db: np.ndarray
    in_dcz: np.ndarray
    metrics: dict[str, float]
    rho_start: float
    start_angle_deg: float


@dataclass(frozen=True, eq=False)
class PairResult:
    """Everything computed for one start/goal pair."""

    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    planners: dict[str, PlannerResult]
    methods: dict[str, MethodResult]
    #: raw result of each extra method (RobotRun for aware_robot, GeodesicPath for geodesic)
    extras: dict[str, object] = field(default_factory=dict)


def evaluate_path(
    ctx: PlanningContext, xy_m: np.ndarray, snr_kind: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
    """Resample a path at `sample_spacing_m`; return (s, xy, snr_db, metrics)."""
    s_m, xy = resample_by_arc_length(xy_m, ctx.cfg.planner.sample_spacing_m)
    snr_db = ctx.channel.sample_snr_db(xy, snr_kind)
    return s_m, xy, snr_db, path_metrics(s_m, snr_db, ctx.cfg.planner.dcz_threshold_db)


def method_result(
    ctx: PlanningContext,
    method: str,
    planner: str,
    snr_kind: str,
    status: str,
    xy_m: np.ndarray,
    rho_start: float,
    start_angle_deg: float,
) -> MethodResult:
    """Evaluate one method's path (samples, DCZ flags, metrics) into a :class:`MethodResult`."""
    s_m, xy, snr_db, metrics = evaluate_path(ctx, xy_m, snr_kind)
    return MethodResult(
        method=method,
        planner=planner,
        snr_kind=snr_kind,
        status=status,
        s_m=s_m,
        xy_m=xy,
        snr_db=snr_db,
        in_dcz=snr_db <= ctx.cfg.planner.dcz_threshold_db,
        metrics=metrics,
        rho_start=rho_start,
        start_angle_deg=start_angle_deg,
    )


def solve_pair(
    ctx: PlanningContext, start_m, goal_m, with_candidates: bool = False, extra_methods=()
) -> PairResult:
    """Plan both paths between `start_m` and `goal_m` and evaluate every method.

    With `with_candidates`, also trace the path from every point of S (for figures and the
    rho-versus-Upsilon study); the chosen path is always the rho maximum (eq. 8).
    `extra_methods` adds methods of :mod:`hpfcan.extra_methods` (``aware_robot``, ``geodesic``).
    """
    ws = ctx.workspace
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    for name, point in (("start", start), ("goal", goal)):
        if ws.region_of(point) != ctx.region_label or not ws.is_free(point):
            raise WorkspaceError(
                f"{name} ({point[0]:g}, {point[1]:g}) is not in the planning region"
            )
    start_cell = tuple(int(i) for i in ws.cell_of(start))
    goal_cell = tuple(int(i) for i in ws.cell_of(goal))
    planner_cfg = ctx.cfg.planner
    planners: dict[str, PlannerResult] = {}
    for planner in PLANNERS:
        potential = ctx.operators[planner].solve(start_cell, goal_cell)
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
        planners[planner] = PlannerResult(planner, potential, circle, chosen, candidates)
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
        )
    extras: dict[str, object] = {}
    if extra_methods:
        from hpfcan.extra_methods import solve_extra_methods  # imports this module

        extra, extras = solve_extra_methods(ctx, planners, start, goal, extra_methods)
        methods.update(extra)
    return PairResult(tuple(start), tuple(goal), planners, methods, extras)
