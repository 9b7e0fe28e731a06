"""One multi-robot scenario through every team planner and precoder: :func:`solve_team`.

Methods are ``<planner>_<precoder>``: planners ``blind``, ``aware`` (each robot alone) and
``coupled`` (:mod:`hpfcan.team.planners`), precoders ``mrt`` and ``zf``
(:mod:`hpfcan.team.precoding`), each evaluated along the joint trajectories
(:mod:`hpfcan.team.joint`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from hpfcan.pipeline import PlannerResult, PlanningContext
from hpfcan.team.joint import AGENT_METRICS, JointRun, agent_metrics, run_jointly
from hpfcan.team.planners import CoupledPlan, plan_alone, plan_coupled
from hpfcan.team.precoding import PRECODERS

__all__ = [
    "AGENT_COLUMNS",
    "AGENT_ROUTE_COLUMNS",
    "SAMPLE_COLUMNS",
    "TEAM_METHODS",
    "TEAM_PLANNERS",
    "TeamResult",
    "solve_team",
]

TEAM_PLANNERS = ("blind", "aware", "coupled")
#: ``<planner>_<precoder>``, in report order.
TEAM_METHODS = tuple(f"{planner}_{kind}" for planner in TEAM_PLANNERS for kind in PRECODERS)
#: Columns of a team's ``samples.parquet``: ``snr_db`` is the SINR.
SAMPLE_COLUMNS = ("agent", "method", "t_s", "s_m", "x_m", "y_m", "snr_db")
#: Columns of ``agents.parquet`` about the robot's own plan, as in the single-robot tables:
#: the branches of its planner's near-best starts (more than one: a fork) and its route spread.
AGENT_ROUTE_COLUMNS = ("branches", "route_spread_m")
#: Columns of ``agents.parquet``: one row per robot and method.
AGENT_COLUMNS = (
    "agent",
    "method",
    "status",
    "arrival_s",
    *(c for c, _ in AGENT_METRICS),
    "n_samples",
    *AGENT_ROUTE_COLUMNS,
)


@dataclass(frozen=True, eq=False)
class TeamResult:
    """Every team method's plans and joint runs for one set of robots."""

    names: list[str]
    #: each team planner's plan of every robot (path, branches, route spread)
    planners: dict[str, list[PlannerResult]]
    runs: dict[str, JointRun]
    coupled: CoupledPlan
    timings_s: dict[str, float]

    def agent_rows(self, dcz_threshold_db: float) -> list[dict]:
        """One row per robot and method (:data:`AGENT_COLUMNS`); metrics NaN unless reached."""
        rows = []
        for method in TEAM_METHODS:
            planner = method.rsplit("_", 1)[0]
            run = self.runs[method]
            for k, name in enumerate(self.names):
                plan = self.planners[planner][k]
                status = plan.trajectory.status
                metrics = agent_metrics(run, k, dcz_threshold_db)
                if status != "reached":
                    metrics = dict.fromkeys(metrics, float("nan"))
                arrival = float(run.arrival_s[k]) if status == "reached" else float("nan")
                samples = int(run.travelling(k).sum()) if status == "reached" else 0
                rows.append(
                    {"agent": name, "method": method, "status": status, "arrival_s": arrival}
                    | metrics
                    | {"n_samples": samples, "branches": len(plan.branches)}
                    | {"route_spread_m": plan.route_spread_m}
                )
        return rows

    def sample_rows(self) -> dict[str, np.ndarray]:
        """Every arrived robot's samples over its own journey (:data:`SAMPLE_COLUMNS`).

        A robot whose path stopped short still moves (and interferes) in the joint runs, but
        its own samples are left out, as a failed single-robot path's are.
        """
        columns: dict[str, list] = {key: [] for key in SAMPLE_COLUMNS}
        for method in TEAM_METHODS:
            run = self.runs[method]
            for k, name in enumerate(self.names):
                if self.planners[method.rsplit("_", 1)[0]][k].trajectory.status != "reached":
                    continue  # a robot that did not arrive has no result to pool or draw
                mask = run.travelling(k)
                n = int(mask.sum())
                columns["agent"].append(np.full(n, name, dtype=object))
                columns["method"].append(np.full(n, method, dtype=object))
                columns["t_s"].append(run.t_s[mask])
                columns["s_m"].append(run.s_m[k, mask])
                columns["x_m"].append(run.xy_m[k, mask, 0])
                columns["y_m"].append(run.xy_m[k, mask, 1])
                columns["snr_db"].append(run.sinr_db[k, mask])
        return {
            key: np.concatenate(parts) if parts else np.array([]) for key, parts in columns.items()
        }

    def route_notes(self) -> list[str]:
        """One note per robot and team planner whose plan forks (more than one branch of
        near-best starts of S, :mod:`hpfcan.planning.routes`)."""
        return [
            f"fork: robot {name}, planner {planner}: the near-best starts of S lead along "
            f"{len(plan.branches)} branches (other routes around the obstacles, or the other side "
            "of a split of the field; agents.parquet: branches, route_spread_m)"
            for planner, plans in self.planners.items()
            for name, plan in zip(self.names, plans, strict=True)
            if len(plan.branches) > 1
        ]

    def failure_notes(self) -> list[str]:
        """One note per robot and planner whose path did not reach its goal."""
        return [
            f"robot {name}, planner {planner}: the path ended {plan.trajectory.status}; its rows "
            "hold no metrics and its samples are left out"
            for planner, plans in self.planners.items()
            for name, plan in zip(self.names, plans, strict=True)
            if plan.trajectory.status != "reached"
        ]


def solve_team(ctx: PlanningContext, robots) -> TeamResult:
    """Plan every robot with every team planner; evaluate both precoders jointly.

    `robots` is a list of (name, start/goal) as :attr:`ScenarioConfig.robots` gives it.
    """
    t0 = time.perf_counter()
    plans = plan_alone(ctx, robots)
    t1 = time.perf_counter()
    coupled = plan_coupled(ctx, robots, plans["aware"])
    plans["coupled"] = coupled.planners
    t2 = time.perf_counter()
    runs = {
        f"{planner}_{kind}": run_jointly(
            ctx.cfg, ctx.channel, [plan.trajectory.xy_m for plan in plans[planner]], kind
        )
        for planner in TEAM_PLANNERS
        for kind in PRECODERS
    }
    t3 = time.perf_counter()
    timings = {"independent_s": t1 - t0, "coupled_s": t2 - t1, "evaluation_s": t3 - t2}
    return TeamResult([name for name, _ in robots], plans, runs, coupled, timings)
