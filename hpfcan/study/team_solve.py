"""The `hpfcan solve` job for a multi-robot scenario (``agents:``).

Files written into the output directory (atomically):

- ``agents.parquet``: one row per robot and method (:data:`hpfcan.team.solve.AGENT_COLUMNS`:
  ``agent, method, status, length_m, arrival_s, mean_sinr_db, min_sinr_db, dcz_fraction,
  mean_rate_bps_hz, upsilon, n_samples, branches, route_spread_m``),
- ``samples.parquet``: ``agent, method, t_s, s_m, x_m, y_m, snr_db, in_dcz`` (``snr_db`` is the
  SINR of that robot at that instant),
- ``coupled.parquet``: the coupled planner's rounds: ``round, objective, changed`` (the joint
  objective J after the round; plans changed in it),
- ``channel.npz``, ``figures/team.{pdf,png}``, ``config.yaml`` and ``manifest.json``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from hpfcan.output.atomic import write_json_atomic
from hpfcan.output.provenance import provenance
from hpfcan.output.staging import staged_output
from hpfcan.output.tables import write_config, write_table
from hpfcan.pipeline import PlanningContext, build_context
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.team.solve import AGENT_COLUMNS, TeamResult, solve_team

__all__ = ["TeamOutcome", "coupled_frame", "run_team_solve"]


@dataclass(frozen=True, eq=False)
class TeamOutcome:
    """What `run_team_solve` computed and where it wrote it."""

    context: PlanningContext
    result: TeamResult
    agents: pd.DataFrame
    out_dir: Path
    timings_s: dict[str, float]


def coupled_frame(result: TeamResult) -> pd.DataFrame:
    """The coupled planner's rounds: round 0 is the independent aware plan."""
    coupled = result.coupled
    return pd.DataFrame(
        {
            "round": range(len(coupled.objective_by_round)),
            "objective": coupled.objective_by_round,
            "changed": [len(result.names), *coupled.changed_by_round],
        }
    )


def run_team_solve(
    cfg: ScenarioConfig,
    out_dir: str | Path,
    overwrite: bool = False,
    figures: bool | Sequence[str] = True,
) -> TeamOutcome:
    """Plan every robot with every team method and write every output into `out_dir`.

    `figures`: the formats of ``figures/team`` (as for :func:`hpfcan.study.solve.run_solve`).
    """
    from hpfcan.output.figures import figure_formats

    formats = figure_formats(figures)
    timings: dict[str, float] = {}
    with staged_output(out_dir, "solve", overwrite=overwrite) as stage:
        t0 = time.perf_counter()
        ctx = build_context(cfg)
        timings["context_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = solve_team(ctx, cfg.robots)
        timings["solve_team_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        meta = provenance(cfg)
        threshold = cfg.planner.dcz_threshold_db
        agents = pd.DataFrame(result.agent_rows(threshold), columns=list(AGENT_COLUMNS))
        samples = pd.DataFrame(result.sample_rows())
        samples["in_dcz"] = samples["snr_db"] <= threshold
        write_table(agents, stage / "agents.parquet", meta)
        write_table(samples, stage / "samples.parquet", meta)
        write_table(coupled_frame(result), stage / "coupled.parquet", meta)
        ctx.channel.save(stage / "channel.npz")
        write_config(cfg, stage / "config.yaml")
        timings["write_s"] = time.perf_counter() - t0
        if formats:
            from hpfcan.output.figures import save_figure
            from hpfcan.output.team_figures import team_figure

            t0 = time.perf_counter()
            save_figure(team_figure(ctx, result), stage / "figures" / "team", formats)
            timings["figures_s"] = time.perf_counter() - t0
        coupled = result.coupled
        manifest = {
            **meta,
            "job": "solve",
            "robots": result.names,
            "status": {f"{row.agent}/{row.method}": row.status for row in agents.itertuples()},
            "coupled": {
                "objective_by_round": coupled.objective_by_round,
                "changed_by_round": coupled.changed_by_round,
                "converged": coupled.converged,
            },
            "timings_s": {**timings, **result.timings_s},
            "notes": [*ctx.notes(), *result.failure_notes(), *result.route_notes()],
        }
        write_json_atomic(manifest, stage / "manifest.json")
    return TeamOutcome(ctx, result, agents, Path(out_dir), timings)
