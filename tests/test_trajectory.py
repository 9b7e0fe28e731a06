"""Streamlines: straight where symmetry demands it, never through obstacles, convergent."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import directed_hausdorff

from hpfcan.errors import ConfigError
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.potential import PotentialField
from hpfcan.planning.start_circle import StartCircle
from hpfcan.planning.trajectory import (
    gradient_at,
    resample_by_arc_length,
    trace_from_best_start,
    trace_streamline,
)
from hpfcan.scenario.gallery import empty_room, scenario, wall_room
from hpfcan.scenario.workspace import build_workspace

#: Deviation allowed from the straight segment in a mirror-symmetric room: the S directions are
#: 5 deg apart, and a start off the symmetry axis by half a direction step would bend the path
#: by far more than this; interpolation noise alone is ~1e-6 m.
STRAIGHTNESS_TOL_M = 2e-3


def test_blind_path_in_a_symmetric_empty_room_is_straight():
    # start and goal on cell centres of the mirror line y = 2.025 of a 4.05 m tall room
    cfg = empty_room(
        size_m=(4.0, 4.05), resolution_m=0.05, start_m=(1.025, 2.025), goal_m=(2.975, 2.025)
    )
    ctx = build_context(cfg)
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    path = pair.planners["blind"].trajectory
    assert path.status == "reached"
    assert path.start_angle_deg == 0.0  # rho is largest towards the goal
    assert np.abs(path.xy_m[:, 1] - 2.025).max() < STRAIGHTNESS_TOL_M
    assert path.length_m == pytest.approx(1.95, abs=1e-6)
    assert np.allclose(path.xy_m[-1], cfg.agent.goal_m)


def test_paths_follow_the_negative_gradient():
    cfg = wall_room(resolution_m=0.05)
    ctx = build_context(cfg)
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    for planner in ("blind", "aware"):
        path = pair.planners[planner].trajectory
        assert path.status == "reached"
        steps = np.diff(path.xy_m[1:-1], axis=0)
        grad = gradient_at(pair.planners[planner].field, path.xy_m[1:-2])
        cosine = -np.sum(steps * grad, axis=1) / (
            np.linalg.norm(steps, axis=1) * np.linalg.norm(grad, axis=1)
        )
        assert np.quantile(cosine, 0.01) > 0.99


def _cells_on_segment_are_free(ws, a, b) -> bool:
    """Dense sampling of the segment a -> b (every h/50) lies in free cells."""
    count = max(2, int(np.ceil(np.hypot(*(b - a)) / (ws.resolution_m / 50))) + 1)
    pts = a + np.linspace(0, 1, count)[:, None] * (b - a)
    return bool(ws.is_free(pts).all())


rectangles = st.lists(
    st.tuples(st.floats(0.2, 2.6), st.floats(0.2, 2.6), st.floats(0.1, 1.2), st.floats(0.1, 1.2)),
    min_size=1,
    max_size=4,
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    rects=rectangles,
    start=st.tuples(st.floats(0.1, 2.9), st.floats(0.1, 2.9)),
    goal=st.tuples(st.floats(0.1, 2.9), st.floats(0.1, 2.9)),
)
# found by this test: a start circle point exactly on a cell border (x // h disagrees with
# floor(x / h) there), and a final goal segment spanning two cells
@example(rects=[(1.0, 2.0, 1.0, 1.0)], start=(1.0, 1.9375), goal=(1.0, 1.0))
@example(rects=[(2.5, 1.375, 0.25, 1.0)], start=(1.0, 1.0), goal=(2.875, 1.5))
def test_no_path_ever_enters_an_obstacle(rects, start, goal):
    obstacles = [
        {
            "shape": "rectangle",
            "min_m": [x, y],
            "max_m": [min(x + w, 2.95), min(y + h, 2.95)],
            "loss_db": 12,
        }
        for x, y, w, h in rects
    ]
    try:
        cfg = scenario(
            size_m=(3.0, 3.0),
            resolution_m=0.1,
            obstacles=obstacles,
            start_m=start,
            goal_m=goal,
            bs_m=(1.5, 0.0),
        )
    except ConfigError:
        assume(False)
    ws = build_workspace(cfg.workspace)
    assume(ws.is_free(np.array(start)) and ws.is_free(np.array(goal)))
    assume(ws.region_of(np.array(start)) == ws.region_of(np.array(goal)))
    ctx = build_context(cfg)
    pair = solve_pair(ctx, start, goal, with_candidates=True)
    for result in pair.planners.values():
        for path in [result.trajectory, *result.candidates]:
            for a, b in zip(path.xy_m[:-1], path.xy_m[1:], strict=True):
                assert _cells_on_segment_are_free(ws, a, b), (path.status, a, b)
        assert result.trajectory.status == "reached"


def _aware_path(resolution_m):
    cfg = wall_room(resolution_m=resolution_m)
    ctx = build_context(cfg)
    return solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m).planners["aware"].trajectory.xy_m


def _hausdorff(a, b):
    return max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0])


def test_paths_converge_under_grid_refinement():
    reference = _aware_path(0.025)
    coarse = _hausdorff(_aware_path(0.1), reference)
    medium = _hausdorff(_aware_path(0.05), reference)
    assert medium < coarse
    assert medium < 0.15  # m, in a 4 m room


def test_resampling_is_uniform_in_arc_length():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5], [1.0, 0.5]])
    s, xy = resample_by_arc_length(path, 0.2)
    assert np.allclose(s, [0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.5])
    assert np.allclose(xy[-1], [1.0, 0.5]) and np.allclose(xy[5], [1.0, 0.0])
    assert np.allclose(np.hypot(*np.diff(xy, axis=0).T)[:-1], 0.2)


def _uniform_field(ctx, grad_xy):
    op = ctx.operators["blind"]
    ny, nx = op.shape
    grad_x = np.full((ny, nx + 1), grad_xy[0])
    grad_y = np.full((ny + 1, nx), grad_xy[1])
    grad_x[:, [0, -1]] = 0.0  # closed room border, as in every solved field
    grad_y[[0, -1], :] = 0.0
    return PotentialField(op, (0, 0), (1, 1), np.zeros((ny, nx)), grad_x, grad_y, 1.0)


def test_statuses_are_reported_not_raised():
    cfg = empty_room(size_m=(2.0, 2.0), resolution_m=0.1, start_m=(0.5, 1.0), goal_m=(1.5, 1.0))
    ctx = build_context(cfg)
    flat = _uniform_field(ctx, (0.0, 0.0))
    assert trace_streamline(flat, (0.5, 1.0), (1.5, 1.0), 0.025, 0.15, 10.0)[1] == "stagnated"
    away = _uniform_field(ctx, (1.0, 0.0))  # flow towards -x: runs into the wall and slides
    points, status = trace_streamline(away, (0.5, 1.0), (1.5, 1.0), 0.025, 0.15, 1.0)
    assert status in {"stagnated", "max_steps"}
    assert ctx.workspace.is_free(points).all()
    assert trace_streamline(away, (0.5, 1.0), (1.5, 1.0), 0.025, 0.15, 0.2)[1] == "max_steps"
    nowhere = StartCircle(np.zeros(4), np.zeros((4, 2)), np.full(4, np.nan))
    path = trace_from_best_start(away, (0.5, 1.0), (1.5, 1.0), nowhere, 0.025, 0.15, 10.0)
    assert path.status == "start_blocked" and not path.reached
