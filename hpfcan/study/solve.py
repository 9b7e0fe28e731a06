"""The `hpfcan solve` job: one scenario, one start/goal pair, every output file.

Files written into the output directory (atomically, see
:func:`hpfcan.output.staging.staged_output`):

- ``samples.parquet``: ``method, s_m, x_m, y_m, snr_db, in_dcz``,
- ``summary.parquet``: one row per method (:data:`hpfcan.output.tables.SUMMARY_COLUMNS`),
- ``candidates.parquet``: rho and path metrics for every point of S, both planners,
- ``robot.parquet``: the robot run of method ``aware_robot``
  (:data:`hpfcan.robot.simulate.ROBOT_COLUMNS`: ``t_s, x_m, y_m, theta_rad, v_m_s, u_rad_s,
  a_m_s2, heading_error_rad, v_desired_m_s``),
- ``channel.npz``: the channel map (:class:`hpfcan.radio.channel.ChannelMap`),
- with a ``csi`` section: ``prediction.npz`` (``x_m, y_m, mean_snr_db, std_snr_db,
  measured_xy_m, measured_snr_db``, :class:`hpfcan.radio.prediction.ChannelPrediction`) and
  ``figures/prediction.{pdf,png}``,
- ``figures/solve.{pdf,png}``, ``figures/channel.{pdf,png}``, ``figures/robot.{pdf,png}``
  (the paper's Fig. 8) and ``figures/geodesic.{pdf,png}``,
- ``config.yaml`` (the resolved scenario) and ``manifest.json`` (versions, seed, timings).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from hpfcan.methods import available_extra_methods
from hpfcan.methods.csi import csi_state, prediction_quality
from hpfcan.output.provenance import provenance
from hpfcan.output.staging import staged_output, write_json_atomic
from hpfcan.output.tables import (
    candidates_frame,
    samples_frame,
    summary_frame,
    write_config,
    write_table,
)
from hpfcan.pipeline import PairResult, PlanningContext, build_context, solve_pair
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["SolveOutcome", "run_solve"]


@dataclass(frozen=True, eq=False)
class SolveOutcome:
    """What `run_solve` computed and where it wrote it."""

    context: PlanningContext
    pair: PairResult
    summary: pd.DataFrame
    out_dir: Path
    timings_s: dict[str, float]
    notes: tuple[str, ...] = ()


def _csi_outputs(ctx: PlanningContext, pair: PairResult, stage: Path) -> dict:
    """Write ``prediction.npz``; return the manifest's ``csi`` entry (quality, fit, costs)."""
    state = csi_state(ctx)
    prediction = state.prediction
    prediction.save(stage / "prediction.npz")
    entry = {
        "measurements": len(state.prior),
        "layout": ctx.cfg.csi.layout,
        "noise_db": ctx.cfg.csi.noise_db,
        **prediction_quality(ctx, prediction),
        "fitted": prediction.parameters,
        "timings_s": dict(state.timings_s),
    }
    online = pair.extras.get("aware_online")
    if online is not None:
        entry["online"] = {
            "replans": online.replans,
            "online_measurements": len(online.online_xy_m),
            "predict_s": online.predict_s,
            "factor_s": online.factor_s,
            "plan_s": online.plan_s,
        }
    return entry


def run_solve(
    cfg: ScenarioConfig, out_dir: str | Path, overwrite: bool = False, figures: bool = True
) -> SolveOutcome:
    """Run the whole pipeline for the scenario's agent and write every output into `out_dir`."""
    timings: dict[str, float] = {}
    with staged_output(out_dir, overwrite=overwrite) as stage:
        t0 = time.perf_counter()
        ctx = build_context(cfg)
        for op in ctx.operators.values():
            op.factor  # noqa: B018 - factor now so that the timing is attributed to this stage
        timings["context_s"] = time.perf_counter() - t0
        extra = available_extra_methods(cfg)
        notes = (
            ()
            if "geodesic" in extra
            else (
                "method geodesic skipped: scikit-fmm is not installed "
                "(pip install 'hpfcan[geodesic]')",
            )
        )
        t0 = time.perf_counter()
        pair = solve_pair(
            ctx, cfg.agent.start_m, cfg.agent.goal_m, with_candidates=True, extra_methods=extra
        )
        timings["solve_pair_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        meta = provenance(cfg)
        summary = summary_frame(pair)
        write_table(samples_frame(pair), stage / "samples.parquet", meta)
        write_table(summary, stage / "summary.parquet", meta)
        write_table(candidates_frame(ctx, pair), stage / "candidates.parquet", meta)
        robot = pair.extras["aware_robot"]
        write_table(robot.frame(), stage / "robot.parquet", meta)
        ctx.channel.save(stage / "channel.npz")
        csi = _csi_outputs(ctx, pair, stage) if cfg.csi is not None else None
        write_config(cfg, stage / "config.yaml")
        timings["write_s"] = time.perf_counter() - t0
        if figures:
            from hpfcan.output.figures import (
                channel_figure,
                geodesic_figure,
                robot_figure,
                save_figure,
                solve_figure,
            )

            t0 = time.perf_counter()
            save_figure(solve_figure(ctx, pair), stage / "figures" / "solve")
            save_figure(channel_figure(ctx), stage / "figures" / "channel")
            save_figure(robot_figure(ctx, pair), stage / "figures" / "robot")
            if "geodesic" in pair.extras:
                save_figure(geodesic_figure(ctx, pair), stage / "figures" / "geodesic")
            if csi is not None:
                from hpfcan.output.prediction_figure import prediction_figure

                prediction = csi_state(ctx).prediction
                save_figure(
                    prediction_figure(ctx, pair, prediction), stage / "figures" / "prediction"
                )
            timings["figures_s"] = time.perf_counter() - t0
        manifest = {
            **meta,
            "job": "solve",
            "grid": {
                "nx": ctx.workspace.shape[1],
                "ny": ctx.workspace.shape[0],
                "resolution_m": ctx.workspace.resolution_m,
            },
            "operators": {
                name: {"unknowns": op.nodes, "factor_nnz": op.factor_nnz}
                for name, op in ctx.operators.items()
            },
            "timings_s": timings,
            "status": dict(zip(summary["method"], summary["status"], strict=True)),
            "robot": {
                "control_period_s": robot.control_period_s,
                "duration_s": robot.duration_s,
                "min_clearance_m": robot.min_clearance_m,
                "final_goal_distance_m": robot.final_goal_distance_m,
            },
            "notes": list(notes),
        }
        if "geodesic" in pair.extras:
            geodesic = pair.extras["geodesic"]
            manifest["geodesic"] = {
                "metric": geodesic.metric,
                "fmm_travel_time": geodesic.travel_time,
            }
        if csi is not None:
            manifest["csi"] = csi
        write_json_atomic(manifest, stage / "manifest.json")
    return SolveOutcome(ctx, pair, summary, Path(out_dir), timings, notes)
