"""End to end on the shipped scenarios: what the paper claims for Fig. 3 must hold here."""

from __future__ import annotations

import numpy as np
import pytest

from hpfcan.pipeline import METHODS, build_context, solve_pair
from hpfcan.scenario.config import load_config
from tests.conftest import CONFIGS


@pytest.fixture(scope="module")
def paper_pair():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, with_candidates=True)


def test_aware_path_beats_blind_on_the_shipped_scenario(paper_pair):
    _, pair = paper_pair
    aware, blind = pair.methods["aware"].metrics, pair.methods["blind"].metrics
    assert pair.methods["aware"].status == pair.methods["blind"].status == "reached"
    assert aware["mean_snr_db"] > blind["mean_snr_db"] + 3.0
    assert aware["dcz_fraction"] < blind["dcz_fraction"]
    assert aware["upsilon"] < blind["upsilon"]
    # the aware path pays for its SNR with length
    assert aware["length_m"] > blind["length_m"]


def test_methods_share_paths_and_zf_adds_array_gain(paper_pair):
    _, pair = paper_pair
    assert set(pair.methods) == set(METHODS)
    for planner in ("aware", "blind"):
        ref, zf = pair.methods[planner], pair.methods[f"{planner}_zf"]
        assert np.array_equal(ref.xy_m, zf.xy_m)
        assert np.allclose(zf.snr_db - ref.snr_db, 10 * np.log10(4))
        assert zf.metrics["dcz_fraction"] <= ref.metrics["dcz_fraction"]


def test_samples_are_spaced_as_configured(paper_pair):
    ctx, pair = paper_pair
    spacing = ctx.cfg.planner.sample_spacing_m
    for result in pair.methods.values():
        steps = np.diff(result.s_m)
        assert np.allclose(steps[:-1], spacing)
        assert 0 < steps[-1] <= spacing + 1e-12
        assert result.in_dcz.dtype == bool
        assert np.array_equal(result.in_dcz, result.snr_db <= ctx.cfg.planner.dcz_threshold_db)


def test_chosen_start_maximises_rho(paper_pair):
    _, pair = paper_pair
    for result in pair.planners.values():
        rho = result.circle.rho
        assert result.trajectory.rho_start == np.nanmax(rho)
        assert len(result.candidates) == len(rho)


def test_same_seed_same_result():
    cfg = load_config(CONFIGS / "smoke.yaml")
    a = solve_pair(build_context(cfg), cfg.agent.start_m, cfg.agent.goal_m)
    b = solve_pair(build_context(cfg), cfg.agent.start_m, cfg.agent.goal_m)
    for method in a.methods:
        assert np.array_equal(a.methods[method].snr_db, b.methods[method].snr_db)
