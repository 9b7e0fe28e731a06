"""The robot's configuration space: exact distances to the obstacles, obstacles grown by the
body, clearances of the paths, clear errors for a start inside the grown obstacles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hpfcan.errors import WorkspaceError
from hpfcan.methods.aware_robot import run_robot_on_planner
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import (
    CircleObstacle,
    PolygonObstacle,
    RectangleObstacle,
    WorkspaceConfig,
    load_config,
    parse_config,
)
from hpfcan.scenario.geometry import (
    box_distance,
    contains,
    polygon_vertices,
    polyline_distance,
    segment_distance,
)
from hpfcan.scenario.workspace import build_workspace, check_agent

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SHAPES = {
    "rectangle": RectangleObstacle(shape="rectangle", min_m=(1.0, 2.0), max_m=(4.0, 2.6)),
    "disc": CircleObstacle(shape="circle", center_m=(2.5, 2.5), radius_m=0.5),
    "triangle": PolygonObstacle(shape="polygon", vertices_m=[(1, 1), (4, 1.5), (2, 3.5)]),
    "u": PolygonObstacle(
        shape="polygon",
        vertices_m=[(1, 1), (4, 1), (4, 4), (3, 4), (3, 2), (2, 2), (2, 4), (1, 4)],
    ),
}
#: Spacing of the dense reference samples [m]; the exact distance lies within it of theirs.
SAMPLE_M = 2e-3
#: The robot radius of the issue's test.
BODY_M = 0.2


def _boundary_samples(shape) -> np.ndarray:
    if isinstance(shape, CircleObstacle):
        count = int(2 * np.pi * shape.radius_m / SAMPLE_M)
        angle = np.linspace(0, 2 * np.pi, count, endpoint=False)
        return np.asarray(shape.center_m) + shape.radius_m * np.column_stack(
            [np.cos(angle), np.sin(angle)]
        )
    vertices = polygon_vertices(shape)
    edges = zip(vertices, np.roll(vertices, -1, axis=0), strict=True)
    return np.vstack(
        [
            a + np.linspace(0, 1, int(np.hypot(*(b - a)) / SAMPLE_M) + 2)[:, None] * (b - a)
            for a, b in edges
        ]
    )


def _sampled_distance(shape, points: np.ndarray) -> float:
    """Distance from a dense point set to the shape: 0 if a point is inside, else the least
    distance to the dense boundary samples (an upper bound within SAMPLE_M of the truth)."""
    if contains(shape, points[:, 0], points[:, 1]).any():
        return 0.0
    return float(cKDTree(_boundary_samples(shape)).query(points)[0].min())


def _segment_samples(a, b):
    return a + np.linspace(0, 1, int(np.hypot(*(b - a)) / SAMPLE_M) + 2)[:, None] * (b - a)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_segment_and_box_distances_match_dense_sampling(name):
    shape = SHAPES[name]
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 5.0, (40, 2))
    b = a + rng.uniform(-1.0, 1.0, (40, 2))
    exact = segment_distance(shape, a, b)
    lo = rng.uniform(0.0, 4.5, (40, 2))
    hi = lo + rng.uniform(0.01, 0.6, (40, 2))
    boxes = box_distance(shape, lo, hi)
    for k in range(40):
        sampled = _sampled_distance(shape, _segment_samples(a[k], b[k]))
        assert exact[k] <= sampled + 1e-12
        assert exact[k] >= sampled - SAMPLE_M
        corners = [lo[k], (hi[k, 0], lo[k, 1]), hi[k], (lo[k, 0], hi[k, 1])]
        outline = np.vstack(
            [
                _segment_samples(np.asarray(p), np.asarray(q))
                for p, q in zip(corners, corners[1:] + corners[:1], strict=True)
            ]
        )
        inside = 0.5 * (lo[k] + hi[k])[None, :]  # a box may lie inside the shape
        sampled_box = _sampled_distance(shape, np.vstack([outline, inside]))
        assert boxes[k] <= sampled_box + 1e-12
        assert boxes[k] >= sampled_box - SAMPLE_M


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_polyline_distance_is_the_least_segment_distance_bit_for_bit(name):
    """The compiled clearance pass equals the vectorised per-segment distances' minimum, to the
    last bit, on random walks that stay clear, graze and enter the shape (and one point)."""
    shape = SHAPES[name]
    rng = np.random.default_rng(11)
    for trial in range(60):
        steps = rng.normal(0.0, 0.05 * (1 + trial % 4), (int(rng.integers(1, 80)), 2))
        xy = rng.uniform(0.0, 5.0, 2) + np.cumsum(steps, axis=0)
        a, b = (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)
        assert polyline_distance(shape, xy) == segment_distance(shape, a, b).min()


def test_clearance_is_the_least_of_the_clearance_matrix():
    """The one compiled pass over every shape and the border (pruned by blocks of segments)
    equals, to the last bit, the least of the vectorised clearance matrix and of the per-shape
    compiled distances, on walks that stay clear, graze, enter a shape or hold one point."""
    ws = build_workspace(
        WorkspaceConfig(size_m=(5.0, 5.0), resolution_m=0.1, obstacles=list(SHAPES.values()))
    )
    rng = np.random.default_rng(5)
    zero = 0
    for trial in range(240):
        # the last 40 walks are long: many blocks of segments, most of them pruned
        points = int(rng.integers(1, 60) if trial < 200 else rng.integers(100, 600))
        steps = rng.normal(0.0, 0.02 * (1 + trial % 5), (points, 2))
        xy = np.clip(rng.uniform(0, 5, 2) + np.cumsum(steps, axis=0), 0, 5)
        clearance = ws.clearance_m(xy)
        assert clearance == ws.clearances_m(xy).min()
        border = max(min(xy.min(), 5.0 - xy.max()), 0.0)
        assert clearance == min([border, *(polyline_distance(s, xy) for s in ws.obstacles)])
        zero += clearance == 0.0
    assert 0 < zero < 240  # both kinds of walk occur


def test_grown_obstacles_leave_exactly_the_cells_far_enough():
    cfg = WorkspaceConfig(size_m=(5.0, 5.0), resolution_m=0.1, obstacles=list(SHAPES.values())[1:3])
    ws = build_workspace(cfg, inflation_m=BODY_M)
    assert ws.inflation_m == BODY_M
    assert (ws.inflated >= ws.blocked).all()  # physical obstacles stay blocked
    h = 0.1
    ny, nx = ws.shape
    for iy in range(ny):
        for ix in range(nx):
            lo = np.array([[ix * h, iy * h]])
            hi = lo + h
            border = min(ix * h, iy * h, 5.0 - (ix + 1) * h, 5.0 - (iy + 1) * h)
            nearest = min([border, *(box_distance(s, lo, hi)[0] for s in ws.obstacles)])
            assert ws.inflated[iy, ix] == (nearest < BODY_M), (ix, iy, nearest)
    # the room border is grown too: two cells of 0.1 m on every side
    assert ws.inflated[:, :2].all() and not ws.inflated[3:-3, 2].any()


def test_no_inflation_is_the_physical_grid():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    ws = build_workspace(cfg.workspace)
    assert ws.inflation_m == 0.0 and (ws.inflated == ws.blocked).all()


def test_start_or_goal_inside_the_grown_obstacles_is_a_clear_error():
    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    data = cfg.to_dict()
    data["robot"]["radius_m"] = BODY_M
    data["agent"]["start_m"] = [1.0, 2.75]  # 0.15 m above the wall workspace.obstacles[0]
    grown = parse_config(data)
    with pytest.raises(WorkspaceError) as err:
        build_context(grown)
    message = str(err.value)
    assert "agent.start_m: (1, 2.75)" in message
    assert "planner.inflation_m = 0.2 m" in message and "workspace.obstacles[0]" in message
    data["agent"]["start_m"] = [9.9, 9.0]  # 0.1 m from the border
    with pytest.raises(WorkspaceError, match="of the room border"):
        check_agent(build_workspace(grown.workspace, 0.2), parse_config(data))
    # planner.inflation_m overrides the robot's radius: 0 plans on the physical grid
    data["planner"]["inflation_m"] = 0.0
    assert build_context(parse_config(data)).workspace.inflation_m == 0.0


#: Shipped scenarios too large for the default suite (the 1 M cell warehouse: `make test-all`).
LARGE_SCENARIOS = ("warehouse",)


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(p.stem, marks=[pytest.mark.slow] if p.stem in LARGE_SCENARIOS else [])
        for p in sorted(CONFIGS.glob("*.yaml"))
    ],
)
def test_a_robot_with_a_body_reaches_the_goal_on_every_shipped_scenario(name):
    data = load_config(CONFIGS / f"{name}.yaml").to_dict()
    data["robot"]["radius_m"] = BODY_M
    cfg = parse_config(data)
    ctx = build_context(cfg)
    assert ctx.workspace.inflation_m == BODY_M
    for _, agent in cfg.robots:  # every robot of a multi-robot scenario
        pair = solve_pair(ctx, agent.start_m, agent.goal_m)
        run = run_robot_on_planner(ctx, pair.planners["aware"], pair.start_m, pair.goal_m)
        assert run.status == "reached"
        assert run.min_clearance_m >= BODY_M
        assert run.min_clearance_m == pytest.approx(ctx.workspace.clearance_m(run.xy_m))
        for method, result in pair.methods.items():
            assert result.status == "reached", method
            # every path lies in the free cells, all of whose points keep the body's distance
            assert result.clearance_m >= BODY_M - 1e-12, method
