"""Everything that depends on the map only, built once and shared by every start/goal pair.

:func:`build_context` builds the workspace (obstacles grown by ``planner.inflation_m``), the
channel map (physical obstacles) and the factored aware and blind operators
(``div(gamma grad phi) = 0`` with ``gamma`` = the SNR map, resp. ``gamma = 1``) on the
configuration space; with the grid error on (``planner.grid_error``), also the 2h grid of
both planners (:mod:`hpfcan.pipeline.grid_error`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hpfcan.pipeline.grid_error import CoarseGrid, coarse_grid
from hpfcan.pipeline.methods import METHODS
from hpfcan.planning.potential import PotentialOperator, aware_conductivity, build_operator
from hpfcan.planning.routes import obstacle_anchors
from hpfcan.radio.channel import ChannelMap, compute_channel_map
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.workspace import Workspace, build_workspace, check_agent

__all__ = [
    "AUTO_FLOOR_SPAN_DB",
    "FLOOR_WARNING_SHARE",
    "PlanningContext",
    "build_context",
    "conductivity_floor_db",
]

#: ``planner.gamma_floor_db: auto`` puts the floor this far below the best free cell [dB].
AUTO_FLOOR_SPAN_DB = 60.0
#: Share of the free cells at or below the conductivity floor above which solve warns.
FLOOR_WARNING_SHARE = 0.05


@dataclass(frozen=True, eq=False)
class PlanningContext:
    """Everything that depends on the map only, shared by every start/goal pair."""

    cfg: ScenarioConfig
    workspace: Workspace
    channel: ChannelMap
    operators: dict[str, PotentialOperator]
    region_label: int
    #: one point inside each obstacle's hole (k, 2) [m], for route signatures (NaN: not seen)
    anchors: np.ndarray
    #: the conductivity floor used [dB] and the share of the region's cells at or below it
    gamma_floor_db: float = float("nan")
    floor_share: float = float("nan")
    #: whether each path's grid error is estimated, and the 2h grid it uses (None: off, or
    #: no 2h cell is free)
    grid_error: bool = False
    coarse: CoarseGrid | None = None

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

    def notes(self) -> list[str]:
        """What the map leaves out: ZF rows without per-antenna data, a crowded floor."""
        notes = []
        if not self.channel.has_zf:
            zf = [m for m, (_, kind) in METHODS.items() if kind == "zf"]
            notes.append(
                f"methods {', '.join(zf)} skipped: the channel map holds no per-antenna "
                "channel (an outside map needs the columns h0_re, h0_im, h1_re, ...)"
            )
        if self.floor_share > FLOOR_WARNING_SHARE:
            notes.append(
                f"warning: {100 * self.floor_share:.1f} % of the free cells are at or below the "
                f"conductivity floor (planner.gamma_floor_db = {self.gamma_floor_db:.1f} dB) and "
                "the aware planner cannot tell them apart; lower the floor or set it to auto"
            )
        return notes

    def methods(self) -> list[str]:
        """Methods this map supports (no ZF rows without a per-antenna channel)."""
        return [m for m, (_, kind) in METHODS.items() if kind != "zf" or self.channel.has_zf]


def build_context(
    cfg: ScenarioConfig,
    channel: ChannelMap | None = None,
    region_label: int | None = None,
    grid_error_default: bool = False,
) -> PlanningContext:
    """Build the workspace, channel map and both factored operators.

    `region_label` selects the free region to plan in; by default the region that holds the
    scenario's start (which must also hold its goal). `grid_error_default` is what
    ``planner.grid_error: auto`` means for the caller (`hpfcan solve`: on).
    """
    ws = build_workspace(cfg.workspace, cfg.inflation_m)
    if region_label is None:
        check_agent(ws, cfg)
        region_label = int(ws.region_of(np.asarray(cfg.robots[0][1].start_m)))
    channel = compute_channel_map(cfg, ws) if channel is None else channel
    in_region = ws.region == region_label
    plan_kind = "zf" if cfg.planner.plan_on == "snr_zf" else "reference"
    snr_for_planning = channel.planning_snr_db(plan_kind)
    floor_db = conductivity_floor_db(cfg.planner.gamma_floor_db, snr_for_planning[in_region])
    gammas = {
        "aware": aware_conductivity(snr_for_planning, floor_db, in_region),
        "blind": np.ones(ws.shape),
    }
    operators = {
        planner: build_operator(gamma, in_region, ws.resolution_m, planner)
        for planner, gamma in gammas.items()
    }
    floor_share = float(np.mean(snr_for_planning[in_region] <= floor_db))
    anchors = obstacle_anchors(ws, in_region)
    ctx = PlanningContext(cfg, ws, channel, operators, region_label, anchors, floor_db, floor_share)
    setting = cfg.planner.grid_error
    if not (grid_error_default if setting == "auto" else setting):
        return ctx
    coarse = coarse_grid(in_region, gammas, ws.resolution_m, ctx.step_m, ctx.goal_tolerance_m)
    return replace(ctx, grid_error=True, coarse=coarse)


def conductivity_floor_db(setting: float | str, free_snr_db: np.ndarray) -> float:
    """The floor [dB] of ``planner.gamma_floor_db`` for the SNR of the region's cells.

    ``auto``: ``max(min SNR, max SNR - AUTO_FLOOR_SPAN_DB)``; a number is used as it is.
    """
    if setting != "auto":
        return float(setting)
    return float(max(np.min(free_snr_db), np.max(free_snr_db) - AUTO_FLOOR_SPAN_DB))
