"""Everything that depends on the map only, built once and shared by every start/goal pair.

:func:`build_context` builds the workspace, the channel map and the factored aware and blind
operators (``div(gamma grad phi) = 0`` with ``gamma`` = the SNR map, resp. ``gamma = 1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpfcan.pipeline.methods import METHODS
from hpfcan.planning.potential import PotentialOperator, aware_conductivity, build_operator
from hpfcan.radio.channel import ChannelMap, compute_channel_map
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.workspace import Workspace, build_workspace, check_agent

__all__ = ["PlanningContext", "build_context"]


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
        region_label = int(ws.region_of(np.asarray(cfg.robots[0][1].start_m)))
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
