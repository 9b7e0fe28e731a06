"""The `hpfcan solve` job: one scenario, one start/goal pair, every output file.

Files written into the output directory (atomically, see
:func:`hpfcan.output.staging.staged_output`):

- ``samples.parquet``: ``method, s_m, x_m, y_m, snr_db, in_dcz``,
- ``summary.parquet``: one row per method (:data:`hpfcan.output.tables.SUMMARY_COLUMNS`),
- ``candidates.parquet``: rho and path metrics for every point of S, both planners,
- ``branches.parquet``: the branches of each planner's near-best starts
  (:func:`hpfcan.output.tables.branches_frame`); two or more rows of a planner are a fork,
  also written as a note into ``manifest.json`` and printed by `hpfcan solve`,
- ``robot.parquet``: the robot run of method ``aware_robot``
  (:data:`hpfcan.robot.simulate.ROBOT_COLUMNS`: ``t_s, x_m, y_m, theta_rad, v_m_s, u_rad_s,
  a_m_s2, heading_error_rad, v_desired_m_s``),
- ``channel.npz``: the channel map (:class:`hpfcan.radio.channel.ChannelMap`),
- with a ``csi`` section: ``prediction.npz`` (``x_m, y_m, mean_snr_db, std_snr_db,
  measured_xy_m, measured_snr_db``, :class:`hpfcan.radio.prediction.ChannelPrediction`) and
  ``figures/prediction.{pdf,png}``,
- ``figures/``, in the formats asked for (PNG by default; PDF, both or none):
  ``solve`` (the paper's Fig. 3), ``start_circle`` (Fig. 4: rho and Upsilon against the angle
  on S, from ``candidates.parquet``), ``channel``, ``robot`` (Fig. 8) and ``geodesic``,
- ``config.yaml`` (the resolved scenario) and ``manifest.json`` (versions, seed, timings).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from hpfcan.methods import EXTRA_METHODS, available_extra_methods
from hpfcan.methods.csi import csi_state, prediction_quality
from hpfcan.output.atomic import write_json_atomic
from hpfcan.output.provenance import provenance
from hpfcan.output.staging import staged_output
from hpfcan.output.tables import (
    branches_frame,
    candidates_frame,
    fork_notes,
    grid_notes,
    samples_frame,
    spread_notes,
    summary_frame,
    write_config,
    write_table,
)
from hpfcan.pipeline import REACHED, PairResult, PlanningContext, build_context, solve_pair
from hpfcan.planning.geodesic import MAX_COST_RATIO
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.study import resources

if TYPE_CHECKING:
    from hpfcan.output.forked import Zygote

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


def _pair_notes(pair: PairResult) -> tuple[str, ...]:
    """One note per method whose path did not reach the goal, and on a capped geodesic cost."""
    notes = [
        f"method {method}: {result.status}, did not reach the goal; its metrics are NaN and "
        "its path is not drawn"
        for method, result in pair.methods.items()
        if result.status != REACHED
    ]
    geodesic = pair.extras.get("geodesic")
    if geodesic is not None and geodesic.capped_cells:
        notes.append(
            f"geodesic: the cost of {geodesic.capped_cells} fine cells was capped at "
            f"{MAX_COST_RATIO:.0e} times the smallest (SNR some 200 dB under the best cell)"
        )
    return tuple(notes)


def _grid_error_entry(ctx: PlanningContext, pair: PairResult) -> dict:
    """The manifest's ``grid_error``: whether it was estimated, the 2h grid, and per planner
    the estimate [m] (None: none) and the reason when there is none."""
    entry: dict = {"estimated": ctx.grid_error}
    if ctx.coarse is not None:
        entry["resolution_m"] = ctx.coarse.resolution_m
        entry["unknowns"] = {name: op.nodes for name, op in ctx.coarse.operators.items()}
    if ctx.grid_error:
        for planner, result in pair.planners.items():
            error = result.grid_error
            entry[planner] = {
                "grid_error_m": error.distance_m if np.isfinite(error.distance_m) else None,
                "reason": error.reason,
            }
    return entry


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
            "solve_s": online.solve_s,
            "plan_s": online.plan_s,
            "cg_iterations": online.cg_iterations,
            "factors": online.factors,
        }
    return entry


def run_solve(
    cfg: ScenarioConfig,
    out_dir: str | Path,
    overwrite: bool = False,
    figures: bool | Sequence[str] = True,
    trajectory_id: int | None = None,
) -> SolveOutcome:
    """Run the whole pipeline for the scenario's agent and write every output into `out_dir`.

    `figures`: the formats to draw them in (``("png",)``, ``("pdf",)``, both, or none);
    ``True`` is :data:`~hpfcan.output.figures.DEFAULT_FORMATS`, ``False`` none.
    `trajectory_id`: solve pair i of the scenario's Monte-Carlo study instead of the agent's
    start and goal (the same draw as `hpfcan montecarlo`, so the same paths); the written
    ``config.yaml`` then holds that start and goal.
    """
    from hpfcan.output.figures import figure_formats

    formats = figure_formats(figures)
    timings: dict[str, float] = {}
    with (
        _figure_process(formats) as zygote,
        staged_output(out_dir, "solve", overwrite=overwrite) as stage,
    ):
        t0 = time.perf_counter()
        ctx = build_context(cfg, grid_error_default=True)
        coarse = ctx.coarse.operators.values() if ctx.coarse is not None else ()
        for op in (*ctx.operators.values(), *coarse):
            op.factor  # noqa: B018 - factor now so that the timing is attributed to this stage
        if trajectory_id is not None:
            cfg = _pair_config(ctx, trajectory_id)
        timings["context_s"] = time.perf_counter() - t0
        extra = available_extra_methods(cfg)
        t0 = time.perf_counter()
        pair = solve_pair(
            ctx, cfg.agent.start_m, cfg.agent.goal_m, with_candidates=True, extra_methods=extra
        )
        timings["solve_pair_s"] = time.perf_counter() - t0
        notes = (
            tuple(
                f"method {name} skipped: its optional dependencies are not installed"
                for name, method in EXTRA_METHODS.items()
                if not method.available() and (method.enabled_by is None or method.enabled_by(cfg))
            )
            + tuple(ctx.notes())
            + _pair_notes(pair)
            + tuple(fork_notes(ctx, pair))
            + tuple(spread_notes(ctx, pair))
            + tuple(grid_notes(ctx, pair))
        )

        t0 = time.perf_counter()
        meta = provenance(cfg)
        summary = summary_frame(pair)
        write_table(samples_frame(pair), stage / "samples.parquet", meta)
        write_table(summary, stage / "summary.parquet", meta)
        candidates = candidates_frame(ctx, pair)
        write_table(candidates, stage / "candidates.parquet", meta)
        write_table(branches_frame(ctx, pair), stage / "branches.parquet", meta)
        robot = pair.extras["aware_robot"]
        write_table(robot.frame(), stage / "robot.parquet", meta)
        ctx.channel.save(stage / "channel.npz")
        csi = _csi_outputs(ctx, pair, stage) if cfg.csi is not None else None
        write_config(cfg, stage / "config.yaml")
        timings["write_s"] = time.perf_counter() - t0
        if formats:
            t0 = time.perf_counter()
            _write_figures(ctx, pair, candidates, stage / "figures", formats, zygote=zygote)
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
            "grid_error": _grid_error_entry(ctx, pair),
            "timings_s": timings,
            "conductivity_floor": {
                "gamma_floor_db": ctx.gamma_floor_db,
                "share_of_free_cells": ctx.floor_share,
            },
            "status": dict(zip(summary["method"], summary["status"], strict=True)),
            "robot": {
                "control_period_s": robot.control_period_s,
                "duration_s": robot.duration_s,
                "min_clearance_m": robot.min_clearance_m,
                "final_goal_distance_m": robot.final_goal_distance_m,
            },
            "notes": list(notes),
        }
        if trajectory_id is not None:
            manifest["trajectory_id"] = int(trajectory_id)
        if "geodesic" in pair.extras:
            geodesic = pair.extras["geodesic"]
            manifest["geodesic"] = {
                "metric": geodesic.metric,
                "fmm_travel_time": geodesic.travel_time,
                "capped_cells": geodesic.capped_cells,
            }
        if csi is not None:
            manifest["csi"] = csi
        write_json_atomic(manifest, stage / "manifest.json")
    return SolveOutcome(ctx, pair, summary, Path(out_dir), timings, notes)


def _pair_config(ctx: PlanningContext, trajectory_id: int) -> ScenarioConfig:
    """The scenario with the start and goal of Monte-Carlo pair `trajectory_id`."""
    from hpfcan.study.tasks import draw_pair

    cfg = ctx.cfg
    ws = ctx.workspace
    free_cells = np.flatnonzero(ws.region.ravel() == ctx.region_label)
    start, goal = draw_pair(
        free_cells,
        ws.shape[1],
        ws.resolution_m,
        cfg.seed,
        trajectory_id,
        cfg.montecarlo.min_separation_m,
    )
    agent = cfg.agent.model_copy(
        update={"start_m": tuple(float(v) for v in start), "goal_m": tuple(float(v) for v in goal)}
    )
    return cfg.model_copy(update={"agent": agent})


#: What drawing each solve figure costs, relatively (CPU seconds of one PNG on the default
#: scenario, the prediction figure on experiments/partial-csi): how
#: :func:`hpfcan.output.forked.split_jobs` balances the figures over the cores.
FIGURE_COSTS = {
    "solve": 0.30,
    "robot": 0.30,
    "channel": 0.22,
    "geodesic": 0.18,
    "start_circle": 0.15,
    "prediction": 0.35,
}


def _write_figures(
    ctx,
    pair,
    candidates,
    folder: Path,
    formats: Sequence[str],
    workers: int | None = None,
    zygote: Zygote | None = None,
) -> None:
    """The solve figures: Fig. 3 (solve), Fig. 4 (start_circle), channel, robot, geodesic and
    with a ``csi`` section the prediction figure, drawn in parallel in `workers` processes
    (default: the usable cores; :func:`hpfcan.output.forked.run_forked`, the same files as
    drawn in turn), by `zygote` and its children if given (:func:`_figure_process`)."""
    from hpfcan.output.forked import run_forked

    jobs = _figure_jobs(ctx, pair, candidates, folder, formats)
    workers = workers or resources.usable_cores()
    if zygote is not None:
        zygote.run(jobs, workers)
        return
    from hpfcan.output import figures

    figures.load_matplotlib(formats)  # once, before any fork: every child starts with it
    run_forked(jobs, workers)


@contextlib.contextmanager
def _figure_process(formats: Sequence[str]) -> Iterator[Zygote | None]:
    """A zygote that imports matplotlib on another core while the solve computes, when the
    figures are drawn on two or more cores (None otherwise: no figures, one core, no fork);
    ended and reaped on leaving."""
    from hpfcan.output.forked import CAN_FORK, Zygote

    if not formats or not CAN_FORK or resources.usable_cores() < 2:
        yield None
        return
    from hpfcan.output import figures

    with Zygote(functools.partial(figures.load_matplotlib, formats)) as zygote:
        yield zygote


@dataclass(frozen=True, eq=False)
class _FigureInputs:
    """What the solve figures draw from, as it travels to a zygote (pickled): the context
    without its factored operators (no figure uses them), the pair, the candidates table and
    the partial-CSI prediction (None without a ``csi`` section)."""

    ctx: PlanningContext
    pair: PairResult
    candidates: pd.DataFrame
    prediction: object | None


def _figure_jobs(ctx, pair, candidates, folder: Path, formats: Sequence[str]) -> list:
    """One :class:`~hpfcan.output.forked.Job` per solve figure (picklable: a zygote gets them)."""
    from hpfcan.output.forked import Job

    names = ["solve", "start_circle", "channel", "robot"]
    if "geodesic" in pair.extras:
        names.append("geodesic")
    prediction = None
    if ctx.cfg.csi is not None:
        names.append("prediction")
        prediction = csi_state(ctx).prediction
    inputs = _FigureInputs(dataclasses.replace(ctx, operators={}), pair, candidates, prediction)
    return [
        Job(
            f"figure {name}",
            FIGURE_COSTS[name],
            functools.partial(_draw_figure, name, inputs, folder / name, tuple(formats)),
        )
        for name in names
    ]


def _draw_figure(name: str, inputs: _FigureInputs, path: Path, formats: tuple[str, ...]) -> None:
    """Draw solve figure `name` and write it to `path` in `formats`."""
    from hpfcan.output import figures

    ctx, pair = inputs.ctx, inputs.pair
    if name == "solve":
        fig = figures.solve_figure(ctx, pair)
    elif name == "start_circle":
        title = f"{ctx.cfg.name}: rho on the start circle S and the Upsilon of the paths from it"
        fig = figures.start_circle_figure(inputs.candidates, title)
    elif name == "channel":
        fig = figures.channel_figure(ctx)
    elif name == "robot":
        fig = figures.robot_figure(ctx, pair)
    elif name == "geodesic":
        fig = figures.geodesic_figure(ctx, pair)
    else:
        from hpfcan.output.prediction_figure import prediction_figure

        fig = prediction_figure(ctx, pair, inputs.prediction)
    figures.save_figure(fig, path, formats)
