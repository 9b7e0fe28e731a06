"""Measurements behind the paper's propositions (`hpfcan.planning.analysis`)."""

from __future__ import annotations

import numpy as np
import pytest

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import (
    _directed_hausdorff_sq,
    dcz_exit,
    hausdorff_m,
    rho_variation,
    upsilon_phi_integral,
)
from hpfcan.scenario.config import load_config
from hpfcan.scenario.gallery import scenario
from tests.conftest import CONFIGS

#: integral ds/gamma and integral dphi/rho are equal in the continuum; on the traced polyline
#: with bilinear phi they agree to the trapezoid error, measured at 2e-3 relative here.
UPSILON_IDENTITY_RTOL = 5e-3


@pytest.fixture(scope="module")
def paper_pair():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    ctx = build_context(cfg)
    return solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)


@pytest.mark.parametrize("planner", ["blind", "aware"])
def test_upsilon_identity_along_streamlines(paper_pair, planner):
    result = paper_pair.planners[planner]
    by_length, by_potential = upsilon_phi_integral(result.field, result.trajectory.xy_m)
    assert by_potential == pytest.approx(by_length, rel=UPSILON_IDENTITY_RTOL)


def test_rho_is_not_constant_on_the_paper_paths(paper_pair):
    """Proposition 1 fails: rho varies by more than a factor of 10 along both paths."""
    for result in paper_pair.planners.values():
        variation = rho_variation(result.field, result.trajectory.xy_m)
        assert variation.ratio_max_min > 10


def test_rho_is_constant_in_a_one_cell_corridor():
    """A 1-D current: all flux passes every cross-section, so rho = gamma |grad phi| = Q."""
    walls = [
        {"shape": "rectangle", "min_m": [0.0, 0.0], "max_m": [4.0, 0.2], "loss_db": 0},
        {"shape": "rectangle", "min_m": [0.0, 0.3], "max_m": [4.0, 0.4], "loss_db": 0},
    ]
    # the BS 3.25 m from the corridor's axis, on the far wall of a (free, unreached) hall
    cfg = scenario(
        size_m=(4.0, 3.5),
        resolution_m=0.1,
        obstacles=walls,
        start_m=(0.25, 0.25),
        goal_m=(3.75, 0.25),
        bs_m=(2.0, 3.5),
        planner={"start_radius_m": 0.1},
    )
    ctx = build_context(cfg)
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    for result in pair.planners.values():
        assert result.trajectory.status == "reached"
        variation = rho_variation(result.field, result.trajectory.xy_m, 0.1, 0.9)
        # gamma varies along the corridor (distance to the BS); the cell-centre gamma against
        # the harmonic-mean face conductance differs by O(h) only
        assert variation.ratio_max_min < 1.05


def test_dcz_exit_and_hausdorff():
    s = np.arange(8) * 0.5
    exits = dcz_exit(s, np.array([1, 1, 0, 1, 0, 0, 0, 0], dtype=bool))
    assert exits == {
        "starts_in_dcz": True,
        "first_exit_m": 1.0,
        "final_exit_m": 2.0,
        "reentries": 1,
    }
    assert np.isnan(dcz_exit(s, np.ones(8, dtype=bool))["final_exit_m"])
    assert dcz_exit(s, np.zeros(8, dtype=bool))["final_exit_m"] == 0.0
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert hausdorff_m(a, a + [0.0, 0.3]) == pytest.approx(0.3)


def test_hausdorff_matches_the_brute_force_definition():
    """The early-break scan is exact: max over each set of the distance to the other set."""
    rng = np.random.default_rng(7)
    walks = [
        (np.cumsum(rng.normal(size=(n, 2)), axis=0), np.cumsum(rng.normal(size=(m, 2)), axis=0))
        for n, m in ((1, 1), (3, 40), (200, 150), (400, 7))
    ]
    # two paths along one route, sampled differently (the grid study's case)
    t, u = np.linspace(0, 6, 500), np.linspace(0, 6, 1100)
    route = (
        np.column_stack([t, np.sin(t)]),
        np.column_stack([u, np.sin(u) + 0.02 * np.cos(3 * u)]),
    )
    # a sparse and a dense sampling of two parallel lines: each nearest point lies far ahead
    sparse = np.column_stack([np.linspace(0, 1, 11), np.zeros(11)])
    dense = np.column_stack([np.linspace(0, 1, 1001), np.full(1001, 0.01)])
    for a, b in [*walks, route, route[::-1], (sparse, dense), (dense, sparse)]:
        d = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
        assert hausdorff_m(a, b) == pytest.approx(max(d.min(axis=1).max(), d.min(axis=0).max()))
        # each direction by itself (the scan's early break and its moving origin)
        assert np.sqrt(_directed_hausdorff_sq(a, b, 0.0)) == pytest.approx(d.min(axis=1).max())
        assert np.sqrt(_directed_hausdorff_sq(b, a, 0.0)) == pytest.approx(d.min(axis=0).max())
        assert hausdorff_m(a, b) == hausdorff_m(b, a)
        # with a floor: the floor when H is not above it, else H bit for bit
        exact = hausdorff_m(a, b)
        for floor in (0.5 * exact, exact, 2 * exact):
            expected = exact if exact > floor else floor
            assert hausdorff_m(a, b, at_least_m=floor) == expected
