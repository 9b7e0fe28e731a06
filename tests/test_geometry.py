"""Shape containment, ray crossings and rasterisation."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hpfcan.scenario.config import (
    CircleObstacle,
    PolygonObstacle,
    RectangleObstacle,
    WorkspaceConfig,
)
from hpfcan.scenario.geometry import contains, crossed_by_rays
from hpfcan.scenario.workspace import build_workspace

RECT = RectangleObstacle(shape="rectangle", min_m=(1.0, 2.0), max_m=(4.0, 2.6))
DISC = CircleObstacle(shape="circle", center_m=(7.0, 7.0), radius_m=0.5)
TRIANGLE = PolygonObstacle(shape="polygon", vertices_m=[(6, 4), (8, 4), (7, 5.5)])
# a non-convex "U" (opening upwards)
U_SHAPE = PolygonObstacle(
    shape="polygon",
    vertices_m=[(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)],
)


def test_contains_hand_points():
    assert contains(RECT, np.array([2.0, 0.9, 4.1]), np.array([2.3, 2.3, 2.3])).tolist() == [
        True,
        False,
        False,
    ]
    assert contains(DISC, np.array([7.3, 7.4]), np.array([7.3, 7.4])).tolist() == [True, False]
    assert contains(TRIANGLE, np.array([7.0, 6.2, 7.0]), np.array([4.5, 5.0, 5.6])).tolist() == [
        True,
        False,
        False,
    ]
    # the notch of the U is outside, its arms inside
    assert contains(
        U_SHAPE, np.array([1.5, 0.5, 2.5, 1.5]), np.array([2.0, 2.0, 2.0, 0.5])
    ).tolist() == [False, True, True, True]


def test_rays_from_the_base_station():
    bs = (5.0, 0.0)
    # straight up through the gap between RECT and nothing: no crossing
    assert not crossed_by_rays(RECT, bs, np.array(5.0), np.array(9.0))
    # to a point behind the rectangle
    assert crossed_by_rays(RECT, bs, np.array(2.0), np.array(5.0))
    # ending inside counts as crossing
    assert crossed_by_rays(RECT, bs, np.array(2.0), np.array(2.3))
    # passing beside the disc (closest distance 0.6 > 0.5) and through it
    assert crossed_by_rays(DISC, bs, np.array(7.0), np.array(9.0))
    assert not crossed_by_rays(DISC, bs, np.array(5.0), np.array(9.0))
    # the U's notch: a ray entering it from above crosses nothing when it stays in the notch
    assert not crossed_by_rays(U_SHAPE, (1.5, 5.0), np.array(1.5), np.array(1.5))
    assert crossed_by_rays(U_SHAPE, (1.5, 5.0), np.array(1.5), np.array(-1.0))


#: Rays that pass closer than this to a shape's boundary are not judged (sampling resolution).
GRAZING_MARGIN_M = 1e-3


@settings(deadline=None)  # examples: the profile (tests/conftest.py)
@given(
    x=st.floats(0.0, 10.0),
    y=st.floats(0.0, 10.0),
    cx=st.floats(2.0, 8.0),
    cy=st.floats(2.0, 8.0),
    r=st.floats(0.2, 1.5),
)
def test_ray_crossing_matches_dense_sampling(x, y, cx, cy, r):
    """A ray crosses a shape iff the signed depth inside the shape is positive somewhere on it."""
    square = RectangleObstacle(shape="rectangle", min_m=(cx - r, cy - r), max_m=(cx + r, cy + r))
    disc = CircleObstacle(shape="circle", center_m=(cx, cy), radius_m=r)
    t = np.linspace(0.0, 1.0, 20001)
    px, py = 5.0 + t * (x - 5.0), t * y
    depth = {
        "square": np.max(np.minimum(r - np.abs(px - cx), r - np.abs(py - cy))),
        "disc": np.max(r - np.hypot(px - cx, py - cy)),
    }
    for name, shape in (("square", square), ("disc", disc)):
        if abs(depth[name]) > GRAZING_MARGIN_M:
            exact = bool(crossed_by_rays(shape, (5.0, 0.0), np.array(x), np.array(y)))
            assert exact == (depth[name] > 0), name


def test_rasterisation_blocks_cell_centres_inside():
    cfg = WorkspaceConfig(size_m=(10.0, 10.0), resolution_m=0.1, obstacles=[RECT, DISC, TRIANGLE])
    ws = build_workspace(cfg)
    assert ws.shape == (100, 100)
    # rectangle 3 m x 0.6 m = 30 x 6 cells exactly (centres at 1.05 .. 3.95, 2.05 .. 2.55)
    assert (ws.obstacle_id == 0).sum() == 180
    # disc area pi r^2 = 0.785 m^2 = 78.5 cells, rasterised within a ring of cells
    assert abs((ws.obstacle_id == 1).sum() - 78.5) < 8
    # triangle area 1.5 m^2 = 150 cells
    assert abs((ws.obstacle_id == 2).sum() - 150) < 12
    assert ws.region.max() == 1
    assert ws.is_free(np.array([0.5, 0.5])) and not ws.is_free(np.array([2.0, 2.3]))
    assert not ws.is_free(np.array([10.5, 0.5]))
