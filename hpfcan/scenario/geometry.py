"""Vectorised geometry of the scenario's obstacle shapes.

Two predicates serve the whole package: :func:`contains` (which points lie inside a shape,
used to rasterise the workspace) and :func:`crossed_by_rays` (which straight segments from one
common origin, the base station, to many points cross a shape, used by the channel models
for LOS/NLOS and wall losses). Points are given as separate coordinate arrays of any shape.

Three distances serve the robot's body: :func:`box_distance` (from grid cells to a shape, to grow
the obstacles by the body radius), :func:`segment_distance` (from each segment of a path to a
shape) and :func:`polyline_distance` (their least value, a path's clearance, compiled so that a
Monte-Carlo study pays microseconds per path). All are exact: the distance between two
disjoint closed polygonal sets is attained between a vertex of one and an edge of the other,
so it is the least point-to-segment distance over those pairs, and zero when they meet (an
edge crossing or one set inside the other).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.scenario.config import CircleObstacle, PolygonObstacle, RectangleObstacle

__all__ = [
    "box_distance",
    "contains",
    "crossed_by_rays",
    "pack_shapes",
    "polyline_clearance",
    "polygon_vertices",
    "polyline_distance",
    "segment_distance",
]

Shape = RectangleObstacle | CircleObstacle | PolygonObstacle
#: Relative margin of the bounding-box test of :func:`polyline_distance` (round-off is 1e-16).
_BOX_MARGIN = 1e-9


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


def _point_segment_distance(px, py, ax, ay, bx, by):
    """Distance from points p to the closed segments a-b (all arguments broadcast together)."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(length2 > 0, ((px - ax) * dx + (py - ay) * dy) / length2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(px - ax - t * dx, py - ay - t * dy)


def _segments_meet(ax, ay, bx, by, cx, cy, dx, dy):
    """True where the closed segments a-b and c-d share a point (collinear overlap included)."""
    d1 = _cross(cx, cy, dx, dy, ax, ay)
    d2 = _cross(cx, cy, dx, dy, bx, by)
    d3 = _cross(ax, ay, bx, by, cx, cy)
    d4 = _cross(ax, ay, bx, by, dx, dy)
    straddle = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    collinear = (d1 == 0) & (d2 == 0)
    overlap = (
        np.maximum(np.minimum(ax, bx), np.minimum(cx, dx))
        <= np.minimum(np.maximum(ax, bx), np.maximum(cx, dx))
    ) & (
        np.maximum(np.minimum(ay, by), np.minimum(cy, dy))
        <= np.minimum(np.maximum(ay, by), np.maximum(cy, dy))
    )
    return np.where(collinear, overlap, straddle)


