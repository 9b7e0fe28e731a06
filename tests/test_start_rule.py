"""The near-best arc of S (merit within rho's accuracy of the best) and the route spread.

References: a smooth peak rho = A + B cos(theta - theta0) sampled at 72 directions, theta0
between samples (the arc is centred on theta0, the best sample is up to half a step off); a
sharp peak (a tolerance below the neighbours' merit: the arc shrinks to the best sample);
and the paths from the arc's ends bounding the paths from inside it.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.start_circle import merit_tolerance, near_best_arc, sample_start_circle
from hpfcan.planning.trajectory import trace_from_best_start
from hpfcan.scenario.config import load_config
from hpfcan.scenario.gallery import wall_room
from hpfcan.study.solve import run_solve

ANGLES = np.arange(72) * 5.0
CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _cosine_peak(theta0_deg: float, contrast: float = 0.2) -> np.ndarray:
    return 1.0 + contrast * np.cos(np.deg2rad(ANGLES - theta0_deg))


@pytest.mark.parametrize("theta0", [0.0, 2.5, 123.4, 358.7])
def test_the_arc_centre_recovers_a_smooth_peak_between_samples(theta0):
    rho = _cosine_peak(theta0)
    for tolerance in (0.005, 0.02, 0.1):
        lo, hi = near_best_arc(ANGLES, rho, tolerance)
        centre = 0.5 * (lo + hi)
        assert abs((centre - theta0 + 180) % 360 - 180) < 0.3
        # the ends are where the merit (1 + cos) / 2 crosses 1 - tolerance (to sampling)
        half_width = np.rad2deg(np.arccos(1 - 2 * tolerance))
        assert 0.5 * (hi - lo) == pytest.approx(half_width, abs=1.0)


def test_a_sharp_peak_gives_the_argmax_and_blocked_samples_end_the_arc():
    rho = _cosine_peak(100.0)
    rho[20] *= 1.5  # a sharp maximum at 100 deg, its neighbours far below
    lo, hi = near_best_arc(ANGLES, rho, 0.02)
    assert 0.5 * (lo + hi) == pytest.approx(100.0) and hi - lo < 1.0
    # NaN (blocked) samples end the arc: a wide tolerance stops at the last free sample
    rho = _cosine_peak(50.0)
    rho[12:14] = np.nan  # 60 and 65 deg blocked
    lo, hi = near_best_arc(ANGLES, rho, 0.5)
    assert hi == 55.0 and lo < 50.0 - 30
    # no spread in rho, or every sample near-best: no preferred side, the best sample
    assert near_best_arc(ANGLES, np.ones(72), 0.02) == (0.0, 0.0)


def test_the_tolerance_is_the_rho_accuracy_in_merit_units():
    rho = _cosine_peak(0.0, contrast=0.1)  # max / (max - min) = 1.1 / 0.2
    assert merit_tolerance(rho, 0.01) == pytest.approx(0.01 * 1.1 / 0.2)
    assert merit_tolerance(np.ones(5), 0.01) == np.inf


@pytest.fixture(scope="module")
def wall_pair():
    cfg = wall_room(resolution_m=0.05)
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)


def test_the_edge_paths_bound_the_paths_from_inside_the_arc(wall_pair):
    ctx, pair = wall_pair
    for planner in ("blind", "aware"):
        result = pair.planners[planner]
        lo, hi = result.circle.arc_deg
        assert lo <= result.circle.angles_deg[result.circle.best] <= hi
        first, last = result.edge_paths
        assert first.start_angle_deg == pytest.approx(lo % 360)
        assert last.start_angle_deg == pytest.approx(hi % 360)
        assert result.route_spread_m == pytest.approx(hausdorff_m(first.xy_m, last.xy_m))
        # every path from inside the arc lies between the edges: no farther from either edge
        # than the edges are from each other (streamlines do not cross)
        for angle in np.linspace(lo, hi, 5)[1:-1]:
            inner = trace_from_best_start(
                result.field,
                ctx.cfg.agent.start_m,
                ctx.cfg.agent.goal_m,
                result.circle,
                ctx.step_m,
                ctx.goal_tolerance_m,
                ctx.max_length_m,
                angle_deg=angle,
            )
            for edge in (first, last):
                assert hausdorff_m(inner.xy_m, edge.xy_m) <= result.route_spread_m + 1e-9
        assert pair.methods[planner].route_spread_m == result.route_spread_m
    # the blind rho is accurate to 2e-4: its arc is a few degrees, the aware map's wider
    width = {p: np.subtract(*pair.planners[p].circle.arc_deg[::-1]) for p in ("blind", "aware")}
    assert 0 < width["blind"] < 10 and width["aware"] > width["blind"]


def test_solve_reports_the_route_spread_column_and_a_note_when_it_is_wide(tmp_path):
    cfg = wall_room(resolution_m=0.05)
    outcome = run_solve(cfg, tmp_path / "out", figures=False)
    summary = pd.read_parquet(tmp_path / "out" / "summary.parquet").set_index("method")
    planners = outcome.pair.planners
    for method, planner in (("blind", "blind"), ("aware", "aware"), ("aware_zf", "aware")):
        assert summary.loc[method, "route_spread_m"] == planners[planner].route_spread_m
    notes = json.loads((tmp_path / "out" / "manifest.json").read_text())["notes"]
    wide = [p for p, r in planners.items() if r.route_spread_m > 2 * cfg.workspace.resolution_m]
    assert sorted(n.split()[2] for n in notes if n.startswith("spread:")) == sorted(wide)


def test_a_sample_whose_rho_is_uncertain_joins_the_arc():
    rho = _cosine_peak(100.0)
    rho[20] *= 1.5  # a sharp maximum at 100 deg: the arc is the best sample alone
    plain = near_best_arc(ANGLES, rho, 0.02)
    assert near_best_arc(ANGLES, rho, 0.02, np.zeros(72)) == plain
    # 95 deg as uncertain as its gap to the best (in merit units): it cannot be told apart
    uncertainty = np.zeros(72)
    merit = (rho - rho.min()) / np.ptp(rho)
    uncertainty[19] = 1.0 - merit[19]
    lo, hi = near_best_arc(ANGLES, rho, 0.02, uncertainty)
    assert lo < 95.0 < 100.0 <= hi == pytest.approx(plain[1])
    # the best sample's own uncertainty widens the arc on both sides
    uncertainty = np.zeros(72)
    uncertainty[20] = 1.0 - merit[19]
    lo, hi = near_best_arc(ANGLES, rho, 0.02, uncertainty)
    assert lo < 95.0 and hi > 105.0


@functools.cache
def _smoke_context(h: float):
    cfg = load_config(CONFIGS / "smoke.yaml", overrides=[f"workspace.resolution_m={h}"])
    return build_context(cfg)


def _wall_room_circle(start, goal, h):
    """The blind rho on S of `start` in the smoke room at `h` (its wall face x = 1.6 m lies
    on every grid of 0.1 m / 2^k), with its near-best arc and a-posteriori error."""
    ctx = _smoke_context(h)
    field = ctx.operators["blind"].solve(np.asarray(start), np.asarray(goal))
    return sample_start_circle(field, start, ctx.cfg.planner.start_radius_m, 72)


# starts 0.03 to 0.09 m from the face x = 1.6 m (S, radius 0.1 m, meets the wall), one 0.05 m
# from the room border; the smoke grid study's pair 27 (the plain evaluation of rho started it at
# 70 deg at 0.025 m and 65 deg at 0.0125 m; corrected, 60 deg on both) among them
WALL_STARTS = [
    ((1.57, 1.2), (3.7, 1.4)),
    ((1.548, 1.91), (3.7296, 1.3838)),
    ((1.53, 1.2), (3.7, 1.4)),
    ((1.51, 1.91), (3.7, 1.4)),
    ((0.05, 1.5), (3.5, 1.0)),
]


@pytest.mark.parametrize("start, goal", WALL_STARTS)
def test_rho_next_to_a_wall_is_the_same_on_two_grids_and_within_its_estimate(start, goal):
    """rho on S at 0.025 m and at 0.0125 m, each normalised by its mean: with the wall
    correction they differ by at most 1.6e-3 (measured; the plain evaluation changed by 4 to
    25 % here), within the two grids' own relative error estimates, which are not zero."""
    coarse, fine = (_wall_room_circle(start, goal, h) for h in (0.025, 0.0125))
    free = np.isfinite(coarse.rho) & np.isfinite(fine.rho)
    change = np.abs(coarse.rho / coarse.rho[free].mean() - fine.rho / fine.rho[free].mean())
    assert change[free].max() < 2.5e-3
    # the estimate, relative (it is kept in merit units: rho / (max - min))
    estimates = [np.nanmax(c.uncertainty * np.ptp(c.rho[free]) / c.rho) for c in (coarse, fine)]
    assert min(estimates) > 0
    assert change[free].max() <= sum(estimates)


def test_the_start_next_to_a_wall_is_the_same_on_three_grids():
    """The smoke grid study's pair 27: the rho maximum sits where S meets the wall. The plain
    evaluation cut rho off over each grid's last half cell there and started at 75, 70, 65 deg
    on the 0.05, 0.025, 0.0125 m grids; corrected, all three start at 60 deg (the 0.00625 m
    grid too), inside each arc."""
    start, goal = WALL_STARTS[1]
    for h in (0.05, 0.025, 0.0125):
        circle = _wall_room_circle(start, goal, h)
        assert circle.angles_deg[circle.best] == 60.0 and circle.walls == "mirrored"
        assert circle.arc_deg[0] <= 60.0 <= circle.arc_deg[1]
    # far from every wall the estimate is exactly 0 and the arc is the one of rho's accuracy
    far = _wall_room_circle((0.8, 1.5), goal, 0.025)
    assert np.nanmax(far.uncertainty) == 0.0 and far.walls == "none"
