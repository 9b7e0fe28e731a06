"""Per-pair cost of the near-field start circle and the accuracy check (issue 9), before/after.

`make bench` writes ``bench/out/start_circle.json`` and ``.md`` (also printed): the CPU time
per :func:`~hpfcan.pipeline.pair.solve_pair` on the same pairs of the default scenario, one
core, at the default grid and at 0.025 m, for

- before: :mod:`.grid_snapped_baseline` (single-cell source, no accuracy check, rho on S
  from the plain lattice field), and
- after: the current code (bilinear point sources, the a-posteriori check, rho on S with the
  singular part exact).

Both share one factor per map; the pairs are timed interleaved, best of three rounds.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

import hpfcan.pipeline.pair as pair_module
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import WorkspaceConfig, load_config
from hpfcan.study.tasks import draw_pair

from .grid_snapped_baseline import grid_snapped_context, grid_snapped_start_circle

OUT_DIR = Path(__file__).resolve().parents[2] / "bench" / "out"
PAIRS = {0.05: 60, 0.025: 20}
ROUNDS = 3
RESULTS: dict = {}


def _cpu_per_pair(ctx, pairs) -> float:
    c0 = time.process_time()
    for start, goal in pairs:
        solve_pair(ctx, start, goal)
    return (time.process_time() - c0) / len(pairs)


@pytest.mark.parametrize("resolution_m", sorted(PAIRS, reverse=True))
def test_bench_start_circle_per_pair(benchmark, monkeypatch, resolution_m):
    base = load_config()
    workspace = WorkspaceConfig.model_validate(
        {**base.workspace.model_dump(), "resolution_m": resolution_m}
    )
    cfg = base.model_copy(update={"workspace": workspace})
    ctx = build_context(cfg)
    for op in ctx.operators.values():
        op.factor, op.error_gain  # noqa: B018 - map-level work, outside the per-pair timing
    before_ctx = grid_snapped_context(ctx)
    ws = ctx.workspace
    free = np.flatnonzero(ws.region.ravel() == ctx.region_label)
    pairs = [
        draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, cfg.montecarlo.min_separation_m)
        for i in range(PAIRS[resolution_m])
    ]
    new_sampler = pair_module.sample_start_circle

    def both():
        times = {"before": [], "after": []}
        for _ in range(ROUNDS):
            monkeypatch.setattr(pair_module, "sample_start_circle", grid_snapped_start_circle)
            times["before"].append(_cpu_per_pair(before_ctx, pairs))
            monkeypatch.setattr(pair_module, "sample_start_circle", new_sampler)
            times["after"].append(_cpu_per_pair(ctx, pairs))
        return {k: min(v) for k, v in times.items()}

    solve_pair(ctx, *pairs[0])  # compile the kernels outside the timing
    monkeypatch.setattr(pair_module, "sample_start_circle", grid_snapped_start_circle)
    solve_pair(before_ctx, *pairs[0])
    best = benchmark.pedantic(both, rounds=1, iterations=1)
    result = {
        "resolution_m": resolution_m,
        "unknowns": ctx.operators["aware"].nodes,
        "pairs": len(pairs),
        "before_cpu_ms_per_pair": 1e3 * best["before"],
        "after_cpu_ms_per_pair": 1e3 * best["after"],
        "ratio": best["after"] / best["before"],
    }
    benchmark.extra_info.update(result)
    RESULTS.setdefault("grid", []).append(result)


def test_bench_start_circle_report(benchmark, capsys):
    """Write bench/out/start_circle.{json,md} (needs the timings above)."""
    if not RESULTS.get("grid"):
        pytest.skip("run the whole module: the report needs the timings")
    lines = [
        "# Start circle and accuracy check: per-pair cost before / after (issue 9)",
        "",
        "Default scenario, same pairs, one core, CPU time per solve_pair (best of "
        f"{ROUNDS} interleaved rounds).",
        "",
        "| resolution [m] | unknowns | pairs | before [ms] | after [ms] | after / before |",
        "|---|---|---|---|---|---|",
    ]
    for row in RESULTS["grid"]:
        lines.append(
            f"| {row['resolution_m']:g} | {row['unknowns']:,} | {row['pairs']} | "
            f"{row['before_cpu_ms_per_pair']:.2f} | {row['after_cpu_ms_per_pair']:.2f} | "
            f"{row['ratio']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "start_circle.json").write_text(json.dumps(RESULTS, indent=2))
    (OUT_DIR / "start_circle.md").write_text(text)
    with capsys.disabled():
        print("\n" + text)
