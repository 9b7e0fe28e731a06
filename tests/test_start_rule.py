"""The near-best arc of S (merit within rho's accuracy of the best) and the route spread.

References: a smooth peak rho = A + B cos(theta - theta0) sampled at 72 directions, theta0
between samples (the arc is centred on theta0, the best sample is up to half a step off); a
sharp peak (a tolerance below the neighbours' merit: the arc shrinks to the best sample);
and the paths from the arc's ends bounding the paths from inside it.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.start_circle import merit_tolerance, near_best_arc
from hpfcan.planning.trajectory import trace_from_best_start
from hpfcan.scenario.gallery import wall_room
from hpfcan.study.solve import run_solve

ANGLES = np.arange(72) * 5.0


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
