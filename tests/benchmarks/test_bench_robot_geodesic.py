"""Per-pair cost of the extra methods on the shipped scenario (run by `make bench`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hpfcan.methods.aware_robot import run_robot_on_planner
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.geodesic import geodesic_path
from hpfcan.scenario.config import load_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module")
def cluttered():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)


def test_bench_robot_run(benchmark, cluttered):
    ctx, pair = cluttered
    run = benchmark(run_robot_on_planner, ctx, pair.planners["aware"], pair.start_m, pair.goal_m)
    assert run.status == "reached"


def test_bench_geodesic(benchmark, cluttered):
    ctx, pair = cluttered
    path = benchmark(geodesic_path, ctx, pair.start_m, pair.goal_m)
    assert path.status == "reached"
