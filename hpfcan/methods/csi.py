"""Partial channel knowledge: the prior measurements, the predicted map, and the methods
``aware_predicted`` and ``aware_cautious`` (``aware_online``: :mod:`hpfcan.methods.csi_online`).

With a ``csi`` section the planner no longer sees the channel map. It knows what
:class:`~hpfcan.radio.prediction.SiteKnowledge` allows (BS position, room, obstacle shapes)
and `csi.measurements` noisy SNR samples of the planning map's kind (reference antenna, or ZF
with ``plan_on: snr_zf``), placed by `csi.layout`:

- ``random``: distinct cells of the planning region, uniform without replacement, measured at
  their centres;
- ``grid``: the centres of the cells under a square lattice ``((i + 1/2) s, (j + 1/2) s)``
  over the room whose spacing s puts the number of its points on region cells closest to
  `csi.measurements` (so the count is approximate);
- ``along_path``: `csi.measurements` points equally spaced in arc length (ends included) along
  the blind path from ``agent.start_m`` to ``agent.goal_m``.

Every draw (cells, noise) comes from ``SeedSequence(seed, spawn_key=(CSI_STREAM, 0))``. From
them :func:`~hpfcan.radio.prediction.fit_predictor` predicts the map; ``aware_predicted`` plans
on the predicted mean, ``aware_cautious`` on ``mean - caution x std`` [dB], each through the
aware planner's conductivity and code (:func:`hpfcan.pipeline.plan_path`), and both are scored
on the true channel (reference antenna). The prediction and its factored operators depend on
the map only: :func:`csi_state` builds them once per planning context and keeps them.
"""

from __future__ import annotations

import math
import threading
import time
import weakref
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hpfcan.errors import ConfigError
from hpfcan.pipeline import PlanningContext, method_result, plan_path, register_extra_method
from hpfcan.pipeline.methods import MethodResult, PlannerResult
from hpfcan.planning.potential import PotentialOperator, aware_conductivity, build_operator
from hpfcan.planning.trajectory import resample_by_arc_length
from hpfcan.radio.measurement import measure, measure_cells
from hpfcan.radio.prediction import (
    ChannelPrediction,
    ChannelPredictor,
    Measurements,
    SiteKnowledge,
    fit_predictor,
)

__all__ = [
    "CSI_STREAM",
    "CsiState",
    "csi_state",
    "layout_measurements",
    "planning_kind",
    "prediction_quality",
    "solve_aware_cautious",
    "solve_aware_predicted",
]

#: Spawn-key prefix of every partial-CSI draw: (CSI_STREAM, 0) the prior measurements,
#: (CSI_STREAM, 1, ...) the online measurements of a pair (:mod:`hpfcan.methods.csi_online`).
CSI_STREAM = 3


def planning_kind(ctx: PlanningContext) -> str:
    """SNR kind the aware planner plans on and the robot measures: reference or zf."""
    return "zf" if ctx.cfg.planner.plan_on == "snr_zf" else "reference"


def _grid_cells(in_region: np.ndarray, resolution_m: float, count: int):
    """Cells under the square lattice whose in-region count is closest to `count`."""
    ny, nx = in_region.shape
    width, height = nx * resolution_m, ny * resolution_m

    def cells(spacing: float):
        xs = np.arange(0.5 * spacing, width, spacing)
        ys = np.arange(0.5 * spacing, height, spacing)
        xx, yy = np.meshgrid(xs, ys)
        ix = np.minimum(np.floor(xx.ravel() / resolution_m).astype(int), nx - 1)
        iy = np.minimum(np.floor(yy.ravel() / resolution_m).astype(int), ny - 1)
        keep = in_region[iy, ix]
        return iy[keep], ix[keep]

    area = in_region.sum() * resolution_m**2
    guess = math.sqrt(area / count)
    candidates = np.geomspace(guess / 2, guess * 2, 241)
    counts = np.array([len(cells(s)[0]) for s in candidates])
    return cells(float(candidates[np.argmin(np.abs(counts - count))]))


