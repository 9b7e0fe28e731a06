"""The `hpfcan solve` job: one scenario, one start/goal pair, every output file.

Files written into the output directory (atomically, see :func:`hpfcan.results.staged_output`):

- ``samples.parquet``: ``method, s_m, x_m, y_m, snr_db, in_dcz``,
- ``summary.parquet``: one row per method (:data:`hpfcan.results.SUMMARY_COLUMNS`),
- ``candidates.parquet``: rho and path metrics for every point of S, both planners,
- ``channel.npz``: the channel map (:class:`hpfcan.channel.ChannelMap`),
- ``figures/solve.{pdf,png}`` and ``figures/channel.{pdf,png}``,
- ``config.yaml`` (the resolved scenario) and ``manifest.json`` (versions, seed, timings).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from hpfcan.config import ScenarioConfig
from hpfcan.pipeline import PairResult, PlanningContext, build_context, solve_pair
from hpfcan.results import (
    candidates_frame,
    provenance,
    samples_frame,
    staged_output,
    summary_frame,
    write_config,
    write_json_atomic,
    write_table,
)

__all__ = ["SolveOutcome", "run_solve"]


@dataclass(frozen=True, eq=False)
class SolveOutcome:
    """What `run_solve` computed and where it wrote it."""

    context: PlanningContext
    pair: PairResult
    summary: pd.DataFrame
    out_dir: Path
    timings_s: dict[str, float]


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
        t0 = time.perf_counter()
        pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, with_candidates=True)
        timings["solve_pair_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        meta = provenance(cfg)
        summary = summary_frame(pair)
        write_table(samples_frame(pair), stage / "samples.parquet", meta)
        write_table(summary, stage / "summary.parquet", meta)
        write_table(candidates_frame(ctx, pair), stage / "candidates.parquet", meta)
        ctx.channel.save(stage / "channel.npz")
        write_config(cfg, stage / "config.yaml")
        timings["write_s"] = time.perf_counter() - t0
        if figures:
            from hpfcan.plots import channel_figure, save_figure, solve_figure

            t0 = time.perf_counter()
            save_figure(solve_figure(ctx, pair), stage / "figures" / "solve")
            save_figure(channel_figure(ctx), stage / "figures" / "channel")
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
        }
        write_json_atomic(manifest, stage / "manifest.json")
    return SolveOutcome(ctx, pair, summary, Path(out_dir), timings)
