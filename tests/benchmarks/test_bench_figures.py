"""Cost of the `hpfcan solve` figures against the rest of a solve (run by `make bench`).

The figures' target is under a third of a solve's time. The machine running the benchmarks
is shared, so the report compares CPU times (``time.process_time``) of one process: the
pipeline (context, pair, tables) against the five PNG figures.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from hpfcan.methods import available_extra_methods
from hpfcan.output.tables import candidates_frame
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import load_config
from hpfcan.study.solve import _write_figures

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module")
def solved():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    cpu0 = time.process_time()
    ctx = build_context(cfg)
    pair = solve_pair(
        ctx,
        cfg.agent.start_m,
        cfg.agent.goal_m,
        with_candidates=True,
        extra_methods=available_extra_methods(),
    )
    candidates = candidates_frame(ctx, pair)
    return ctx, pair, candidates, time.process_time() - cpu0


@pytest.mark.parametrize("formats", [("png",), ("png", "pdf")], ids=["png", "png+pdf"])
def test_bench_solve_figures(benchmark, solved, tmp_path, formats):
    ctx, pair, candidates, pipeline_cpu_s = solved
    cpu = []

    def draw():
        cpu0 = time.process_time()
        _write_figures(ctx, pair, candidates, tmp_path / "figures", formats)
        cpu.append(time.process_time() - cpu0)

    benchmark.pedantic(draw, rounds=3, iterations=1, warmup_rounds=1)
    figures_cpu_s = min(cpu)
    benchmark.extra_info.update(
        figures_cpu_s=figures_cpu_s,
        pipeline_cpu_s=pipeline_cpu_s,
        figure_share_of_pipeline_plus_figures=figures_cpu_s / (figures_cpu_s + pipeline_cpu_s),
    )
    written = sorted(p.suffix for p in (tmp_path / "figures").iterdir())
    assert set(written) == {f".{suffix}" for suffix in formats}
