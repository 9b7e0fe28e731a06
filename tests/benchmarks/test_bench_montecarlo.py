"""Monte-Carlo speed (`make bench`): the engine end to end against a naive per-pair solve.

Measured in one pytest session, in this order, and written to ``bench/out/montecarlo.json``
and ``bench/out/montecarlo.md`` (also printed):

1. ``hpfcan montecarlo`` on the default scenario, 4000 trajectories, 2 workers, as a
   subprocess: wall time end to end (interpreter start, imports, worker start-up, factoring,
   every pair, every file written; best of :data:`MAIN_ROUNDS`), peak memory of the process
   tree (sampled RSS), and the workers' time per pair split by stage (from the manifest).
2. The same with 1 worker: the scaling from 1 to 2 workers.
3. The naive baseline (:mod:`.naive_baseline`): a fresh ``spsolve`` of the Dirichlet problem
   for every pair, everything else the same ``solve_pairs``. A sample of the study's first
   pairs is timed on one core and extrapolated to 4000 pairs on 2 workers assuming perfect
   parallel scaling (generous to the baseline). The engine's own per-pair time on the same
   pairs, same core, is measured next to it.
4. The block size: time per right-hand side of one factor against the block size.
5. Time per trajectory against the grid (0.1, 0.05, 0.025, 0.0125 m): map set-up (channel,
   assembly, two factors) and per-pair time on one core, split by stage.
5b. The streamlines a pair by what traces them (chosen paths, fork check, route spread) and
   the block solves' kernel, each counted and timed on one core: the floor they set.
6. Wall time against N (16, 250, 1000 and the 4000 of step 1), 2 workers; a least-squares
   line through them gives the fixed start-up cost and the marginal cost per trajectory.

The machine is shared, so every wall time comes with the CPU time the workers reported.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hpfcan.pipeline import STAGES, build_context, solve_pairs
from hpfcan.scenario.config import WorkspaceConfig, load_config
from hpfcan.study.tasks import draw_pair

from .measured_run import run_measured
from .naive_baseline import naive_context

OUT_DIR = Path(__file__).resolve().parents[2] / "bench" / "out"
TRAJECTORIES = 4000
WORKERS = 2
#: Pairs timed with the naive baseline (each takes ~0.3 s on the default grid).
NAIVE_PAIRS = 24
#: Pairs timed per grid; fewer on fine grids, where one pair takes longer.
GRID_PAIRS = {0.1: 200, 0.05: 100, 0.025: 30, 0.0125: 10}
N_SCALING = (16, 250, 1000)
#: Block sizes timed for one factor, and the right-hand sides timed for each.
BLOCK_SIZES = (1, 2, 4, 8, 16, 32, 64)
BLOCK_RHS = 128
#: Rounds of the main 4000-trajectory run; the best is reported (the machine is shared).
MAIN_ROUNDS = 2
#: Memory sampling period of the process tree [s].
MEMORY_PERIOD_S = 0.1

RESULTS: dict = {}


def _montecarlo_cli(out: Path, trajectories: int, workers: int = WORKERS) -> dict:
    run = run_measured(
        [
            sys.executable,
            "-m",
            "hpfcan",
            "montecarlo",
            "--out",
            str(out),
            "--trajectories",
            str(trajectories),
            "--workers",
            str(workers),
        ],
        MEMORY_PERIOD_S,
    )
    manifest = json.loads((out / "manifest.json").read_text())
    timings = manifest["timings_s"]
    stages = timings["worker_stage_s"]
    pair_s = timings["worker_busy_s"] - timings["worker_context_s"]
    split = {stage: 1e3 * seconds / trajectories for stage, seconds in stages.items()}
    split["other"] = 1e3 * (pair_s - sum(stages.values())) / trajectories
    return {
        "trajectories": trajectories,
        "workers": workers,
        "wall_s": run["wall_s"],
        "ms_per_trajectory_wall": 1e3 * run["wall_s"] / trajectories,
        "worker_cpu_ms_per_trajectory": timings["worker_cpu_ms_per_trajectory"],
        "worker_context_s": timings["worker_context_s"],
        "inside_run_s": timings["total_s"],
        "worker_ms_per_trajectory_by_stage": split,
        "chunk_write_ms_per_trajectory": 1e3 * timings["chunk_write_s"] / trajectories,
        "peak_rss_tree_mb": run["peak_rss_tree_mb"],
        "peak_rss_process_mb": run["peak_rss_process_mb"],
        "methods": manifest["methods"],
        "counts_by_status": manifest["counts_by_status"],
    }


def _study_pairs(ctx, cfg, count: int):
    ws = ctx.workspace
    free = np.flatnonzero(ws.region.ravel() == ctx.region_label)
    return [
        draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, cfg.montecarlo.min_separation_m)
        for i in range(count)
    ]


def _time_pairs(ctx, pairs) -> tuple[float, float, dict[str, float]]:
    """Mean wall and CPU seconds per pair of the engine's `solve_pairs` over `pairs` (one
    core), and the wall seconds per pair of each stage."""
    stage_s = dict.fromkeys(STAGES, 0.0)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in solve_pairs(ctx, pairs, stage_s=stage_s):
        pass
    n = len(pairs)
    split = {stage: seconds / n for stage, seconds in stage_s.items()}
    return (time.perf_counter() - t0) / n, (time.process_time() - c0) / n, split


def test_bench_montecarlo_default_4000(benchmark, tmp_path):
    runs = []

    def one_round():
        runs.append(_montecarlo_cli(tmp_path / f"mc{len(runs)}", TRAJECTORIES))

    benchmark.pedantic(one_round, rounds=MAIN_ROUNDS, iterations=1)
    result = min(runs, key=lambda r: r["wall_s"])
    result["rounds_wall_s"] = [r["wall_s"] for r in runs]
    benchmark.extra_info.update({k: v for k, v in result.items() if k != "counts_by_status"})
    RESULTS["montecarlo"] = result


def test_bench_montecarlo_one_worker(benchmark, tmp_path):
    result = benchmark.pedantic(
        _montecarlo_cli, args=(tmp_path / "mc1", TRAJECTORIES, 1), rounds=1, iterations=1
    )
    benchmark.extra_info.update({k: v for k, v in result.items() if k != "counts_by_status"})
    RESULTS["one_worker"] = result


def test_bench_naive_spsolve_baseline(benchmark):
    cfg = load_config()
    ctx = build_context(cfg)
    for op in ctx.operators.values():
        op.factor  # noqa: B018 - factored before timing the engine's per-pair path
    pairs = _study_pairs(ctx, cfg, NAIVE_PAIRS)
    naive = naive_context(ctx)
    wall, cpu, _ = benchmark.pedantic(_time_pairs, args=(naive, pairs), rounds=1, iterations=1)
    fast_wall, fast_cpu, _ = _time_pairs(ctx, pairs * 4)
    result = {
        "sample_pairs": NAIVE_PAIRS,
        "naive_s_per_pair": wall,
        "naive_cpu_s_per_pair": cpu,
        "engine_s_per_pair_same_pairs": fast_wall,
        "engine_cpu_s_per_pair_same_pairs": fast_cpu,
        "per_pair_ratio": wall / fast_wall,
        "naive_extrapolated_4000_on_2_workers_s": TRAJECTORIES * wall / WORKERS,
    }
    benchmark.extra_info.update(result)
    RESULTS["naive"] = result


def test_bench_block_size(benchmark):
    """Time per right-hand side of the aware factor against the block size (default map)."""
    cfg = load_config()
    ctx = build_context(cfg)
    op = ctx.operators["aware"]
    # each pair's right-hand side: its start and goal point currents spread over their cells
    pairs = _study_pairs(ctx, cfg, BLOCK_RHS)
    sources = [op._pair_rhs(start, goal).reduced_source for start, goal in pairs]
    op.factor.solve_block(sources[:2])  # compiled and loaded before timing

    def sweep():
        rows = []
        for block in BLOCK_SIZES:
            t0, c0 = time.perf_counter(), time.process_time()
            for first in range(0, len(sources), block):
                op.factor.solve_block(sources[first : first + block])
            rows.append(
                {
                    "block_size": block,
                    "ms_per_rhs": 1e3 * (time.perf_counter() - t0) / len(sources),
                    "cpu_ms_per_rhs": 1e3 * (time.process_time() - c0) / len(sources),
                }
            )
        return rows

    rows = benchmark.pedantic(sweep, rounds=1, iterations=1)
    benchmark.extra_info["blocks"] = rows
    RESULTS["block_size"] = {
        "unknowns": op.nodes,
        "factor_l_entries": int(op.factor.Lx.size),
        "rows": rows,
    }


@pytest.mark.parametrize("resolution_m", sorted(GRID_PAIRS, reverse=True))
def test_bench_time_per_trajectory_vs_grid(benchmark, resolution_m):
    base = load_config()
    workspace = WorkspaceConfig.model_validate(
        {**base.workspace.model_dump(exclude_unset=True), "resolution_m": resolution_m}
    )
    cfg = base.model_copy(update={"workspace": workspace})

    def setup_map():
        t0 = time.perf_counter()
        ctx = build_context(cfg)
        for op in ctx.operators.values():
            op.factor  # noqa: B018 - the factor is part of the map set-up being timed
        return ctx, time.perf_counter() - t0

    ctx, setup_s = setup_map()
    pairs = _study_pairs(ctx, cfg, GRID_PAIRS[resolution_m])
    wall, cpu, split = benchmark.pedantic(_time_pairs, args=(ctx, pairs), rounds=1, iterations=1)
    ny, nx = ctx.workspace.shape
    result = {
        "resolution_m": resolution_m,
        "cells": nx * ny,
        "unknowns": ctx.operators["aware"].nodes,
        "factor_nnz": ctx.operators["aware"].factor_nnz,
        "map_setup_s": setup_s,
        "pairs": len(pairs),
        "ms_per_trajectory": 1e3 * wall,
        "cpu_ms_per_trajectory": 1e3 * cpu,
        "ms_per_trajectory_by_stage": {stage: 1e3 * t for stage, t in split.items()},
    }
    benchmark.extra_info.update(result)
    RESULTS.setdefault("grid", []).append(result)


#: Pairs of the default study whose streamlines are counted and timed by origin.
BUDGET_PAIRS = 200


def test_bench_streamline_budget(benchmark, monkeypatch):
    """Streamlines a pair by what traces them, their cost, and the floor they set.

    On the default map, one core: the chosen path of each planner, the fork check's near-best
    starts and its bisections (:mod:`hpfcan.planning.routes`), and the route spread's two edge
    paths; next to them the block solves' kernel. With every other stage free, these two alone
    give the least wall time 4000 pairs can take on 2 workers (perfect scaling, no start-up).
    """
    from hpfcan.pipeline import pair as pair_module
    from hpfcan.planning import potential, routes, start_circle

    cfg = load_config()
    ctx = build_context(cfg)
    for op in ctx.operators.values():
        op.factor  # noqa: B018 - factored before timing
    pairs = _study_pairs(ctx, cfg, BUDGET_PAIRS + 20)
    list(solve_pairs(ctx, pairs[:20]))  # compiled and loaded before timing
    counts: dict[str, int] = {}
    seconds: dict[str, float] = {}

    def timed(origin, function):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                seconds[origin] = seconds.get(origin, 0.0) + time.perf_counter() - t0
                counts[origin] = counts.get(origin, 0) + 1

        return wrapper

    for module, name, origin in (
        (pair_module, "trace_from_best_start", "chosen paths"),
        (routes, "trace_from_best_start", "fork check: near-best starts"),
        (routes, "trace_streamline", "fork check: bisections"),
        (start_circle, "trace_from_best_start", "route spread: arc edges"),
        (potential, "_solve_block", "block solves (kernel)"),
    ):
        monkeypatch.setattr(module, name, timed(origin, getattr(module, name)))

    def run():
        t0 = time.perf_counter()
        list(solve_pairs(ctx, pairs[20:]))
        return time.perf_counter() - t0

    wall = benchmark.pedantic(run, rounds=1, iterations=1)
    n = BUDGET_PAIRS
    rows = [
        {
            "origin": origin,
            "calls_per_pair": counts[origin] / n,
            "us_per_call": 1e6 * seconds[origin] / counts[origin],
            "ms_per_pair": 1e3 * seconds[origin] / n,
        }
        for origin in counts
    ]
    floor_ms = sum(row["ms_per_pair"] for row in rows)
    RESULTS["budget"] = {
        "pairs": n,
        "rows": rows,
        "ms_per_pair": 1e3 * wall / n,
        "floor_ms_per_pair": floor_ms,
        "floor_4000_on_2_workers_s": TRAJECTORIES * floor_ms / 1e3 / WORKERS,
    }
    benchmark.extra_info.update(RESULTS["budget"])


@pytest.mark.parametrize("trajectories", N_SCALING)
def test_bench_wall_vs_trajectories(benchmark, tmp_path, trajectories):
    result = benchmark.pedantic(
        _montecarlo_cli, args=(tmp_path / "mc", trajectories), rounds=1, iterations=1
    )
    benchmark.extra_info.update({k: v for k, v in result.items() if k != "counts_by_status"})
    RESULTS.setdefault("n_scaling", []).append(result)


def _split_cells(split: dict[str, float]) -> str:
    return " | ".join(f"{split.get(stage, 0.0):.2f}" for stage in (*STAGES, "tables", "other"))


def _fixed_cost(rows: list[dict]) -> tuple[float, float]:
    """Least-squares line ``wall = fixed + N x marginal`` through the runs: (fixed s, ms)."""
    n = np.array([row["trajectories"] for row in rows], dtype=float)
    wall = np.array([row["wall_s"] for row in rows])
    marginal, fixed = np.polyfit(n, wall, 1)
    return float(fixed), 1e3 * float(marginal)


def _markdown(results: dict) -> str:
    mc, naive = results["montecarlo"], results["naive"]
    ratio = naive["naive_extrapolated_4000_on_2_workers_s"] / mc["wall_s"]
    rounds = ", ".join(f"{t:.1f}" for t in mc["rounds_wall_s"])
    stage_header = " | ".join((*STAGES, "tables", "other"))
    lines = [
        "# Monte-Carlo benchmark (default scenario, 200 x 200 cells at 0.05 m)",
        "",
        f"- engine: `hpfcan montecarlo`, {mc['trajectories']} trajectories x "
        f"{len(mc['methods'])} methods ({', '.join(mc['methods'])}), {mc['workers']} workers: "
        f"**{mc['wall_s']:.1f} s wall end to end** (best of {rounds} s; "
        f"{mc['ms_per_trajectory_wall']:.2f} ms per trajectory; workers' CPU "
        f"{mc['worker_cpu_ms_per_trajectory']:.2f} ms per trajectory)",
        f"- peak memory: {mc['peak_rss_tree_mb']:.0f} MiB RSS summed over the process tree "
        f"(shared libraries counted once per process), largest process "
        f"{mc['peak_rss_process_mb']:.0f} MiB",
        f"- naive baseline (spsolve per pair, {naive['sample_pairs']} pairs timed): "
        f"{1e3 * naive['naive_s_per_pair']:.0f} ms per pair, extrapolated to "
        f"{TRAJECTORIES} pairs on {WORKERS} workers: "
        f"**{naive['naive_extrapolated_4000_on_2_workers_s']:.0f} s**",
        f"- **ratio naive / engine (end to end): {ratio:.1f}x**; per pair on one core, same "
        f"pairs: {1e3 * naive['naive_s_per_pair']:.0f} ms vs "
        f"{1e3 * naive['engine_s_per_pair_same_pairs']:.2f} ms ({naive['per_pair_ratio']:.0f}x)",
        "",
        "## Per-pair cost by stage (workers' wall ms per trajectory, inside the study)",
        "",
        "solve: both potentials (block solves and fields); trace: rho on S and both streamlines;"
        " metrics: resampling, SNR samples and metrics of every method; tables: the chunk's"
        " rows and frames; other: pair draws and the rest of the chunk; write: the main"
        " process writing the chunk files (overlapped with the workers).",
        "",
        f"| workers | wall [s] | {stage_header} | write | workers' CPU ms per trajectory |",
        "|---|---|" + "---|" * (len(STAGES) + 3) + "---|",
    ]
    for run in (results.get("one_worker"), mc):
        if run is None:
            continue
        lines.append(
            f"| {run['workers']} | {run['wall_s']:.2f} | "
            f"{_split_cells(run['worker_ms_per_trajectory_by_stage'])} | "
            f"{run['chunk_write_ms_per_trajectory']:.2f} | "
            f"{run['worker_cpu_ms_per_trajectory']:.2f} |"
        )
    if "one_worker" in results:
        one = results["one_worker"]
        lines += [
            "",
            f"Scaling 1 -> {mc['workers']} workers: {one['wall_s']:.1f} s -> {mc['wall_s']:.1f} s "
            f"(speed-up {one['wall_s'] / mc['wall_s']:.2f}x; workers' context set-up "
            f"{one['worker_context_s']:.2f} s vs {mc['worker_context_s']:.2f} s summed).",
        ]
    if "block_size" in results:
        block = results["block_size"]
        lines += [
            "",
            f"## Block size (aware factor, {block['unknowns']:,} unknowns, "
            f"{block['factor_l_entries']:,} entries in L, {BLOCK_RHS} point-source pairs)",
            "",
            "| block size | ms per right-hand side | CPU ms per right-hand side |",
            "|---|---|---|",
        ]
        for row in block["rows"]:
            lines.append(
                f"| {row['block_size']} | {row['ms_per_rhs']:.3f} | {row['cpu_ms_per_rhs']:.3f} |"
            )
    if "budget" in results:
        budget = results["budget"]
        lines += [
            "",
            f"## Streamlines and block solves a pair ({budget['pairs']} default pairs, one core)",
            "",
            "| traced or solved by | per pair | us each | ms per pair |",
            "|---|---|---|---|",
        ]
        for row in budget["rows"]:
            lines.append(
                f"| {row['origin']} | {row['calls_per_pair']:.2f} | {row['us_per_call']:.1f} | "
                f"{row['ms_per_pair']:.2f} |"
            )
        lines += [
            "",
            f"These take {budget['floor_ms_per_pair']:.2f} of the {budget['ms_per_pair']:.2f} ms"
            f" a pair: with every other stage free and no start-up, {TRAJECTORIES} pairs on "
            f"{WORKERS} workers would still take **{budget['floor_4000_on_2_workers_s']:.1f} s**.",
        ]
    lines += [
        "",
        "## Time per trajectory against the grid (one core)",
        "",
        "| resolution [m] | cells | unknowns | factor nnz | map set-up [s] | pairs "
        f"| ms per trajectory | CPU ms per trajectory | {' | '.join(STAGES)} |",
        "|---|---|---|---|---|---|---|---|" + "---|" * len(STAGES),
    ]
    for row in results.get("grid", []):
        split = row["ms_per_trajectory_by_stage"]
        lines.append(
            f"| {row['resolution_m']:g} | {row['cells']:,} | {row['unknowns']:,} | "
            f"{row['factor_nnz']:,} | {row['map_setup_s']:.2f} | {row['pairs']} | "
            f"{row['ms_per_trajectory']:.2f} | {row['cpu_ms_per_trajectory']:.2f} | "
            + " | ".join(f"{split[stage]:.2f}" for stage in STAGES)
            + " |"
        )
    n_rows = sorted([*results.get("n_scaling", []), mc], key=lambda r: r["trajectories"])
    lines += [
        "",
        f"## Wall time against N ({WORKERS} workers, end to end)",
        "",
        "| trajectories | wall [s] | ms per trajectory | workers' CPU ms per trajectory |",
        "|---|---|---|---|",
    ]
    for row in n_rows:
        lines.append(
            f"| {row['trajectories']} | {row['wall_s']:.2f} | {row['ms_per_trajectory_wall']:.2f}"
            f" | {row['worker_cpu_ms_per_trajectory']:.2f} |"
        )
    if len(n_rows) >= 2:
        fixed, marginal = _fixed_cost(n_rows)
        lines += [
            "",
            f"Line through these runs: **fixed start-up {fixed:.2f} s** (interpreter, imports, "
            f"worker start, map set-up, final merge) + **{marginal:.2f} ms per trajectory**.",
        ]
    return "\n".join(lines) + "\n"


def test_bench_write_report(benchmark, capsys):
    """Write bench/out/montecarlo.{json,md} and print the summary (needs the tests above)."""
    if "montecarlo" not in RESULTS or "naive" not in RESULTS:
        pytest.skip("run the whole module: the report needs the engine and the naive timings")
    text = benchmark.pedantic(_markdown, args=(RESULTS,), rounds=1, iterations=1)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "montecarlo.json").write_text(json.dumps(RESULTS, indent=2) + "\n")
    (OUT_DIR / "montecarlo.md").write_text(text)
    with capsys.disabled():
        print("\n" + text)
