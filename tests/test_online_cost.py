"""The cheaper aware_online drives the paths of the reference (every re-plan re-predicted by
the original algebra and factored anew, tests/online_reference.py): same statuses, paths to
1e-9 m, the same metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hpfcan.methods  # noqa: F401  (registers the extra methods)
from hpfcan.methods.csi import csi_state
from hpfcan.methods.csi_online import solve_aware_online
from hpfcan.pipeline import build_context
from hpfcan.radio.prediction import _FFT_MIN_POINTS, fit_predictor
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.study.tasks import draw_pair
from tests.online_reference import reference_mean, reference_online

ROOT = Path(__file__).resolve().parents[1]
#: Paths agree to this [m] (the solves agree to their 1e-12 residual: ~1e-13 m measured).
PATH_ATOL_M = 1e-9


def _context(path: str, count: int, **csi):
    data = load_config(ROOT / path).to_dict()
    data["csi"] = {
        "measurements": count,
        "noise_db": 2.0,
        "methods": ["aware_online"],
        **csi,
    }
    return build_context(parse_config(data))


def _pairs(ctx, count: int):
    free = np.flatnonzero((ctx.workspace.region == ctx.region_label).ravel())
    mc = ctx.cfg.montecarlo
    nx, h = ctx.workspace.shape[1], ctx.workspace.resolution_m
    return [draw_pair(free, nx, h, ctx.cfg.seed, i, mc.min_separation_m) for i in range(count)]


def _assert_same_runs(ctx, pairs) -> dict:
    """Every pair the same as the reference; the work the fast code did, summed."""
    done = {"replans": 0, "cg_iterations": 0, "factors": 0}
    for start, goal in pairs:
        result, run = solve_aware_online(ctx, None, start, goal)
        expected, xy, replans = reference_online(ctx, start, goal)
        assert result.status == expected.status
        for ours, theirs in ((run.xy_m, xy), (result.xy_m, expected.xy_m)):  # raw, sampled
            assert ours.shape == theirs.shape
            assert np.max(np.abs(ours - theirs)) < PATH_ATOL_M
        np.testing.assert_allclose(run.replan_xy_m, replans, rtol=0, atol=PATH_ATOL_M)
        for name, value in expected.metrics.items():
            assert result.metrics[name] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True)
        done["replans"] += run.replans
        done["cg_iterations"] += run.cg_iterations
        done["factors"] += run.factors
    return done


@pytest.mark.parametrize("count", [10, 60])
def test_mean_map_is_the_original_algebra(count):
    """The direct kernel sum (few measurements on cell centres) and the FFT (many) give the
    original mean map, with online measurements off the cell centres."""
    ctx = _context("configs/smoke.yaml", count)
    state = csi_state(ctx)
    rng = np.random.default_rng(5)
    off_grid = rng.uniform([0.2, 0.2], [1.4, 2.8], size=(7, 2))
    measurements = state.prior.extended(off_grid, rng.normal(10.0, 3.0, 7))
    predictor = fit_predictor(state.site, measurements)
    assert (len(predictor._measured_cells()[2]) > _FFT_MIN_POINTS) == (count > _FFT_MIN_POINTS)
    mean = predictor.predict_grid(with_std=False).mean_snr_db
    expected = reference_mean(predictor)
    inside = ctx.workspace.region == ctx.region_label
    assert np.array_equal(np.isnan(mean), np.isnan(expected))
    np.testing.assert_allclose(mean[inside], expected[inside], rtol=0, atol=1e-10)


@pytest.mark.parametrize("count", [10, 30, 100])
def test_aware_online_matches_the_reference_on_the_smoke_room(count):
    ctx = _context("configs/smoke.yaml", count, measure_every_m=0.2, replan_every_m=0.5)
    done = _assert_same_runs(ctx, _pairs(ctx, 4))
    assert done["replans"] >= 8  # the comparison covers re-plans, not just first plans
    assert done["cg_iterations"] > 0  # re-plans by iteration on an earlier factor
    assert done["factors"] > 0 or count == 100  # and new factors on its ordering (few counts)


@pytest.mark.slow
@pytest.mark.parametrize("config", ["configs/paper-cluttered.yaml", "configs/paper-winner.yaml"])
@pytest.mark.parametrize("count", [10, 100, 1000])
def test_aware_online_matches_the_reference_on_the_study_rooms(config, count):
    """The partial-CSI study's rooms and counts (2 dB noise, measure every 0.25 m, re-plan
    every 2 m), three Monte-Carlo pairs each."""
    ctx = _context(config, count, measure_every_m=0.25, replan_every_m=2.0)
    done = _assert_same_runs(ctx, _pairs(ctx, 3))
    assert done["replans"] >= 3
