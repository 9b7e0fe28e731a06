"""The methods a pair is scored by, their results, and the registry of extra methods.

A method is a planner, whose path is followed, and the SNR evaluated along that path:

=========  =======  ============================================
method     path     SNR along it
=========  =======  ============================================
blind      blind    reference antenna (no beamforming)
blind_zf   blind    ZF beamforming (eq. 20)
aware      aware    reference antenna
aware_zf   aware    ZF beamforming
=========  =======  ============================================

A path that did not reach the goal (any status but :data:`REACHED`) is a failure, not a
result: its method row keeps the status, its metrics are NaN and it has no SNR samples, so it
is never drawn or pooled with the paths that arrived (:func:`method_result`).

Extra methods (opt-in per call, e.g. ``aware_robot`` and ``geodesic`` of :mod:`hpfcan.methods`)
plug in with :func:`register_extra_method`; :func:`~hpfcan.pipeline.pair.solve_pair` calls
the ones it is asked for and never names them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hpfcan.pipeline.grid_error import NO_ESTIMATE, GridError
from hpfcan.pipeline.metrics import METRIC_COLUMNS, path_metrics
from hpfcan.planning.potential import PotentialField
from hpfcan.planning.routes import Branch
from hpfcan.planning.start_circle import StartCircle
from hpfcan.planning.trajectory import Trajectory, resample_by_arc_length

if TYPE_CHECKING:
    from hpfcan.pipeline.context import PlanningContext
    from hpfcan.scenario.config import ScenarioConfig

__all__ = [
    "METHODS",
    "PLANNERS",
    "REACHED",
    "EXTRA_METHODS",
    "ExtraMethod",
    "MethodResult",
    "PlannerResult",
    "available_extra_methods",
    "evaluate_path",
    "method_result",
    "register_extra_method",
    "resample_path",
    "scenario_extra_methods",
]

#: method -> (planner whose path is followed, SNR kind evaluated along it)
METHODS: dict[str, tuple[str, str]] = {
    "blind": ("blind", "reference"),
    "blind_zf": ("blind", "zf"),
    "aware": ("aware", "reference"),
    "aware_zf": ("aware", "zf"),
}
PLANNERS = ("blind", "aware")
#: The one status of a path that arrived (planners, the robot and the geodesic share it).
REACHED = "reached"


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """One planner's potential, start circle and chosen path for a pair."""

    planner: str
    field: PotentialField
    circle: StartCircle
    trajectory: Trajectory
    candidates: list[Trajectory] = field(default_factory=list)
    #: branches of the near-best points of S, the chosen path's first (more than one: a fork)
    branches: list[Branch] = field(default_factory=list)
    #: Hausdorff distance [m] of the paths from the two ends of the near-best arc of S
    #: (:func:`~hpfcan.planning.start_circle.route_spread`): what rho on S leaves undecided
    route_spread_m: float = float("nan")
    #: those two paths (empty for an arc of one point)
    edge_paths: tuple[Trajectory, ...] = ()
    #: the chosen path's grid error (:mod:`~hpfcan.pipeline.grid_error`; NaN: none, and why)
    grid_error: GridError = NO_ESTIMATE

    @property
    def fork(self) -> bool:
        """True when near-best starts lead along more than one route."""
        return len(self.branches) > 1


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
    #: least distance from the path to a physical obstacle or the room border [m]
    clearance_m: float = float("nan")
    #: branches of its planner's near-best starts (1: no fork; 1 for the single geodesic)
    branches: int = 1
    #: its planner's route spread [m] (:attr:`PlannerResult.route_spread_m`; NaN: none)
    route_spread_m: float = float("nan")
    #: its path's grid error [m] (:attr:`PlannerResult.grid_error`; NaN: none)
    grid_error_m: float = float("nan")