def layout_measurements(ctx: PlanningContext) -> Measurements:
    """The prior measurements of the scenario's ``csi`` section (see the module docstring)."""
    csi = ctx.cfg.csi
    ws = ctx.workspace
    in_region = ws.region == ctx.region_label
    rng = np.random.default_rng(np.random.SeedSequence(ctx.cfg.seed, spawn_key=(CSI_STREAM, 0)))
    kind = planning_kind(ctx)
    if csi.layout == "random":
        free = np.flatnonzero(in_region.ravel())
        if csi.measurements > free.size:
            raise ConfigError(
                f"csi.measurements: {csi.measurements} is more than the {free.size} cells of "
                "the planning region; lower it"
            )
        cells = np.sort(rng.choice(free, csi.measurements, replace=False))
        iy, ix = np.divmod(cells, ws.shape[1])
        return measure_cells(ctx.channel, (iy, ix), kind, csi.noise_db, rng)
    if csi.layout == "grid":
        iy, ix = _grid_cells(in_region, ws.resolution_m, csi.measurements)
        return measure_cells(ctx.channel, (iy, ix), kind, csi.noise_db, rng)
    blind = plan_path(
        ctx, ctx.operators["blind"], "blind", ctx.cfg.agent.start_m, ctx.cfg.agent.goal_m
    )
    s_m, xy = resample_by_arc_length(blind.trajectory.xy_m, ws.resolution_m / 8)
    points = np.column_stack(
        [np.interp(np.linspace(0, s_m[-1], csi.measurements), s_m, xy[:, axis]) for axis in (0, 1)]
    )
    return measure(ctx.channel, points, kind, csi.noise_db, rng)


def prediction_quality(ctx: PlanningContext, prediction: ChannelPrediction) -> dict[str, float]:
    """RMSE of the mean and coverage of mean +- 1.96 std, over the region's cells.

    ``rmse_db``: against the true SNR map of the planning kind; ``rmse_plan_db``: against the
    map the full-CSI aware planner plans on (its local mean with ``plan_map: local_mean``);
    ``coverage_95``: share of the unmeasured region cells whose true SNR lies inside
    mean +- 1.96 std (95 % for a calibrated std).
    """
    kind = planning_kind(ctx)
    in_region = ctx.workspace.region == ctx.region_label
    truth = ctx.channel.snr_field_db(kind)
    plan = ctx.channel.planning_snr_db(kind)
    error = (prediction.mean_snr_db - truth)[in_region]
    measured = np.zeros(in_region.shape, dtype=bool)
    h = ctx.workspace.resolution_m
    xy = prediction.measurements.xy_m
    measured[
        np.clip(np.floor(xy[:, 1] / h).astype(int), 0, in_region.shape[0] - 1),
        np.clip(np.floor(xy[:, 0] / h).astype(int), 0, in_region.shape[1] - 1),
    ] = True
    unmeasured = ~measured[in_region]
    std = prediction.std_snr_db[in_region]
    inside = np.abs(error) <= 1.96 * std
    return {
        "rmse_db": float(np.sqrt(np.mean(error**2))),
        "rmse_plan_db": float(np.sqrt(np.mean((prediction.mean_snr_db - plan)[in_region] ** 2))),
        "coverage_95": float(np.mean(inside[unmeasured])) if np.any(unmeasured) else math.nan,
    }


def predicted_operator(
    ctx: PlanningContext, snr_db: np.ndarray, label: str, factor: bool = True
) -> PotentialOperator:
    """The aware planner's operator (same conductivity rule and region) on another map,
    factored now unless `factor` is False."""
    in_region = ctx.workspace.region == ctx.region_label
    operator = build_operator(
        aware_conductivity(np.where(in_region, snr_db, 0.0), ctx.cfg.planner.gamma_floor_db),
        in_region,
        ctx.workspace.resolution_m,
        label,
    )
    if factor:
        operator.factor  # noqa: B018 - factor now, reused by every pair
    return operator


