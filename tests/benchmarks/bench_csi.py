"""Partial-CSI costs on the default room (10 m x 10 m at 0.05 m): the prediction (fit, mean
and std on the 40,000-cell grid) against the measurement count, one re-plan of aware_online
(re-fit, new mean map, new operator, solved on a new factor or by conjugate gradients on the
prior map's factor, trace), the per-pair cost of aware_predicted and aware_online, and one
aware_online pair against the reference that re-predicts by the original algebra and
factors every re-plan (tests/online_reference.py). Run by `make bench`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import hpfcan.methods  # noqa: F401  (registers the extra methods)
from hpfcan.methods.csi import csi_state, predicted_operator
from hpfcan.methods.csi_online import _replan as replan
from hpfcan.methods.csi_online import solve_aware_online
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.preconditioned import solve_on_factor
from hpfcan.radio.prediction import fit_predictor
from hpfcan.scenario.config import load_config, parse_config
from tests.online_reference import reference_online

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module")
def room():
    return build_context(load_config(CONFIGS / "paper-cluttered.yaml"))


def _with_csi(ctx, count: int):
    data = ctx.cfg.to_dict()
    data["csi"] = {"measurements": count, "noise_db": 2.0, "replan_every_m": 2.0}
    return dataclasses.replace(ctx, cfg=parse_config(data))


@pytest.mark.parametrize("count", [10, 100, 1000])
def test_bench_prediction(benchmark, room, count):
    ctx = _with_csi(room, count)
    state = csi_state(ctx)

    def predict():
        return fit_predictor(state.site, state.prior).predict_grid(with_std=True)

    prediction = benchmark.pedantic(predict, rounds=2, iterations=1)
    assert np.isfinite(prediction.std_snr_db[ctx.workspace.region == ctx.region_label]).all()


@pytest.mark.parametrize("solver", ["factor", "iterate"])
@pytest.mark.parametrize("count", [10, 1000])
def test_bench_one_replan(benchmark, room, count, solver):
    """What one re-plan of aware_online costs: new prediction, new operator, its potential
    (a new factor, or conjugate gradients on the prior map's factor), rho on S and the path."""
    ctx = _with_csi(room, count)
    state = csi_state(ctx)
    prior = state.operator("aware_predicted")
    extra = state.prior.extended([[3.0, 8.5], [3.2, 8.6]], [state.prior.snr_db.max()] * 2)
    position, goal = np.array([1.0, 9.0]), np.array([9.0, 9.0])

    def one_replan():
        mean = fit_predictor(state.site, extra).predict_grid(with_std=False).mean_snr_db
        operator = predicted_operator(ctx, mean, "aware_online", factor=solver == "factor")
        if solver == "iterate":
            operator = solve_on_factor(operator, prior)
        field = operator.solve(position, goal)
        return replan(ctx, field, position, goal, np.array([1.0, 0.0])), field

    path, field = benchmark.pedantic(one_replan, rounds=3, iterations=1)
    assert path.status == "reached" and field.error_estimate <= 1e-6


@pytest.mark.parametrize("method", ["aware_predicted", "aware_online"])
def test_bench_per_pair(benchmark, room, method):
    ctx = _with_csi(room, 100)
    state = csi_state(ctx)
    state.operator("aware_predicted")  # the map-level part, shared by every pair
    pair = solve_pair(ctx, (1.0, 9.0), (9.0, 9.0))
    solve = hpfcan.methods.EXTRA_METHODS[method].solve
    if method == "aware_online":
        assert solve is solve_aware_online
    result, _ = benchmark.pedantic(
        solve, args=(ctx, pair.planners, pair.start_m, pair.goal_m), rounds=2, iterations=1
    )
    assert result.status == "reached"


@pytest.mark.parametrize("way", ["method", "reference"])
@pytest.mark.parametrize("count", [10, 100, 1000])
def test_bench_online_pair_against_reference(benchmark, room, count, way):
    """One aware_online pair across the room (about four re-plans), the method's way and the
    reference's; the method drives the reference's path."""
    ctx = _with_csi(room, count)
    csi_state(ctx).operator("aware_predicted")  # the map-level part, shared by every pair
    start, goal = (1.0, 9.0), (9.0, 1.5)
    if way == "method":
        result, run = benchmark.pedantic(
            solve_aware_online, args=(ctx, None, start, goal), rounds=2, iterations=1
        )
        expected, _, _ = reference_online(ctx, start, goal)
        assert result.status == expected.status and result.xy_m.shape == expected.xy_m.shape
        assert np.max(np.abs(result.xy_m - expected.xy_m)) < 1e-9 and run.replans >= 2
    else:
        expected, _, replans = benchmark.pedantic(
            reference_online, args=(ctx, start, goal), rounds=2, iterations=1
        )
        assert expected.status == "reached" and len(replans) >= 2
