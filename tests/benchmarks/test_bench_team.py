"""Cost of one multi-robot draw against the number of robots K (run by `make bench`).

Every K solves the same fixed draws of the multi-robot study's room (the default room at
0.1 m): each robot planned alone (blind, aware), the coupled best-response rounds, and both
precoders along the joint trajectories. Written to ``bench/out/team.md`` (also printed).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from hpfcan.pipeline import build_context
from hpfcan.scenario.config import AgentConfig, load_config
from hpfcan.study.tasks import draw_pair
from hpfcan.team.solve import solve_team

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "bench" / "out"
DRAWS = 4
RESULTS: dict[int, dict[str, float]] = {}


@pytest.fixture(scope="module")
def room():
    cfg = load_config(ROOT / "experiments" / "multi-robot" / "config.yaml")
    ctx = build_context(cfg)
    free = np.flatnonzero((ctx.workspace.region == ctx.region_label).ravel())
    return cfg, ctx, free


def _robots(cfg, ctx, free, draw: int, k: int):
    ws = ctx.workspace
    pairs = [
        draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, draw, 1.0, agent=j)
        for j in range(k)
    ]
    return [
        (f"robot{j + 1}", AgentConfig(start_m=tuple(s), goal_m=tuple(g)))
        for j, (s, g) in enumerate(pairs)
    ]


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_bench_team_draw(benchmark, room, k):
    cfg, ctx, free = room
    teams = [_robots(cfg, ctx, free, draw, k) for draw in range(DRAWS)]
    solve_team(ctx, teams[0])  # compile and warm up

    def all_draws():
        split = np.zeros(3)
        cpu = time.process_time()
        for robots in teams:
            timings = solve_team(ctx, robots).timings_s
            split += [timings["independent_s"], timings["coupled_s"], timings["evaluation_s"]]
        return split / len(teams), (time.process_time() - cpu) / len(teams)

    split, cpu = benchmark.pedantic(all_draws, rounds=2, iterations=1)
    RESULTS[k] = {
        "wall_s_per_draw": benchmark.stats.stats.min / DRAWS,
        "cpu_s_per_draw": cpu,
        "independent_s": split[0],
        "coupled_s": split[1],
        "evaluation_s": split[2],
    }


def test_bench_team_write_report(benchmark, capsys):
    """Write bench/out/team.md (needs the K sweep above)."""
    benchmark(lambda: None)
    if not RESULTS:
        pytest.skip("run the K sweep first")
    lines = [
        "# Multi-robot draw cost against K (default room at 0.1 m, one core)",
        "",
        "| K | wall per draw [s] | CPU per draw [s] | alone (blind, aware) [s] | coupled [s] "
        "| joint evaluation [s] |",
        "|---|---|---|---|---|---|",
    ]
    for k, r in sorted(RESULTS.items()):
        lines.append(
            f"| {k} | {r['wall_s_per_draw']:.3f} | {r['cpu_s_per_draw']:.3f} | "
            f"{r['independent_s']:.3f} | {r['coupled_s']:.3f} | {r['evaluation_s']:.3f} |"
        )
    text = "\n".join(lines) + "\n"
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "team.md").write_text(text)
    with capsys.disabled():
        print("\n" + text)
