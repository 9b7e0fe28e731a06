"""Vectorised geometry of the scenario's obstacle shapes.

Two predicates serve the whole package: :func:`contains` (which points lie inside a shape,
used to rasterise the workspace) and :func:`crossed_by_rays` (which straight segments from one
common origin, the base station, to many points cross a shape, used by the channel models
for LOS/NLOS and wall losses). Points are given as separate coordinate arrays of any shape.
"""

from __future__ import annotations

import numpy as np

from hpfcan.scenario.config import CircleObstacle, PolygonObstacle, RectangleObstacle

__all__ = ["contains", "crossed_by_rays", "polygon_vertices"]

Shape = RectangleObstacle | CircleObstacle | PolygonObstacle


def polygon_vertices(shape: RectangleObstacle | PolygonObstacle) -> np.ndarray:
    """Vertices (k, 2) in metres; a rectangle is returned counter-clockwise from `min_m`."""
    if isinstance(shape, RectangleObstacle):
        (x0, y0), (x1, y1) = shape.min_m, shape.max_m
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    return np.asarray(shape.vertices_m, dtype=float)


def _inside_polygon(vertices: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Even-odd rule: inside when a ray to +x crosses the boundary an odd number of times."""
    inside = np.zeros(np.broadcast(x, y).shape, dtype=bool)
    for (xa, ya), (xb, yb) in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        straddles = (ya > y) != (yb > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= straddles & (x < x_cross)
    return inside


def contains(shape: Shape, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean mask of the points (x, y) [m] that lie inside `shape` (boundary counts as inside)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if isinstance(shape, CircleObstacle):
        cx, cy = shape.center_m
        return (x - cx) ** 2 + (y - cy) ** 2 <= shape.radius_m**2
    if isinstance(shape, RectangleObstacle):
        (x0, y0), (x1, y1) = shape.min_m, shape.max_m
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    return _inside_polygon(polygon_vertices(shape), x, y)


def _cross(ax, ay, bx, by, cx, cy):
    """z-component of (b - a) x (c - a): its sign tells on which side of a->b the point c lies."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def crossed_by_rays(shape: Shape, origin_m: tuple[float, float], x: np.ndarray, y: np.ndarray):
    """Mask of the segments origin -> (x, y) that cross or end inside `shape`.

    A polygon is crossed when the segment properly intersects one of its edges or has an end
    inside it; a disc when the segment passes within `radius_m` of its centre.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ox, oy = origin_m
    if isinstance(shape, CircleObstacle):
        cx, cy = shape.center_m
        dx, dy = x - ox, y - oy
        length2 = dx * dx + dy * dy
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.clip(((cx - ox) * dx + (cy - oy) * dy) / length2, 0.0, 1.0)
        t = np.where(length2 > 0, t, 0.0)
        return (ox + t * dx - cx) ** 2 + (oy + t * dy - cy) ** 2 <= shape.radius_m**2
    vertices = polygon_vertices(shape)
    hit = contains(shape, x, y) | bool(contains(shape, np.array(ox), np.array(oy)))
    for (xa, ya), (xb, yb) in zip(vertices, np.roll(vertices, -1, axis=0), strict=True):
        side_a = _cross(ox, oy, x, y, xa, ya)
        side_b = _cross(ox, oy, x, y, xb, yb)
        side_o = _cross(xa, ya, xb, yb, ox, oy)
        side_p = _cross(xa, ya, xb, yb, x, y)
        hit |= (side_a * side_b < 0) & (side_o * side_p < 0)
    return hit