def segment_distance(shape: Shape, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
    """Distance (K,) [m] from the closed segments a_m[k] -> b_m[k] ((K, 2) each) to `shape`.

    Zero where a segment touches or enters the shape. A disc: distance from its centre to the
    segment minus the radius; a polygon: see the module docstring.
    """
    a = np.asarray(a_m, dtype=float).reshape(-1, 2)
    b = np.asarray(b_m, dtype=float).reshape(-1, 2)
    ax, ay, bx, by = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    if isinstance(shape, CircleObstacle):
        cx, cy = shape.center_m
        centre = _point_segment_distance(cx, cy, ax, ay, bx, by)[:, 0]
        return np.maximum(centre - shape.radius_m, 0.0)
    v = polygon_vertices(shape)
    w = np.roll(v, -1, axis=0)
    vx, vy, wx, wy = v[:, 0], v[:, 1], w[:, 0], w[:, 1]
    gap = np.minimum.reduce(
        [
            _point_segment_distance(ax, ay, vx, vy, wx, wy),
            _point_segment_distance(bx, by, vx, vy, wx, wy),
            _point_segment_distance(vx, vy, ax, ay, bx, by),
            _point_segment_distance(wx, wy, ax, ay, bx, by),
        ]
    ).min(axis=1)
    meet = _segments_meet(ax, ay, bx, by, vx, vy, wx, wy).any(axis=1)
    meet |= contains(shape, a[:, 0], a[:, 1])
    return np.where(meet, 0.0, gap)


@dataclass(frozen=True, eq=False)
class PackedShapes:
    """Obstacle shapes as flat arrays for :func:`polyline_clearance` (:func:`pack_shapes`).

    `kind` (k,): 0 disc, 1 rectangle, 2 polygon; `params` (k, 4): a disc's (cx, cy, r, 0), a
    rectangle's (x0, y0, x1, y1), unused for a polygon; the vertices of shape s (rectangles
    counter-clockwise from `min_m`, as :func:`polygon_vertices`) are
    ``vertices[first[s]:first[s + 1]]``.
    """

    kind: np.ndarray
    params: np.ndarray
    first: np.ndarray
    vertices: np.ndarray


def pack_shapes(shapes) -> PackedShapes:
    """The shapes of `shapes` as a :class:`PackedShapes`."""
    kind = np.zeros(len(shapes), dtype=np.int64)
    params = np.zeros((len(shapes), 4))
    blocks = [np.zeros((0, 2))]
    for s, shape in enumerate(shapes):
        if isinstance(shape, CircleObstacle):
            params[s, :3] = (*shape.center_m, shape.radius_m)
            blocks.append(np.zeros((0, 2)))
            continue
        kind[s] = 1 if isinstance(shape, RectangleObstacle) else 2
        if kind[s] == 1:
            params[s] = (*shape.min_m, *shape.max_m)
        blocks.append(polygon_vertices(shape))
    first = np.cumsum([0] + [len(b) for b in blocks[1:]]).astype(np.int64)
    return PackedShapes(kind, params, first, np.ascontiguousarray(np.vstack(blocks)))


def polyline_clearance(packed: PackedShapes, xy_m: np.ndarray, size_m) -> float:
    """Least distance [m] from the polyline `xy_m` (K, 2) to the packed shapes and the border
    of the room ``[0, W] x [0, H]`` (`size_m`): the minimum of :func:`polyline_distance` over
    the shapes and ``max(0, least distance to the border)``, the same arithmetic in one
    compiled pass (each shape's segment loop also skips what cannot beat the least so far)."""
    xy = np.ascontiguousarray(xy_m, dtype=float).reshape(-1, 2)
    width, height = size_m
    return float(
        _polyline_clearance(
            xy, packed.kind, packed.params, packed.first, packed.vertices, width, height
        )
    )


@njit(cache=True)
def _inside_shape(kind, params, vertices, x, y):
    """Scalar :func:`contains` for a rectangle (closed box) or a polygon (even-odd rule)."""
    if kind == 1:
        return params[0] <= x <= params[2] and params[1] <= y <= params[3]
    inside = False
    n_v = vertices.shape[0]
    for e in range(n_v):
        xa, ya = vertices[e, 0], vertices[e, 1]
        xb, yb = vertices[(e + 1) % n_v, 0], vertices[(e + 1) % n_v, 1]
        if (ya > y) != (yb > y) and x < xa + (y - ya) * (xb - xa) / (yb - ya):
            inside = not inside
    return inside


#: Segments of a polyline per bounding box of :func:`_segment_boxes`.
_BLOCK = 16


@njit(cache=True)
def _segment_boxes(xy):
    """Bounding boxes (B, 4) ``(x0, y0, x1, y1)`` of the polyline's segments in blocks of
    :data:`_BLOCK` (block b: segments ``16 b .. 16 b + 15``, each from point k to point k + 1;
    a single point is one segment)."""
    last = xy.shape[0] - 1
    n_seg = max(last, 1)
    boxes = np.empty(((n_seg + _BLOCK - 1) // _BLOCK, 4))
    for b in range(boxes.shape[0]):
        k0 = b * _BLOCK
        x0 = x1 = xy[k0, 0]
        y0 = y1 = xy[k0, 1]
        for k in range(k0 + 1, min(k0 + _BLOCK, last) + 1):
            x0, x1 = min(x0, xy[k, 0]), max(x1, xy[k, 0])
            y0, y1 = min(y0, xy[k, 1]), max(y1, xy[k, 1])
        boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3] = x0, y0, x1, y1
    return boxes


@njit(cache=True)
def _polyline_clearance(xy, kind, params, first, vertices, width, height):
    """:func:`polyline_clearance`. Blocks of segments whose bounding box lies farther from a
    shape than the least distance so far (with the relative margin of
    :func:`_polyline_polygon_gap`) are skipped: they cannot lower it."""
    best = min(xy[:, 0].min(), xy[:, 1].min(), width - xy[:, 0].max(), height - xy[:, 1].max())
    best = max(best, 0.0)
    n_seg = max(xy.shape[0] - 1, 1)
    boxes = _segment_boxes(xy)
    for s in range(kind.shape[0]):
        if best == 0.0:
            return 0.0
        if kind[s] == 0:
            cx, cy, r = params[s, 0], params[s, 1], params[s, 2]
            for b in range(boxes.shape[0]):
                gap_x = max(boxes[b, 0] - cx, cx - boxes[b, 2], 0.0)
                gap_y = max(boxes[b, 1] - cy, cy - boxes[b, 3], 0.0)
                if (math.hypot(gap_x, gap_y) - r) * (1.0 - _BOX_MARGIN) > best:
                    continue
                for k in range(b * _BLOCK, min((b + 1) * _BLOCK, n_seg)):
                    j = min(k + 1, xy.shape[0] - 1)
                    d = _point_segment_gap(cx, cy, xy[k, 0], xy[k, 1], xy[j, 0], xy[j, 1])
                    best = min(best, max(d - r, 0.0))
            continue
        shape_vertices = vertices[first[s] : first[s + 1]]
        px0, py0 = shape_vertices[:, 0].min(), shape_vertices[:, 1].min()
        px1, py1 = shape_vertices[:, 0].max(), shape_vertices[:, 1].max()
        for b in range(boxes.shape[0]):
            # a point inside the shape lies in its bounding box
            if boxes[b, 2] < px0 or boxes[b, 0] > px1 or boxes[b, 3] < py0 or boxes[b, 1] > py1:
                continue
            for k in range(b * _BLOCK, min((b + 1) * _BLOCK, n_seg)):
                if _inside_shape(kind[s], params[s], shape_vertices, xy[k, 0], xy[k, 1]):
                    return 0.0
        best = min(best, _polyline_polygon_gap(xy, shape_vertices, best, boxes))
    return best


def polyline_distance(shape: Shape, xy_m: np.ndarray) -> float:
    """Least distance [m] from the polyline `xy_m` (K, 2) to `shape`: the minimum of
    :func:`segment_distance` over its segments (one point counts as one segment), the same
    arithmetic in one compiled pass over (segment, edge) pairs that stops at a contact."""
    xy = np.ascontiguousarray(xy_m, dtype=float).reshape(-1, 2)
    a, b = (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)
    if isinstance(shape, CircleObstacle):
        return float(segment_distance(shape, a, b).min())
    if contains(shape, a[:, 0], a[:, 1]).any():
        return 0.0
    vertices = np.ascontiguousarray(polygon_vertices(shape))
    return _polyline_polygon_gap(xy, vertices, np.inf, _segment_boxes(xy))


@njit(cache=True)
def _point_segment_gap(px, py, ax, ay, bx, by):
    """Scalar :func:`_point_segment_distance` (the same operations in the same order)."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = ((px - ax) * dx + (py - ay) * dy) / length2 if length2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


@njit(cache=True)
def _segments_touch(ax, ay, bx, by, cx, cy, dx, dy):
    """Scalar :func:`_segments_meet`."""
    d1 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d2 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    d3 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d4 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    if d1 == 0 and d2 == 0:
        return max(min(ax, bx), min(cx, dx)) <= min(max(ax, bx), max(cx, dx)) and max(
            min(ay, by), min(cy, dy)
        ) <= min(max(ay, by), max(cy, dy))
    return d1 * d2 <= 0 and d3 * d4 <= 0


@njit(cache=True)
def _polyline_polygon_gap(xy, vertices, bound, boxes):
    """Least distance from the segments of `xy` (a single point: one segment) to the polygon
    `vertices` (edges v_e -> v_e+1, closed), or `bound` when none is nearer; 0 as soon as a
    segment meets an edge.

    A block of segments (`boxes`, :func:`_segment_boxes`), then a segment, whose bounding box
    lies farther from the polygon's than the least distance so far (with a relative margin far
    above round-off) cannot lower it and is skipped.
    """
    n_seg = max(xy.shape[0] - 1, 1)
    n_v = vertices.shape[0]
    px0, py0 = vertices[:, 0].min(), vertices[:, 1].min()
    px1, py1 = vertices[:, 0].max(), vertices[:, 1].max()
    best = bound
    for blk in range(boxes.shape[0]):
        gap_x = max(px0 - boxes[blk, 2], boxes[blk, 0] - px1, 0.0)
        gap_y = max(py0 - boxes[blk, 3], boxes[blk, 1] - py1, 0.0)
        if math.hypot(gap_x, gap_y) * (1.0 - _BOX_MARGIN) > best:
            continue
        for k in range(blk * _BLOCK, min((blk + 1) * _BLOCK, n_seg)):
            ax, ay = xy[k, 0], xy[k, 1]
            j = min(k + 1, xy.shape[0] - 1)
            bx, by = xy[j, 0], xy[j, 1]
            gap_x = max(px0 - max(ax, bx), min(ax, bx) - px1, 0.0)
            gap_y = max(py0 - max(ay, by), min(ay, by) - py1, 0.0)
            if math.hypot(gap_x, gap_y) * (1.0 - _BOX_MARGIN) > best:
                continue
            for e in range(n_v):
                vx, vy = vertices[e, 0], vertices[e, 1]
                wx, wy = vertices[(e + 1) % n_v, 0], vertices[(e + 1) % n_v, 1]
                if _segments_touch(ax, ay, bx, by, vx, vy, wx, wy):
                    return 0.0
                best = min(
                    best,
                    _point_segment_gap(ax, ay, vx, vy, wx, wy),
                    _point_segment_gap(bx, by, vx, vy, wx, wy),
                    _point_segment_gap(vx, vy, ax, ay, bx, by),
                    _point_segment_gap(wx, wy, ax, ay, bx, by),
                )
    return best


def box_distance(shape: Shape, lo_m: np.ndarray, hi_m: np.ndarray) -> np.ndarray:
    """Distance (K,) [m] from the closed boxes [lo_m[k], hi_m[k]] ((K, 2) each) to `shape`.

    A rectangle: the gaps between the intervals in x and in y, ``hypot(gap_x, gap_y)``; a disc:
    the distance from its centre to the box minus the radius; a polygon: the least distance to
    the box's four edges, zero when a vertex of the polygon lies in the box.
    """
    lo = np.asarray(lo_m, dtype=float).reshape(-1, 2)
    hi = np.asarray(hi_m, dtype=float).reshape(-1, 2)
    if isinstance(shape, RectangleObstacle):
        low, high = np.asarray(shape.min_m), np.asarray(shape.max_m)
        gap = np.maximum(0.0, np.maximum(low - hi, lo - high))
        return np.hypot(gap[:, 0], gap[:, 1])
    if isinstance(shape, CircleObstacle):
        centre = np.asarray(shape.center_m)
        gap = np.maximum(0.0, np.maximum(lo - centre, centre - hi))
        return np.maximum(np.hypot(gap[:, 0], gap[:, 1]) - shape.radius_m, 0.0)
    corners = [lo, np.column_stack([hi[:, 0], lo[:, 1]]), hi, np.column_stack([lo[:, 0], hi[:, 1]])]
    edges = [segment_distance(shape, corners[k], corners[(k + 1) % 4]) for k in range(4)]
    v = polygon_vertices(shape)
    vertex_inside = (
        (v[None, :, 0] >= lo[:, :1])
        & (v[None, :, 0] <= hi[:, :1])
        & (v[None, :, 1] >= lo[:, 1:])
        & (v[None, :, 1] <= hi[:, 1:])
    ).any(axis=1)
    return np.where(vertex_inside, 0.0, np.minimum.reduce(edges))