def resample_path(ctx: PlanningContext, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A path resampled every `sample_spacing_m`: (s (K,) [m], xy (K, 2) [m])."""
    return resample_by_arc_length(xy_m, ctx.cfg.planner.sample_spacing_m)


def evaluate_path(
    ctx: PlanningContext, xy_m: np.ndarray, snr_kind: str, resampled=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
    """Resample a path at `sample_spacing_m`; return (s, xy, snr_db, metrics).

    `resampled`, if given, is :func:`resample_path` of `xy_m` already computed (the methods
    that share a planner's path share its samples).
    """
    s_m, xy = resample_path(ctx, xy_m) if resampled is None else resampled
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
    branches: int = 1,
    resampled=None,
    clearance_m: float | None = None,
    route_spread_m: float = float("nan"),
    grid_error_m: float = float("nan"),
) -> MethodResult:
    """Evaluate one method's path (samples, DCZ flags, metrics, clearance of the polyline
    `xy_m`) into a :class:`MethodResult`.

    A path whose `status` is not :data:`REACHED` gets NaN metrics (clearance too) and no
    samples. `resampled` as in :func:`evaluate_path`; `clearance_m`, if given, is
    ``ctx.workspace.clearance_m(xy_m)`` already computed (shared like the samples);
    `route_spread_m` its planner's :attr:`PlannerResult.route_spread_m`, `grid_error_m` the
    grid error of `xy_m` (:attr:`PlannerResult.grid_error`).
    """
    if status == REACHED:
        s_m, xy, snr_db, metrics = evaluate_path(ctx, xy_m, snr_kind, resampled)
        clearance = ctx.workspace.clearance_m(xy_m) if clearance_m is None else clearance_m
    else:
        s_m, xy, snr_db = np.empty(0), np.empty((0, 2)), np.empty(0)
        metrics = dict.fromkeys(METRIC_COLUMNS, float("nan"))
        clearance = float("nan")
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
        clearance_m=clearance,
        branches=branches,
        route_spread_m=route_spread_m,
        grid_error_m=grid_error_m,
    )


#: Signature of an extra method: (context, the pair's planner results, start, goal) ->
#: (its :class:`MethodResult`, its raw result for the solve outputs and figures).
ExtraSolver = Callable[
    ["PlanningContext", dict[str, PlannerResult], np.ndarray, np.ndarray],
    tuple[MethodResult, object],
]


@dataclass(frozen=True)
class ExtraMethod:
    """An opt-in method: its name, the planner whose field or map it uses, how to solve it.

    `enabled_by` (if set) says which scenarios switch the method on (e.g. those with a ``csi``
    section); such a method runs exactly for those scenarios.
    """

    name: str
    planner: str
    solve: ExtraSolver
    available: Callable[[], bool] = field(default=lambda: True)
    enabled_by: Callable[[ScenarioConfig], bool] | None = None


#: Registered extra methods, by name, in registration order.
EXTRA_METHODS: dict[str, ExtraMethod] = {}


def register_extra_method(
    name: str,
    planner: str,
    solve: ExtraSolver,
    available: Callable[[], bool] | None = None,
    enabled_by: Callable[[ScenarioConfig], bool] | None = None,
) -> None:
    """Register an extra method; `available` says whether its optional dependencies exist,
    `enabled_by` which scenarios switch it on (see :class:`ExtraMethod`)."""
    if name in METHODS or name in EXTRA_METHODS:
        raise ValueError(f"method {name!r} is registered twice")
    EXTRA_METHODS[name] = ExtraMethod(name, planner, solve, available or (lambda: True), enabled_by)


def available_extra_methods(cfg: ScenarioConfig | None = None) -> tuple[str, ...]:
    """Registered extra methods whose optional dependencies are installed.

    Methods with an `enabled_by` rule are included only when `cfg` switches them on.
    """
    return tuple(
        name
        for name, method in EXTRA_METHODS.items()
        if method.available()
        and (method.enabled_by is None or (cfg is not None and method.enabled_by(cfg)))
    )


def scenario_extra_methods(cfg: ScenarioConfig) -> tuple[str, ...]:
    """The extra methods the scenario itself switches on (their `enabled_by` holds)."""
    return tuple(
        name
        for name, method in EXTRA_METHODS.items()
        if method.enabled_by is not None and method.enabled_by(cfg)
    )
