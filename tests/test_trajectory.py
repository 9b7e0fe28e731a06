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
    segment_is_free,
    trace_from_best_start,
    trace_streamline,
)
from hpfcan.scenario.gallery import empty_room, scenario, wall_room
from hpfcan.scenario.workspace import build_workspace
from tests.exact_paths import first_violation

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


rectangles = st.lists(
    st.tuples(st.floats(0.2, 2.6), st.floats(0.2, 2.6), st.floats(0.1, 1.2), st.floats(0.1, 1.2)),
    min_size=1,
    max_size=4,
)


def _room_with_rectangles(rects, start, goal):
    obstacles = [
        {
            "shape": "rectangle",
            "min_m": [x, y],
            "max_m": [min(x + w, 2.95), min(y + h, 2.95)],
            "loss_db": 12,
        }
        for x, y, w, h in rects
    ]
    return scenario(
        size_m=(3.0, 3.0),
        resolution_m=0.1,
        obstacles=obstacles,
        start_m=start,
        goal_m=goal,
        bs_m=(1.5, 0.0),
    )


def _assert_every_segment_is_safe(ctx, pair):
    """No segment of any path (start to S, streamline, last step to the goal) enters a cell
    outside the planning region, checked exactly (tests/exact_paths.py)."""
    for planner, result in pair.planners.items():
        blocked = ~result.field.operator.in_region
        for path in [result.trajectory, *result.candidates]:
            hit = first_violation(blocked, ctx.workspace.resolution_m, path.xy_m)
            assert hit is None, (planner, path.start_angle_deg, path.status, hit)


@settings(deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    rects=rectangles,
    start=st.tuples(st.floats(0.1, 2.9), st.floats(0.1, 2.9)),
    goal=st.tuples(st.floats(0.1, 2.9), st.floats(0.1, 2.9)),
)
# found by this test: a start circle point exactly on a cell border (x // h disagrees with
# floor(x / h) there), a final goal segment spanning two cells, a start ray cutting the corner
# of a blocked cell between two of its nine samples, and a point of S on the room border
@example(rects=[(1.0, 2.0, 1.0, 1.0)], start=(1.0, 1.9375), goal=(1.0, 1.0))
@example(rects=[(2.5, 1.375, 0.25, 1.0)], start=(1.0, 1.0), goal=(2.875, 1.5))
@example(rects=[(1.3125, 0.75, 1.0, 1.0)], start=(1.3125, 0.6875), goal=(1.0, 1.0))
@example(rects=[(1.0, 2.0, 1.0, 0.5)], start=(1.0, 2.8999999999999995), goal=(2.0, 2.5))
def test_no_path_ever_enters_an_obstacle(rects, start, goal):
    try:
        cfg = _room_with_rectangles(rects, start, goal)
    except ConfigError:
        assume(False)
    ws = build_workspace(cfg.workspace)
    assume(ws.is_free(np.array(start)) and ws.is_free(np.array(goal)))
    assume(ws.region_of(np.array(start)) == ws.region_of(np.array(goal)))
    ctx = build_context(cfg)
    pair = solve_pair(ctx, start, goal, with_candidates=True)
    _assert_every_segment_is_safe(ctx, pair)
    for result in pair.planners.values():
        assert result.trajectory.status == "reached"


def test_a_start_ray_that_cuts_a_blocked_corner_is_refused():
    # the counterexample: the ray to S at 125 deg cuts the corner of blocked cell
    # (ix 13, iy 7) between two of the nine points the old check sampled
    start, goal = (1.3125, 0.6875), (1.0, 1.0)
    cfg = _room_with_rectangles([(1.3125, 0.75, 1.0, 1.0)], start, goal)
    ctx = build_context(cfg)
    pair = solve_pair(ctx, start, goal, with_candidates=True)
    _assert_every_segment_is_safe(ctx, pair)
    blocked = ~ctx.operators["blind"].in_region
    circle = pair.planners["blind"].circle
    cutting = [
        k
        for k, point in enumerate(circle.points_m)
        if first_violation(blocked, 0.1, np.array([start, point])) is not None
    ]
    assert 25 in cutting  # 125 deg
    assert np.isnan(circle.rho[cutting]).all()
    assert pair.planners["blind"].trajectory.reached


def test_the_segment_test_is_exact_against_rational_arithmetic():
    # segments through grid vertices, along faces, from faces, of any length and direction
    rng = np.random.default_rng(7)
    h = 0.1
    refused_without_contact = 0
    for _ in range(3000):
        blocked = rng.random((6, 6)) < 0.4
        kind = rng.random()
        if kind < 0.3:  # through a grid vertex
            vertex = rng.integers(1, 6, 2) * h
            direction = rng.choice([-1.0, 1.0], 2) * rng.uniform(0.01, 0.2, 2)
            a, b = vertex - direction, vertex + direction * rng.uniform(0.2, 2.0)
        elif kind < 0.6:  # starting on a cell face
            a = rng.uniform(0.0, 0.6, 2)
            a[rng.integers(2)] = rng.integers(0, 7) * h
            b = a + rng.uniform(-0.25, 0.25, 2)
        else:
            a = rng.uniform(0.0, 0.6, 2)
            b = a + rng.uniform(-0.4, 0.4, 2) * rng.choice([0.0, 1.0], 2, p=[0.2, 0.8])
        free = segment_is_free(~blocked, h, a, b)
        touches = first_violation(blocked, h, np.array([a, b])) is not None
        assert not (free and touches), (a, b)
        refused_without_contact += (not free) and not touches
    # refused without contact: only segments through a vertex of a blocked cell (CORNER_MARGIN)
    assert refused_without_contact < 100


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


def _numpy_resampling(xy_m, spacing_m):
    """The resampling as numpy formulas (cumsum of the segment lengths, then numpy.interp)."""
    s_vertices = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy_m, axis=0).T))])
    total = s_vertices[-1]
    s = np.arange(int(np.floor(total / spacing_m + 1e-9)) + 1) * spacing_m
    if total - s[-1] > 1e-9:
        s = np.append(s, total)
    keep = np.concatenate([[True], np.diff(s_vertices) > 0])
    columns = [np.interp(s, s_vertices[keep], xy_m[keep, c]) for c in range(2)]
    return s, np.column_stack(columns)


def test_compiled_resampling_is_numpys_bit_for_bit():
    # random walks of every scale, repeated points, one-point paths, spacings off a
    # multiple of the length: the compiled pass gives numpy's values exactly (the fork
    # check's distances and every SNR sample depend on them)
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(1, 300))
        xy = np.cumsum(rng.normal(size=(n, 2)) * rng.choice([1e-4, 1e-2, 0.3]), axis=0)
        if n > 3:
            xy[1] = xy[0]
            xy[-1] = xy[-2]
        spacing = float(rng.choice([0.0125, 0.025, 0.05, 0.1]) * rng.choice([1.0, 1 + 1e-7]))
        s, points = resample_by_arc_length(xy, spacing)
        s_ref, points_ref = _numpy_resampling(xy, spacing)
        assert np.array_equal(s, s_ref) and np.array_equal(points, points_ref)
    with pytest.raises(ValueError, match="non-finite"):
        resample_by_arc_length(np.array([[0.0, 0.0], [np.nan, 1.0]]), 0.1)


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
