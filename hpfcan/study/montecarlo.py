"""The Monte-Carlo job (`hpfcan montecarlo`): run a study into an output directory.

What is computed is defined in :mod:`hpfcan.study.tasks` (pairs, chunks, the worker function);
this module runs it: it plans the chunks, sends the missing ones to the backend
(:mod:`hpfcan.study.backend`), writes each finished chunk at once (:mod:`hpfcan.study.chunkstore`:
atomic files, resumable after any kill), shows a progress bar, and finally merges the
trajectory table and writes the manifest.

Outputs in DIR:

- ``trajectories.parquet``: one row per (trajectory, method):
  :data:`~hpfcan.study.tasks.TRAJECTORY_COLUMNS`,
- ``samples.parquet/``: one part file per chunk, read as one table by ``pandas.read_parquet``:
  :data:`~hpfcan.study.tasks.SAMPLE_TABLE_COLUMNS` (every SNR sample of every path that
  reached the goal; a path that did not has NaN metrics and no samples),
- ``config.yaml`` (the resolved scenario) and ``manifest.json`` (versions, seed, backend,
  workers, timings, counts by status, ``notes`` (one per method with paths that did not reach
  the goal, :func:`failure_notes`), peak memory, the plan and its sessions),
  ``chunks/`` (the plan with every chunk's SHA-256, and the chunks' trajectory rows: kept, so
  that ``--resume`` can repair a damaged part later) and ``.hpfcan`` (the marker and seal of
  :mod:`hpfcan.output.marker`).

Resuming verifies every file first; a complete directory whose seal does not verify is
reopened and only its damaged chunks are computed again. Foreign or stray files are refused
by name (:meth:`~hpfcan.study.chunkstore.ChunkStore.chunk_state`).

Every parquet file carries the scenario, its seed and the versions in its ``hpfcan`` metadata.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
import warnings
from collections import Counter
from contextlib import ExitStack, closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan.errors import ConfigError, ResultsError
from hpfcan.methods import available_extra_methods
from hpfcan.output.provenance import provenance
from hpfcan.output.staging import clean_stale, remove_replaceable, resolve_out_dir
from hpfcan.pipeline import REACHED
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.workspace import build_workspace, check_agent
from hpfcan.study.chunkstore import ChunkStore
from hpfcan.study.tasks import (
    StudySpec,
    compute_chunk,
    input_digests,
    map_key,
    max_rss_mb,
    study_config,
    study_fingerprint,
)
from hpfcan.study.workers import owner

__all__ = ["failure_notes", "MonteCarloOutcome", "run_montecarlo", "CHUNKS_PER_WORKER"]

#: joblib's warning when a generator is closed early (its text starts with one of these).
_UNUSED_TASKS_WARNING = "[0-9]+ tasks (have been successfully executed|which were still being)"
#: loky replaced a worker (idle timeout, or its memory grew by 300 MB since its first task).
_WORKER_REPLACED_WARNING = "A worker stopped while some jobs were given to the executor"
#: Each worker should get at least this many chunks, so that the load balances.
CHUNKS_PER_WORKER = 4


@dataclass(frozen=True, eq=False)
class MonteCarloOutcome:
    """What `run_montecarlo` did: the table, the manifest, and what was reused."""

    out_dir: Path
    trajectories: pd.DataFrame
    manifest: dict[str, Any]
    computed_chunks: int
    reused_chunks: int
    #: Files found missing, truncated or corrupt (relative to `out_dir`) and computed again.
    repaired: tuple[str, ...] = ()


def _chunk_size(cfg: ScenarioConfig, workers: int) -> int:
    n = cfg.montecarlo.trajectories
    return max(1, min(cfg.montecarlo.chunk_size, -(-n // (CHUNKS_PER_WORKER * max(workers, 1)))))


def _check_separation(region: np.ndarray, resolution_m: float, min_separation_m: float) -> None:
    iy, ix = np.nonzero(region)
    diagonal_m = math.hypot(np.ptp(ix) + 1, np.ptp(iy) + 1) * resolution_m
    if min_separation_m >= diagonal_m:
        raise ConfigError(
            f"montecarlo.min_separation_m: {min_separation_m:g} m is longer than the planning "
            f"region's bounding-box diagonal ({diagonal_m:.2f} m); lower it"
        )


def _check_extra_methods(cfg: ScenarioConfig) -> None:
    if cfg.is_team and cfg.montecarlo.extra_methods:
        raise ConfigError(
            "montecarlo.extra_methods: extra methods run for one robot; a multi-robot study "
            "(agents:) reports the team methods only, so drop them"
        )
    missing = set(cfg.montecarlo.extra_methods) - set(available_extra_methods())
    if missing:
        raise ConfigError(
            f"montecarlo.extra_methods: {', '.join(sorted(missing))}: optional dependencies "
            "not installed; install them or drop the method"
        )


def _status_counts(table: pd.DataFrame) -> tuple[dict, dict]:
    by_method = {
        method: {str(k): int(v) for k, v in group["status"].value_counts().sort_index().items()}
        for method, group in table.groupby("method", sort=False)
    }
    overall = Counter()
    for counts in by_method.values():
        overall.update(counts)
    return by_method, dict(sorted(overall.items()))


class _Progress:
    """A rich progress bar (rate and ETA) on a terminal; silent in CI logs and pipes."""

    def __init__(self, total: int, completed: int, enabled: bool | None):
        from rich.console import Console

        console = Console(stderr=True)
        if enabled is None:
            enabled = console.is_terminal and not os.environ.get("CI")
        self._bar = None
        if enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._bar = Progress(
                TextColumn("trajectories"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=console,
            )
            self._task = self._bar.add_task("", total=total, completed=completed, rate="")
            self._t0 = time.perf_counter()
            self._done_now = 0

    def __enter__(self) -> _Progress:
        if self._bar is not None:
            self._bar.start()
        return self

    def advance(self, count: int) -> None:
        if self._bar is not None:
            self._done_now += count
            rate = self._done_now / max(time.perf_counter() - self._t0, 1e-9)
            self._bar.update(self._task, advance=count, rate=f"{rate:,.0f}/s")

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()


def _plan(cfg: ScenarioConfig, spec: StudySpec) -> dict[str, Any]:
    return {
        "job": "montecarlo",
        "study_sha256": study_fingerprint(cfg, dict(spec.inputs)),
        "study": study_config(cfg),
        "inputs": dict(spec.inputs),
        "trajectories": spec.trajectories,
        "chunk_size": spec.chunk_size,
        "chunks": spec.chunks,
        "name_digits": max(5, len(str(spec.chunks - 1))),
        "region_label": spec.region_label,
        "provenance": provenance(cfg),
    }


def _table_meta(plan: dict[str, Any]) -> dict[str, Any]:
    return {
        **plan["provenance"],
        "job": "montecarlo",
        "trajectories": plan["trajectories"],
        "study_sha256": plan["study_sha256"],
    }


@dataclass
class _Session:
    """What this session computed and what it cost (summed over its chunks)."""

    chunks: list[int]
    trajectories: int = 0
    compute_wall_s: float = 0.0
    worker_busy_s: float = 0.0
    worker_cpu_s: float = 0.0
    worker_context_s: float = 0.0
    worker_rss_mb: dict[int, float] | None = None
    #: workers' seconds per stage (:attr:`~hpfcan.study.tasks.ChunkResult.stage_s`), summed
    worker_stage_s: dict[str, float] = field(default_factory=dict)
    #: seconds this process spent writing chunk files
    write_s: float = 0.0


def _compute_missing(store, plan, spec, backend, done, progress: bool | None) -> _Session:
    """Send the chunks not `done` to the backend; write each one as soon as it arrives."""
    from joblib import Parallel, delayed

    session = _Session([k for k in range(spec.chunks) if k not in done], worker_rss_mb={})
    session.trajectories = sum(len(spec.chunk_ids(k)) for k in session.chunks)
    meta = _table_meta(plan)
    t0 = time.perf_counter()
    with _Progress(spec.trajectories, spec.trajectories - session.trajectories, progress) as bar:
        if session.chunks:
            tasks = (delayed(compute_chunk)(spec, k) for k in session.chunks)
            parallel = Parallel(
                return_as="generator_unordered", batch_size=1, **backend.parallel_kwargs
            )
            # closing cancels what is left on an error or a Ctrl-C, and joblib's warning
            # about the unused or cancelled tasks is not shown: one message, not two; nor is
            # loky's note that it replaced a worker (raised as an error, as under pytest, it
            # would end loky's manager thread and leave the run waiting for ever)
            with warnings.catch_warnings(), ExitStack() as stack:
                warnings.filterwarnings("ignore", _UNUSED_TASKS_WARNING)
                warnings.filterwarnings("ignore", _WORKER_REPLACED_WARNING, UserWarning)
                with backend.starting_workers():  # a Ctrl-C meanwhile lands after `closing`
                    results = stack.enter_context(closing(parallel(tasks)))
                for result in results:
                    t_write = time.perf_counter()
                    store.write_chunk(plan, result.chunk, result.trajectories, result.samples, meta)
                    session.write_s += time.perf_counter() - t_write
                    stages = session.worker_stage_s
                    for stage, seconds in result.stage_s.items():
                        stages[stage] = stages.get(stage, 0.0) + seconds
                    session.worker_busy_s += result.compute_s
                    session.worker_cpu_s += result.cpu_s
                    session.worker_context_s += result.context_s
                    rss = session.worker_rss_mb
                    rss[result.pid] = max(rss.get(result.pid, 0.0), result.max_rss_mb)
                    bar.advance(len(spec.chunk_ids(result.chunk)))
    session.compute_wall_s = time.perf_counter() - t0
    return session


def failure_notes(status_counts: dict[str, dict[str, int]]) -> list[str]:
    """One note per method with paths that did not reach the goal (from the status counts)."""
    notes = []
    for method, counts in status_counts.items():
        failed = {status: n for status, n in counts.items() if status != REACHED}
        if failed:
            total = sum(counts.values())
            listed = ", ".join(f"{n} {status}" for status, n in failed.items())
            notes.append(
                f"method {method}: {sum(failed.values())} of {total} paths did not reach the "
                f"goal ({listed}); their metrics are NaN and pooled statistics leave them out"
            )
    return notes


def _manifest(plan, spec, backend, ws, in_region, table, session, timings) -> dict[str, Any]:
    by_method, overall = _status_counts(table)
    per_trajectory = session.trajectories or None
    return {
        **plan["provenance"],
        "job": "montecarlo",
        "trajectories": spec.trajectories,
        "methods": list(dict.fromkeys(table["method"])),
        "team": [name for name, _ in spec.cfg.robots] if spec.cfg.is_team else None,
        "backend": backend.name,
        "workers": backend.workers,
        "scheduler": backend.scheduler,
        "grid": {"nx": ws.shape[1], "ny": ws.shape[0], "resolution_m": ws.resolution_m},
        "region": {
            "label": spec.region_label,
            "free_cells": int(in_region.sum()),
            "free_area_m2": float(in_region.sum() * ws.resolution_m**2),
        },
        "computed_trajectories": session.trajectories,
        "reused_trajectories": spec.trajectories - session.trajectories,
        "timings_s": {
            **timings,
            "compute_wall_s": session.compute_wall_s,
            "worker_context_s": session.worker_context_s,
            "worker_busy_s": session.worker_busy_s,
            "worker_cpu_s": session.worker_cpu_s,
            "worker_ms_per_trajectory": 1e3 * session.worker_busy_s / per_trajectory
            if per_trajectory
            else None,
            "worker_cpu_ms_per_trajectory": 1e3 * session.worker_cpu_s / per_trajectory
            if per_trajectory
            else None,
            "worker_stage_s": session.worker_stage_s,
            "chunk_write_s": session.write_s,
        },
        "status_counts": by_method,
        "counts_by_status": overall,
        "notes": failure_notes(by_method),
        "peak_rss_mb": {
            "main": round(max_rss_mb(), 1),
            "workers": {
                str(pid): round(mb, 1) for pid, mb in sorted(session.worker_rss_mb.items())
            },
        },
        "plan": {key: value for key, value in plan.items() if key != "provenance"},
    }


def run_montecarlo(
    cfg: ScenarioConfig,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool | None = None,
    overwrite: bool = False,
) -> MonteCarloOutcome:
    """Run (or, with `resume`, finish) the study of `cfg` into `out_dir`.

    A non-empty `out_dir` is refused unless `resume` is set; then only the chunks that are
    not on disk are computed, and a finished run is returned as it is. With `overwrite` a
    finished hpfcan output in `out_dir` (its marker, manifest and nothing foreign, no lock
    held: :func:`~hpfcan.output.marker.check_replaceable`) is removed once every input has been
    checked, and the study starts afresh. `progress` shows a progress bar (None: only on a
    terminal outside CI).
    """
    if resume and overwrite:
        raise ConfigError("resume and overwrite exclude each other")
    from hpfcan.study.backend import check_backend, parallel_backend
    from hpfcan.study.resources import resolve_auto_workers

    t_start = time.perf_counter()
    cfg, _ = resolve_auto_workers(cfg)  # the CLI resolved it already, with its note
    out_dir = resolve_out_dir(out_dir)
    clean_stale(out_dir)
    store = ChunkStore(out_dir)
    if not overwrite:
        store.check_usable(resume)  # before any work; with overwrite once the old run is gone
    ws = build_workspace(cfg.workspace, cfg.inflation_m)
    check_agent(ws, cfg)
    region_label = int(ws.region_of(np.asarray(cfg.robots[0][1].start_m)))
    in_region = ws.region == region_label
    _check_separation(in_region, ws.resolution_m, cfg.montecarlo.min_separation_m)
    _check_extra_methods(cfg)
    check_backend(cfg.montecarlo)
    inputs = input_digests(cfg)
    if overwrite and not store.is_empty():
        remove_replaceable(out_dir, "montecarlo --overwrite")
    store.check_usable(resume)
    fingerprint = {
        "study_sha256": study_fingerprint(cfg, inputs),
        "study": study_config(cfg),
        "inputs": inputs,
    }
    repaired: tuple[str, ...] = ()
    with store.locked():
        if store.is_complete():
            store.check_same_study(fingerprint)
            repaired = tuple(store.verify_complete())
            if not repaired:
                store.tidy()
                manifest = store.read_manifest()
                table = pd.read_parquet(store.trajectories_path)
                chunks = manifest["plan"]["chunks"]
                return MonteCarloOutcome(store.root, table, manifest, 0, chunks)
            if store.has_plan():
                store.chunk_state(store.load_plan())  # refuses foreign and stray files first
            store.reopen()
        with parallel_backend(cfg.montecarlo) as backend:
            t_backend = time.perf_counter()
            spec = StudySpec(
                cfg,
                region_label,
                map_key(cfg, region_label),
                cfg.montecarlo.trajectories,
                _chunk_size(cfg, backend.workers),
                tuple(sorted(inputs.items())),
                owner(),
            )
            if store.has_plan():
                plan = store.check_same_study(fingerprint)
                spec = dataclasses.replace(
                    spec, trajectories=plan["trajectories"], chunk_size=plan["chunk_size"]
                )
            else:
                plan = store.create(_plan(cfg, spec), cfg)
            state = store.chunk_state(plan)
            plan = store.add_session(
                plan,
                {
                    "backend": backend.name,
                    "workers": backend.workers,
                    "scheduler": backend.scheduler,
                    "resumed": bool(state.done),
                    "recomputed_damaged": list(state.damaged),
                    "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
                },
            )
            session = _compute_missing(store, plan, spec, backend, state.done, progress)
        t_merge = time.perf_counter()
        final = store.chunk_state(plan)
        if len(final.done) != spec.chunks:
            raise ResultsError(
                f"{store.root}: {spec.chunks - len(final.done)} chunk(s) did not verify after "
                "they were written; resume again"
            )
        table = store.read_trajectories(plan)
        _check_complete(store.root, table, spec)
        timings = {"setup_s": t_backend - t_start, "merge_s": time.perf_counter() - t_merge}
        timings["total_s"] = time.perf_counter() - t_start
        manifest = _manifest(plan, spec, backend, ws, in_region, table, session, timings)
        store.finish(plan, table, _table_meta(plan), manifest)
    return MonteCarloOutcome(
        store.root,
        table,
        manifest,
        len(session.chunks),
        spec.chunks - len(session.chunks),
        repaired or state.damaged,
    )


def _check_complete(root: Path, table: pd.DataFrame, spec: StudySpec) -> None:
    """Every trajectory 0 .. N-1 once per method and robot, nothing else."""
    per_trajectory = table["method"].nunique() * len(spec.cfg.robots)
    counts = table.groupby("trajectory_id").size()
    if list(counts.index) != list(range(spec.trajectories)) or (counts != per_trajectory).any():
        raise ResultsError(
            f"{root}: the chunk files hold {len(table)} rows for {counts.size} trajectories, "
            f"not {spec.trajectories} trajectories x {per_trajectory} rows (methods x robots); "
            "resume again"
        )
