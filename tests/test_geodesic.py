"""The optimal-Upsilon geodesic and the Upsilon line integral, against known optima."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import hpfcan.methods  # noqa: F401 - registers the geodesic method
from hpfcan.pipeline import build_context, evaluate_path, solve_pair
from hpfcan.pipeline.metrics import path_metrics
from hpfcan.planning.geodesic import eikonal_speed, geodesic_path, solve_travel_time, trace_geodesic
from hpfcan.scenario.config import load_config

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
H = 0.05
#: Second-order fast marching from an exact 4-cell source disc: about 0.2 % on a 4.6 m segment
#: at h = 0.05 m (measured 0.14 %); a first-order or wrongly scaled march is off by > 1 %.
STRAIGHT_RTOL = 5e-3
#: The wall detour passes two corner singularities of T, where fast marching is first order,
#: and the discrete hops around them: measured +0.9 % on T and +1.8 % on the path length.
DETOUR_T_RTOL = 0.015
DETOUR_LENGTH_RTOL = 0.025
#: A speed step (the fast lane) is resolved to first order in h: T measured within 0.05 %,
#: the line integral of the traced path within 0.8 % of the Snell optimum.
LANE_T_RTOL = 0.01
LANE_PATH_RTOL = 0.02
#: The trapezoidal error on 0.05 m samples equals its leading term ds^2/12 (f'(L) - f'(0))
#: up to O(ds^4) (about 1 % of it here).
TRAPEZOID_LEADING_RTOL = 0.05
#: On the shipped map the march (refined grid, the metrics' own SNR interpolation) and the
#: line integral along the traced path agree to 0.1 % (eta) and 0.06 % (gamma); two
#: near-optimal paths of the two metrics are compared at the same tolerance.
GEODESIC_MAP_RTOL = 0.01
#: Random pairs of the shipped scenario on which the geodesic must match or beat the aware
#: path (over 583 pairs the worst ratio measured was 0.994, i.e. 0.6 % above it).
RANDOM_PAIRS = 12


def _room(nx=100, ny=80):
    x = (np.arange(nx) + 0.5) * H
    y = (np.arange(ny) + 0.5) * H
    xx, yy = np.meshgrid(x, y)
    return xx, yy, np.ones((ny, nx), dtype=bool)


def _length(xy):
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


def _cost_integral(xy, speed):
    mid = 0.5 * (xy[1:] + xy[:-1])
    cost = 1.0 / speed[(mid[:, 1] / H).astype(int), (mid[:, 0] / H).astype(int)]
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T) * cost))


def _goal_value(T, goal):
    return float(T.value[int(goal[1] / H), int(goal[0] / H)])


def test_uniform_metric_gives_the_straight_segment():
    _, _, free = _room()
    start, goal = np.array([0.5, 0.5]), np.array([4.2, 3.3])
    T = solve_travel_time(np.ones(free.shape), free, H, start)
    xy, status = trace_geodesic(T, start, goal, H / 4, 1.5 * H, 100.0)
    assert status == "reached"
    np.testing.assert_allclose(xy[0], start)
    np.testing.assert_allclose(xy[-1], goal)
    direction = (goal - start) / np.linalg.norm(goal - start)
    normal = np.array([-direction[1], direction[0]])
    assert np.max(np.abs((xy - start) @ normal)) < 0.5 * H
    distance = float(np.linalg.norm(goal - start))
    assert _length(xy) == pytest.approx(distance, rel=STRAIGHT_RTOL)
    assert _goal_value(T, goal) == pytest.approx(distance, rel=STRAIGHT_RTOL)


def test_wall_gives_the_known_detour_around_its_end():
    xx, yy, free = _room()
    wall = (xx > 2.4) & (xx < 2.6) & (yy < 3.0)
    free &= ~wall
    start, goal = np.array([1.0, 1.0]), np.array([4.0, 1.0])
    T = solve_travel_time(np.ones(free.shape), free, H, start)
    xy, status = trace_geodesic(T, start, goal, H / 4, 1.5 * H, 100.0)
    assert status == "reached"
    # the optimum runs straight to the wall's top corners, across the top, straight down
    optimum = 2 * math.hypot(2.4 - 1.0, 3.0 - 1.0) + 0.2
    assert _goal_value(T, goal) == pytest.approx(optimum, rel=DETOUR_T_RTOL)
    assert _length(xy) == pytest.approx(optimum, rel=DETOUR_LENGTH_RTOL)
    iy = np.clip((xy[:, 1] / H).astype(int), 0, free.shape[0] - 1)
    ix = np.clip((xy[:, 0] / H).astype(int), 0, free.shape[1] - 1)
    assert np.all(free[iy, ix])
    assert xy[np.argmin(np.abs(xy[:, 0] - 2.5)), 1] >= 3.0


def test_fast_lane_gives_the_snell_optimum():
    xx, yy, free = _room()
    lane_speed = 4.0
    speed = np.where((yy > 2.0) & (yy < 2.5), lane_speed, 1.0)
    start, goal = np.array([0.5, 1.0]), np.array([4.5, 1.0])
    T = solve_travel_time(speed, free, H, start)
    xy, status = trace_geodesic(T, start, goal, H / 4, 1.5 * H, 100.0)
    assert status == "reached"
    # enter the lane at the critical angle (sin a = 1 / lane_speed), ride it, leave it
    angle = math.asin(1.0 / lane_speed)
    rise = 2.0 - 1.0
    optimum = 2 * rise / math.cos(angle) + (4.0 - 2 * rise * math.tan(angle)) / lane_speed
    assert optimum < 0.75 * 4.0  # the detour is much better than the straight segment
    assert _goal_value(T, goal) == pytest.approx(optimum, rel=LANE_T_RTOL)
    assert _cost_integral(xy, speed) == pytest.approx(optimum, rel=LANE_PATH_RTOL)
    assert np.max(xy[:, 1]) > 2.0


def test_upsilon_line_integral_matches_the_closed_form():
    # eta(x) = a + b x along a straight path: integral dx / eta = ln((a + b L) / a) / b
    a, b, length = 0.4, 1.3, 6.0
    s = np.linspace(0.0, length, int(length / 0.05) + 1)
    eta = a + b * s
    snr_db = 10 * np.log10(2.0**eta - 1.0)
    metrics = path_metrics(s, snr_db, dcz_threshold_db=0.0)
    exact = math.log((a + b * length) / a) / b
    # the trapezoidal rule's leading error term: ds^2 / 12 (f'(L) - f'(0)), f = 1 / eta
    ds = s[1] - s[0]
    leading = ds**2 / 12 * (-b / (a + b * length) ** 2 + b / a**2)
    assert metrics["upsilon"] - exact == pytest.approx(leading, rel=TRAPEZOID_LEADING_RTOL)
    assert metrics["length_m"] == pytest.approx(length)


def test_upsilon_gamma_line_integral_converges_at_second_order():
    # gamma(x) = g0 + g1 x: integral dx / gamma = ln((g0 + g1 L) / g0) / g1; a steep 1/gamma
    # so that the trapezoidal error is visible and must shrink 4x per halving of ds
    g0, g1, length = 0.2, 3.0, 6.0
    exact = math.log((g0 + g1 * length) / g0) / g1
    errors = []
    for spacing in (0.05, 0.025, 0.0125):
        s = np.linspace(0.0, length, int(round(length / spacing)) + 1)
        metrics = path_metrics(s, 10 * np.log10(g0 + g1 * s), dcz_threshold_db=0.0)
        errors.append(metrics["upsilon_gamma"] - exact)
    assert abs(errors[0]) < 0.01 * exact
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 3.5 < coarse / fine < 4.5


def test_eikonal_speed_is_eta_or_gamma():
    snr_db = np.array([[-10.0, 0.0, 10.0]])
    np.testing.assert_allclose(eikonal_speed(snr_db, "gamma"), [[0.1, 1.0, 10.0]])
    np.testing.assert_allclose(eikonal_speed(snr_db, "eta"), np.log2(1 + np.array([[0.1, 1, 10]])))
    with pytest.raises(ValueError, match="unknown geodesic metric"):
        eikonal_speed(snr_db, "snr")


@pytest.fixture(scope="module")
def cluttered_pair():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("geodesic",))


def test_geodesic_beats_the_hpf_paths_on_upsilon(cluttered_pair):
    ctx, pair = cluttered_pair
    geodesic = pair.methods["geodesic"]
    assert geodesic.status == "reached"
    assert np.all(ctx.workspace.is_free(geodesic.xy_m))
    for method in ("aware", "blind"):
        assert geodesic.metrics["upsilon"] < pair.methods[method].metrics["upsilon"]
    # the march's value and the line integral along the traced path estimate the same minimum
    raw = pair.extras["geodesic"]
    assert raw.travel_time == pytest.approx(geodesic.metrics["upsilon"], rel=GEODESIC_MAP_RTOL)


def test_gamma_metric_minimises_upsilon_gamma(cluttered_pair):
    ctx, pair = cluttered_pair
    cfg = ctx.cfg.model_copy(
        update={"geodesic": ctx.cfg.geodesic.model_copy(update={"metric": "gamma"})}
    )
    ctx_gamma = build_context(cfg, channel=ctx.channel)
    path = geodesic_path(ctx_gamma, pair.start_m, pair.goal_m)
    assert path.status == "reached"
    assert path.metric == "gamma"
    by_gamma = evaluate_path(ctx, path.xy_m, "reference")[3]
    for method in ("aware", "blind"):
        assert by_gamma["upsilon_gamma"] < pair.methods[method].metrics["upsilon_gamma"]
    # on this map the 1/eta and 1/gamma geodesics nearly coincide (both leave the dead zone
    # by the same route): each is optimal for its own metric up to the discretisation
    by_eta = pair.methods["geodesic"].metrics
    assert by_gamma["upsilon_gamma"] <= (1 + GEODESIC_MAP_RTOL) * by_eta["upsilon_gamma"]
    assert by_eta["upsilon"] <= (1 + GEODESIC_MAP_RTOL) * by_gamma["upsilon"]
    assert path.travel_time == pytest.approx(by_gamma["upsilon_gamma"], rel=GEODESIC_MAP_RTOL)


def test_geodesic_is_no_worse_than_the_aware_path_on_random_pairs(cluttered_pair):
    ctx, _ = cluttered_pair
    ws = ctx.workspace
    rng = np.random.default_rng(ctx.cfg.seed)
    free = np.argwhere(ws.region == ctx.region_label)
    compared = 0
    while compared < RANDOM_PAIRS:
        cells = free[rng.choice(len(free), 2, replace=False)]
        start, goal = (cells[:, ::-1] + 0.5) * ws.resolution_m
        if math.dist(start, goal) < ctx.cfg.montecarlo.min_separation_m:
            continue
        pair = solve_pair(ctx, start, goal, extra_methods=("geodesic",))
        assert pair.methods["geodesic"].status == "reached"
        if pair.methods["aware"].status != "reached":
            continue
        compared += 1
        optimum = pair.methods["geodesic"].metrics["upsilon"]
        assert optimum <= (1 + GEODESIC_MAP_RTOL) * pair.methods["aware"].metrics["upsilon"]


def _l_block_config(loss_db: float):
    """An L-shaped block between the BS and the top right of the room (issue 10's map)."""
    from hpfcan.scenario.config import parse_config

    return parse_config(
        {
            "name": "l-block",
            "workspace": {
                "size_m": [10.0, 10.0],
                "obstacles": [
                    {"shape": "rectangle", "min_m": [2, 3], "max_m": [8, 3.6], "loss_db": loss_db},
                    {
                        "shape": "rectangle",
                        "min_m": [7.4, 3.6],
                        "max_m": [8, 8],
                        "loss_db": loss_db,
                    },
                ],
            },
            "base_station": {"position_m": [5.0, 0.0]},
            # every wall charged on top of the NLOS fit, as the issue measured it
            "channel": {"wall_rule": "every_wall"},
            "agent": {"start_m": [1.0, 1.0], "goal_m": [6.0, 6.0]},
        }
    )


#: Pairs on which a march that forms its quadratic in absolute T (scikit-fmm) left T flat over
#: the bright part and the descent stagnated (issue 10: length 0, one sample at the goal).
HIGH_CONTRAST_PAIRS = [
    ((8.29097241, 7.67222546), (9.86671769, 2.29485665)),
    ((8.26570177, 5.23453946), (1.31109988, 8.94025202)),
    ((9.90789369, 7.61254202), (8.83917373, 4.8839934)),
]


@pytest.mark.parametrize("loss_db", [30.0, 200.0])
def test_geodesic_reaches_the_goal_on_maps_of_any_dynamic_range(loss_db):
    # 30 dB walls: SNR down to -66 dB, eta spans 3e7; 200 dB walls (the largest loss_db a
    # scenario accepts): cells near -240 dB, where log2(1 + gamma) is 0 and the speed used to
    # be refused
    ctx = build_context(_l_block_config(loss_db))
    assert np.nanmin(ctx.channel.snr_db) < (-60 if loss_db == 30 else -200)
    for start, goal in HIGH_CONTRAST_PAIRS:
        pair = solve_pair(ctx, start, goal, extra_methods=("geodesic",))
        geodesic = pair.methods["geodesic"]
        assert geodesic.status == "reached"
        assert geodesic.metrics["length_m"] >= math.dist(start, goal)
        # the cost cap (20 orders of magnitude) binds on the 250 dB map only
        assert (pair.extras["geodesic"].capped_cells > 0) == (loss_db > 100)
        if pair.methods["aware"].status == "reached":
            optimum = geodesic.metrics["upsilon"]
            assert optimum <= (1 + GEODESIC_MAP_RTOL) * pair.methods["aware"].metrics["upsilon"]