@dataclass(frozen=True, eq=False)
class CsiState:
    """The map-level partial-CSI work of one planning context, each part built on first use."""

    ctx: PlanningContext
    timings_s: dict[str, float] = field(default_factory=dict)
    _lock: threading.RLock = field(default_factory=threading.RLock, repr=False)

    def _timed(self, name: str, make):
        t0 = time.perf_counter()
        value = make()
        self.timings_s[name] = time.perf_counter() - t0
        return value

    @cached_property
    def site(self) -> SiteKnowledge:
        """What the predictor may know of the site."""
        ws = self.ctx.workspace
        in_region = ws.region == self.ctx.region_label
        return SiteKnowledge.of(self.ctx.cfg, ws, in_region, self.ctx.cfg.csi.trend)

    @cached_property
    def prior(self) -> Measurements:
        """The prior measurements."""
        return self._timed("measure_s", lambda: layout_measurements(self.ctx))

    @cached_property
    def predictor(self) -> ChannelPredictor:
        """The predictor fitted to the prior measurements."""
        return self._timed("fit_s", lambda: fit_predictor(self.site, self.prior))

    @cached_property
    def prediction(self) -> ChannelPrediction:
        """Predicted mean and std on the grid."""
        return self._timed("predict_grid_s", lambda: self.predictor.predict_grid(with_std=True))

    @cached_property
    def mean_only(self) -> np.ndarray:
        """Predicted mean on the grid (without the costlier std when that is not needed)."""
        if "prediction" in self.__dict__:
            return self.prediction.mean_snr_db
        return self._timed(
            "predict_mean_s", lambda: self.predictor.predict_grid(with_std=False).mean_snr_db
        )

    def operator(self, method: str) -> PotentialOperator:
        """The factored operator of ``aware_predicted`` (mean) or ``aware_cautious`` (bound)."""
        with self._lock:
            key = f"_operator_{method}"
            if key not in self.__dict__:
                if method == "aware_cautious":
                    snr = self.prediction.lower_bound_db(self.ctx.cfg.csi.caution)
                else:
                    snr = self.mean_only
                self.__dict__[key] = self._timed(
                    f"factor_{method}_s", lambda: predicted_operator(self.ctx, snr, method)
                )
            return self.__dict__[key]


_STATES: weakref.WeakKeyDictionary[PlanningContext, CsiState] = weakref.WeakKeyDictionary()
_STATES_LOCK = threading.Lock()


def csi_state(ctx: PlanningContext) -> CsiState:
    """The partial-CSI state of `ctx` (made once per context and kept while it lives)."""
    if ctx.cfg.csi is None:
        raise ValueError("the scenario has no csi section")
    with _STATES_LOCK:
        state = _STATES.get(ctx)
        if state is None:
            state = _STATES[ctx] = CsiState(ctx)
        return state


def _solve_on_prediction(
    method: str, ctx: PlanningContext, start_m, goal_m
) -> tuple[MethodResult, PlannerResult]:
    planned = plan_path(ctx, csi_state(ctx).operator(method), method, start_m, goal_m)
    path = planned.trajectory
    result = method_result(
        ctx,
        method,
        method,
        "reference",
        path.status,
        path.xy_m,
        path.rho_start,
        path.start_angle_deg,
    )
    return result, planned


def solve_aware_predicted(ctx: PlanningContext, planners, start_m, goal_m):
    """Plan on the predicted mean SNR; score on the true channel."""
    return _solve_on_prediction("aware_predicted", ctx, start_m, goal_m)


def solve_aware_cautious(ctx: PlanningContext, planners, start_m, goal_m):
    """Plan on mean - caution x std [dB]; score on the true channel."""
    return _solve_on_prediction("aware_cautious", ctx, start_m, goal_m)


def enabled(method: str):
    """The `enabled_by` rule of a partial-CSI method: a ``csi`` section that lists it."""
    return lambda cfg: cfg.csi is not None and method in cfg.csi.methods


register_extra_method(
    "aware_predicted",
    "aware_predicted",
    solve_aware_predicted,
    enabled_by=enabled("aware_predicted"),
)
register_extra_method(
    "aware_cautious", "aware_cautious", solve_aware_cautious, enabled_by=enabled("aware_cautious")
)
