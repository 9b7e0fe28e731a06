"""Warehouse floor (`make bench`): 50 m x 50 m at 0.05 m, one million cells, from a robot map.

Measured in one pytest session and written to ``bench/out/warehouse.json`` and
``bench/out/warehouse.md`` (also printed):

1. ``hpfcan solve configs/warehouse.yaml`` as a subprocess (figures included): wall time,
   the CPU time of the process, peak RSS.
2. ``hpfcan montecarlo configs/warehouse.yaml`` with 1000 trajectories on 2 workers: wall
   time end to end, the workers' CPU time per trajectory, peak RSS summed over the process
   tree and of the largest process. The issue's target is 10 min wall and 8 GiB peak.
3. Cost per trajectory against the number of cells: the same map planned on grids of 0.25,
   0.2, 0.1 and 0.05 m (40 000 to 1 000 000 cells), map set-up (workspace, channel, both
   factors) and per-pair time on one core, wall and CPU.

The machine is shared: every wall time comes with its CPU time and the load average.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hpfcan.pipeline import STAGES, build_context, solve_pairs
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.study.tasks import draw_pair

from .measured_run import run_measured

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "configs" / "warehouse.yaml"
OUT_DIR = ROOT / "bench" / "out"
TRAJECTORIES = 1000
WORKERS = 2
#: Planning grids [m] and the pairs timed on each (fewer on fine grids).
GRID_PAIRS = {0.25: 60, 0.2: 40, 0.1: 24, 0.05: 12}
#: The issue's targets.
TARGET_WALL_S = 600.0
TARGET_PEAK_BYTES = 8 * 2**30
MEMORY_PERIOD_S = 0.2

RESULTS: dict = {}


def test_bench_warehouse_solve(benchmark, tmp_path):
    out = tmp_path / "solve"
    args = [sys.executable, "-m", "hpfcan", "solve", str(SCENARIO), "--out", str(out)]
    run = benchmark.pedantic(
        run_measured, args=(args, MEMORY_PERIOD_S), kwargs={"cwd": ROOT}, rounds=1, iterations=1
    )
    manifest = json.loads((out / "manifest.json").read_text())
    run["timings_s"] = manifest["timings_s"]
    run["summary"] = run.pop("stdout").splitlines()[:12]
    benchmark.extra_info.update({k: v for k, v in run.items() if k != "summary"})
    RESULTS["solve"] = run


def test_bench_warehouse_montecarlo(benchmark, tmp_path):
    out = tmp_path / "mc"
    args = [
        sys.executable,
        "-m",
        "hpfcan",
        "montecarlo",
        str(SCENARIO),
        "--out",
        str(out),
        "--trajectories",
        str(TRAJECTORIES),
        "--workers",
        str(WORKERS),
    ]
    run = benchmark.pedantic(
        run_measured, args=(args, MEMORY_PERIOD_S), kwargs={"cwd": ROOT}, rounds=1, iterations=1
    )
    manifest = json.loads((out / "manifest.json").read_text())
    timings = manifest["timings_s"]
    run.pop("stdout")
    run.update(
        {
            "trajectories": TRAJECTORIES,
            "workers": WORKERS,
            "worker_cpu_ms_per_trajectory": timings["worker_cpu_ms_per_trajectory"],
            "worker_context_s": timings["worker_context_s"],
            "counts_by_status": manifest["counts_by_status"],
        }
    )
    benchmark.extra_info.update(run)
    RESULTS["montecarlo"] = run


@pytest.mark.parametrize("resolution_m", sorted(GRID_PAIRS, reverse=True))
def test_bench_warehouse_cost_vs_cells(benchmark, resolution_m):
    base = load_config(SCENARIO)
    data = base.to_dict()
    data["workspace"]["resolution_m"] = resolution_m
    data["workspace"].pop("size_m")
    cfg = parse_config(data, source=str(SCENARIO))

    def setup_map():
        t0, c0 = time.perf_counter(), time.process_time()
        ctx = build_context(cfg)
        for op in ctx.operators.values():
            op.factor  # noqa: B018 - the factor is part of the map set-up being timed
        return ctx, time.perf_counter() - t0, time.process_time() - c0

    ctx, setup_s, setup_cpu_s = setup_map()
    ws = ctx.workspace
    free = np.flatnonzero(ws.region.ravel() == ctx.region_label)
    pairs = [
        draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, cfg.montecarlo.min_separation_m)
        for i in range(GRID_PAIRS[resolution_m])
    ]
    stage_s = dict.fromkeys(STAGES, 0.0)

    def run_pairs():
        t0, c0 = time.perf_counter(), time.process_time()
        results = list(solve_pairs(ctx, pairs, stage_s=stage_s))
        return results, time.perf_counter() - t0, time.process_time() - c0

    results, wall, cpu = benchmark.pedantic(run_pairs, rounds=1, iterations=1)
    reached = sum(
        1
        for r in results
        if not isinstance(r, Exception) and r.methods["aware"].status == "reached"
    )
    ny, nx = ws.shape
    n = len(pairs)
    row = {
        "resolution_m": resolution_m,
        "cells": nx * ny,
        "unknowns": ctx.operators["aware"].nodes,
        "factor_nnz": ctx.operators["aware"].factor_nnz,
        "map_setup_s": setup_s,
        "map_setup_cpu_s": setup_cpu_s,
        "pairs": n,
        "aware_reached": reached,
        "ms_per_trajectory": 1e3 * wall / n,
        "cpu_ms_per_trajectory": 1e3 * cpu / n,
        "ms_per_trajectory_by_stage": {stage: 1e3 * t / n for stage, t in stage_s.items()},
        "load_average": os.getloadavg(),
    }
    benchmark.extra_info.update(row)
    RESULTS.setdefault("grid", []).append(row)


def _markdown(results: dict) -> str:
    lines = ["# Warehouse benchmark (configs/warehouse.yaml, 1000 x 1000 cells at 0.05 m)", ""]
    if "solve" in results:
        solve = results["solve"]
        lines += [
            f"- `hpfcan solve`: **{solve['wall_s']:.1f} s wall**, {solve['cpu_s']:.1f} s CPU, "
            f"peak RSS {solve['peak_rss_process_mb']:.0f} MiB (load average "
            f"{solve['load_average'][0]:.1f}); inside: "
            + ", ".join(f"{k} {v:.1f} s" for k, v in solve["timings_s"].items()),
        ]
    if "montecarlo" in results:
        mc = results["montecarlo"]
        ok_wall = "within" if mc["wall_s"] <= TARGET_WALL_S else "OVER"
        ok_mem = "within" if mc["peak_rss_tree_mb"] * 2**20 <= TARGET_PEAK_BYTES else "OVER"
        lines += [
            f"- `hpfcan montecarlo`, {mc['trajectories']} trajectories on {mc['workers']} "
            f"workers: **{mc['wall_s']:.1f} s wall** ({ok_wall} the 600 s target), "
            f"{mc['cpu_s']:.1f} s CPU over the process tree, workers' CPU "
            f"{mc['worker_cpu_ms_per_trajectory']:.0f} ms per trajectory, workers' map "
            f"set-up {mc['worker_context_s']:.1f} s summed; peak RSS "
            f"**{mc['peak_rss_tree_mb']:.0f} MiB** summed over the tree ({ok_mem} the 8 GiB "
            f"target), largest process {mc['peak_rss_process_mb']:.0f} MiB (load average "
            f"{mc['load_average'][0]:.1f}); statuses {mc['counts_by_status']}",
        ]
    lines += [
        "",
        "## Cost per trajectory against the number of cells (one core, same map)",
        "",
        "| grid [m] | cells | unknowns | factor nnz | map set-up wall / CPU [s] | pairs | "
        "aware reached | ms per trajectory | CPU ms per trajectory | "
        + " | ".join(STAGES)
        + " | load |",
        "|---|---|---|---|---|---|---|---|---|" + "---|" * len(STAGES) + "---|",
    ]
    for row in sorted(results.get("grid", []), key=lambda r: r["cells"]):
        split = row["ms_per_trajectory_by_stage"]
        lines.append(
            f"| {row['resolution_m']:g} | {row['cells']:,} | {row['unknowns']:,} | "
            f"{row['factor_nnz']:,} | {row['map_setup_s']:.1f} / {row['map_setup_cpu_s']:.1f} | "
            f"{row['pairs']} | {row['aware_reached']} | {row['ms_per_trajectory']:.0f} | "
            f"{row['cpu_ms_per_trajectory']:.0f} | "
            + " | ".join(f"{split[stage]:.0f}" for stage in STAGES)
            + f" | {row['load_average'][0]:.1f} |"
        )
    lines += [
        "",
        "Stage columns are wall ms per trajectory. Wall times on a shared machine are inflated "
        "by the load; the CPU columns are what the work costs.",
    ]
    return "\n".join(lines) + "\n"


def test_bench_warehouse_write_report(benchmark, capsys):
    """Write bench/out/warehouse.{json,md} and print them (needs the tests above)."""
    if not RESULTS:
        pytest.skip("run the whole module: the report needs the measurements above")
    text = benchmark.pedantic(_markdown, args=(RESULTS,), rounds=1, iterations=1)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "warehouse.json").write_text(json.dumps(RESULTS, indent=2) + "\n")
    (OUT_DIR / "warehouse.md").write_text(text)
    with capsys.disabled():
        print("\n" + text)
