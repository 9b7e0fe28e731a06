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
  :data:`~hpfcan.study.tasks.SAMPLE_TABLE_COLUMNS` (every SNR sample of every path),
- ``config.yaml`` (the resolved scenario) and ``manifest.json`` (versions, seed, backend,
  workers, timings, counts by status, peak memory, the plan and its sessions).

Every parquet file carries the scenario, its seed and the versions in its ``hpfcan`` metadata.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan.errors import ConfigError, ResultsError
from hpfcan.methods import available_extra_methods
from hpfcan.output.provenance import provenance
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.workspace import build_workspace, check_agent
from hpfcan.study.chunkstore import ChunkStore
from hpfcan.study.tasks import (
    StudySpec,
    compute_chunk,
    map_key,
    max_rss_mb,
    study_config,
    study_fingerprint,
)

__all__ = ["MonteCarloOutcome", "run_montecarlo", "CHUNKS_PER_WORKER"]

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
    missing = set(cfg.montecarlo.extra_methods) - set(available_extra_methods())
    if missing:
        raise ConfigError(
            f"montecarlo.extra_methods: {', '.join(sorted(missing))} needs scikit-fmm; "
            "install it with pip install 'hpfcan[geodesic]' or drop the method"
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
        "study_sha256": study_fingerprint(cfg),
        "study": study_config(cfg),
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


def _compute_missing(store, plan, spec, backend, progress: bool | None) -> _Session:
    """Send the chunks not on disk to the backend; write each one as soon as it arrives."""
    from joblib import Parallel, delayed

    done = store.done_chunks()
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
            for result in parallel(tasks):
                t_write = time.perf_counter()
                store.write_chunk(plan, result.chunk, result.trajectories, result.samples, meta)
                session.write_s += time.perf_counter() - t_write
                for stage, seconds in result.stage_s.items():
                    session.worker_stage_s[stage] = session.worker_stage_s.get(stage, 0.0) + seconds
                session.worker_busy_s += result.compute_s
                session.worker_cpu_s += result.cpu_s
                session.worker_context_s += result.context_s
                rss = session.worker_rss_mb
                rss[result.pid] = max(rss.get(result.pid, 0.0), result.max_rss_mb)
                bar.advance(len(spec.chunk_ids(result.chunk)))
    session.compute_wall_s = time.perf_counter() - t0
    return session


def _manifest(plan, spec, backend, ws, in_region, table, session, timings) -> dict[str, Any]:
    by_method, overall = _status_counts(table)
    per_trajectory = session.trajectories or None
    return {
        **plan["provenance"],
        "job": "montecarlo",
        "trajectories": spec.trajectories,
        "methods": list(dict.fromkeys(table["method"])),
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
) -> MonteCarloOutcome:
    """Run (or, with `resume`, finish) the study of `cfg` into `out_dir`.

    A non-empty `out_dir` is refused unless `resume` is set; then only the chunks that are
    not on disk are computed, and a finished run is returned as it is. `progress` shows a
    progress bar (None: only on a terminal outside CI).
    """
    from hpfcan.study.backend import parallel_backend

    t_start = time.perf_counter()
    store = ChunkStore(out_dir)
    store.check_usable(resume)
    ws = build_workspace(cfg.workspace)
    check_agent(ws, cfg)
    region_label = int(ws.region_of(np.asarray(cfg.agent.start_m)))
    in_region = ws.region == region_label
    _check_separation(in_region, ws.resolution_m, cfg.montecarlo.min_separation_m)
    _check_extra_methods(cfg)
    with store.locked():
        if store.is_complete():
            store.check_same_study(
                {"study_sha256": study_fingerprint(cfg), "study": study_config(cfg)}
            )
            store.tidy()
            manifest = store.read_manifest()
            table = pd.read_parquet(store.trajectories_path)
            return MonteCarloOutcome(store.root, table, manifest, 0, manifest["plan"]["chunks"])
        with parallel_backend(cfg.montecarlo) as backend:
            t_backend = time.perf_counter()
            spec = StudySpec(
                cfg,
                region_label,
                map_key(cfg, region_label),
                cfg.montecarlo.trajectories,
                _chunk_size(cfg, backend.workers),
            )
            if store.has_plan():
                plan = store.check_same_study(_plan(cfg, spec))
                spec = StudySpec(
                    cfg, region_label, spec.map_key, plan["trajectories"], plan["chunk_size"]
                )
            else:
                store.create(_plan(cfg, spec), cfg)
            plan = store.add_session(
                {
                    "backend": backend.name,
                    "workers": backend.workers,
                    "scheduler": backend.scheduler,
                    "resumed": bool(store.done_chunks()),
                    "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
                }
            )
            session = _compute_missing(store, plan, spec, backend, progress)
        t_merge = time.perf_counter()
        table = store.read_trajectories(plan)
        if table["trajectory_id"].nunique() != spec.trajectories:
            raise ResultsError(f"{store.root}: the chunk files do not cover every trajectory")
        timings = {"setup_s": t_backend - t_start, "merge_s": time.perf_counter() - t_merge}
        timings["total_s"] = time.perf_counter() - t_start
        manifest = _manifest(plan, spec, backend, ws, in_region, table, session, timings)
        store.finish(table, _table_meta(plan), manifest)
    return MonteCarloOutcome(
        store.root, table, manifest, len(session.chunks), spec.chunks - len(session.chunks)
    )
