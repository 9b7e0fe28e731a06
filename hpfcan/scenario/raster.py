"""Raster obstacles (a robot map's cells): blocked planning cells, inflation, walls, clearance.

The map's cells are squares of side s (``resolution_m`` of the map) over the room, indexed
``[iy, ix]`` from the lower-left corner. `blocked` cells (occupied or unknown) stop the robot;
`occupied` cells also attenuate the radio signal by their `loss_db`.

- **Planning grid** (side h, a whole number k of times finer or coarser than s, equal by
  default): a planning cell is blocked when its box shares interior with a blocked map cell.
  Finer (h = s / k): each planning cell lies in one map cell and takes its state; coarser
  (h = k s): a planning cell is blocked when any of its k x k map cells is. Either way the
  blocked planning cells cover the blocked map cells exactly, with no cell blocked that does
  not touch one.
- **Inflation** by r: a planning cell is inflated when its closed box lies closer than r to
  the closed box of a blocked map cell. The box-to-box gap of two cells of one grid, offset by
  (di, dj) cells, is ``hypot(max(|di| - 1, 0), max(|dj| - 1, 0))`` cells, which is the
  centre-to-centre Euclidean distance transform of the blocked cells dilated by one cell in
  each direction (3 x 3): an exact gap for every cell in one EDT pass. A coarser planning cell
  takes the least gap of its k x k map cells.
- **Walls of the BS ray**: the segment from the BS to a point visits the map cells whose
  interior it passes through, in order (Amanatides-Woo traversal; a ray through a cell corner,
  to 1e-9 of a cell, steps diagonally and does not visit the two cells it only touches), from
  the BS's cell to the point's cell, both included. Each maximal run of consecutive occupied
  cells is one wall crossing (a wall several cells thick is one wall); its loss is the largest
  `loss_db` of its cells. Unknown cells do not attenuate and end a run.
- **Clearance**: the exact distance from a segment to the union of the blocked boxes, among
  the boundary cells (blocked cells with a 4-neighbour that is not blocked), found with a k-d
  tree of their centres and checked exactly against every box that can be closer than the
  nearest one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from scipy import ndimage

__all__ = ["RasterObstacles"]

#: A ray passing this close (in cells) to a cell corner passes through the corner.
_CORNER_TOLERANCE = 1e-9


@njit(cache=True)
def _ray_walls(occupied, loss_db, cell_m, ox, oy, px, py):
    """Wall crossings (count, summed loss, largest loss) of the rays (ox, oy) -> (px[k], py[k])."""
    ny, nx = occupied.shape
    n = px.shape[0]
    walls = np.zeros(n, dtype=np.int32)
    total = np.zeros(n)
    largest = np.zeros(n)
    u0 = ox / cell_m
    v0 = oy / cell_m
    for k in range(n):
        du = px[k] / cell_m - u0
        dv = py[k] / cell_m - v0
        ix = int(np.floor(u0)) if du >= 0 else int(np.ceil(u0)) - 1
        iy = int(np.floor(v0)) if dv >= 0 else int(np.ceil(v0)) - 1
        ix = min(max(ix, 0), nx - 1)
        iy = min(max(iy, 0), ny - 1)
        ex = min(max(int(np.floor(px[k] / cell_m)), 0), nx - 1)
        ey = min(max(int(np.floor(py[k] / cell_m)), 0), ny - 1)
        step_x = 1 if du > 0 else -1
        step_y = 1 if dv > 0 else -1
        inf = 1e300
        t_dx = abs(1.0 / du) if du != 0 else inf
        t_dy = abs(1.0 / dv) if dv != 0 else inf
        if du > 0:
            t_x = (ix + 1 - u0) / du
        elif du < 0:
            t_x = (ix - u0) / du
        else:
            t_x = inf
        if dv > 0:
            t_y = (iy + 1 - v0) / dv
        elif dv < 0:
            t_y = (iy - v0) / dv
        else:
            t_y = inf
        tol = _CORNER_TOLERANCE / max(abs(du), abs(dv), 1e-300)
        in_run = False
        run_loss = 0.0
        count = 0
        sum_loss = 0.0
        most = 0.0
        for _ in range(nx + ny + 2):
            if occupied[iy, ix]:
                if not in_run:
                    in_run = True
                    run_loss = 0.0
                run_loss = max(run_loss, loss_db[iy, ix])
            elif in_run:
                in_run = False
                count += 1
                sum_loss += run_loss
                most = max(most, run_loss)
            if (ix == ex and iy == ey) or (t_x > 1.0 and t_y > 1.0):
                break
            if abs(t_x - t_y) <= tol:
                ix += step_x
                iy += step_y
                t_x += t_dx
                t_y += t_dy
            elif t_x < t_y:
                ix += step_x
                t_x += t_dx
            else:
                iy += step_y
                t_y += t_dy
            if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                break
        if in_run:
            count += 1
            sum_loss += run_loss
            most = max(most, run_loss)
        walls[k] = count
        total[k] = sum_loss
        largest[k] = most
    return walls, total, largest


@njit(cache=True)
def _segment_box_distance(ax, ay, bx, by, x0, y0, x1, y1):
    """Distance from the segment a-b to the closed box [x0, x1] x [y0, y1] (0 if they meet)."""
    # Liang-Barsky clipping: does the segment meet the box?
    t0, t1 = 0.0, 1.0
    dx, dy = bx - ax, by - ay
    meets = True
    for p, q in ((-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)):
        if p == 0.0:
            if q < 0.0:
                meets = False
        else:
            t = q / p
            if p < 0.0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
    if meets and t0 <= t1:
        return 0.0
    best = np.inf
    for px, py in ((ax, ay), (bx, by)):
        gx = max(x0 - px, 0.0, px - x1)
        gy = max(y0 - py, 0.0, py - y1)
        best = min(best, np.hypot(gx, gy))
    length2 = dx * dx + dy * dy
    for cx, cy in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
        t = ((cx - ax) * dx + (cy - ay) * dy) / length2 if length2 > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        best = min(best, np.hypot(ax + t * dx - cx, ay + t * dy - cy))
    return best


@njit(cache=True)
def _candidate_distances(a, b, centres, offsets, members, half):
    """Least exact segment-to-box distance over each segment's candidate boxes."""
    out = np.empty(a.shape[0])
    for k in range(a.shape[0]):
        best = np.inf
        for j in range(offsets[k], offsets[k + 1]):
            cx, cy = centres[members[j], 0], centres[members[j], 1]
            d = _segment_box_distance(
                a[k, 0], a[k, 1], b[k, 0], b[k, 1], cx - half, cy - half, cx + half, cy + half
            )
            best = min(best, d)
        out[k] = best
    return out


def _box_gap_cells(blocked: np.ndarray) -> np.ndarray:
    """Gap (in cells) from every cell's closed box to the nearest blocked cell's closed box."""
    touching = ndimage.binary_dilation(blocked, structure=np.ones((3, 3), dtype=bool))
    return ndimage.distance_transform_edt(~touching)


@dataclass(frozen=True, eq=False)
class RasterObstacles:
    """The blocked and occupied cells of a map over the room; see the module docstring.

    Attributes
    ----------
    resolution_m : float
        Map cell side s [m].
    blocked : (ny, nx) bool ndarray
        Cells the robot may not enter (occupied or unknown).
    occupied : (ny, nx) bool ndarray
        Radio obstacles.
    loss_db : (ny, nx) float ndarray
        Penetration loss of each occupied cell [dB] (0 elsewhere).
    """

    resolution_m: float
    blocked: np.ndarray
    occupied: np.ndarray
    loss_db: np.ndarray

    def _ratio(self, h: float) -> tuple[int, bool]:
        """(k, finer): the planning grid of side h is k times finer (True) or coarser."""
        if h <= self.resolution_m:
            return round(self.resolution_m / h), True
        return round(h / self.resolution_m), False

    def planning_blocked(self, h: float, shape: tuple[int, int]) -> np.ndarray:
        """Planning cells (of side `h`, grid `shape`) that share interior with a blocked cell."""
        k, finer = self._ratio(h)
        if finer:
            out = np.repeat(np.repeat(self.blocked, k, axis=0), k, axis=1)
        else:
            ny, nx = self.blocked.shape
            out = self.blocked.reshape(ny // k, k, nx // k, k).any(axis=(1, 3))
        if out.shape != tuple(shape):
            raise ValueError(f"map raster {out.shape} does not match the planning grid {shape}")
        return out

    def inflated(self, h: float, shape: tuple[int, int], inflation_m: float) -> np.ndarray:
        """Planning cells whose closed box lies closer than `inflation_m` to a blocked box."""
        k, finer = self._ratio(h)
        if not self.blocked.any():
            return np.zeros(shape, dtype=bool)
        if finer:
            gap_m = _box_gap_cells(self.planning_blocked(h, shape)) * h
        else:
            ny, nx = self.blocked.shape
            fine_gap = _box_gap_cells(self.blocked) * self.resolution_m
            gap_m = fine_gap.reshape(ny // k, k, nx // k, k).min(axis=(1, 3))
        return gap_m < inflation_m

    def wall_crossings(self, origin_m, x: np.ndarray, y: np.ndarray):
        """(walls, summed loss [dB], largest loss [dB]) of the BS rays origin -> (x, y)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        shape = np.broadcast(x, y).shape
        px = np.ascontiguousarray(np.broadcast_to(x, shape).ravel())
        py = np.ascontiguousarray(np.broadcast_to(y, shape).ravel())
        walls, total, largest = _ray_walls(
            self.occupied,
            self.loss_db,
            float(self.resolution_m),
            float(origin_m[0]),
            float(origin_m[1]),
            px,
            py,
        )
        return walls.reshape(shape), total.reshape(shape), largest.reshape(shape)

    @cached_property
    def _boundary(self):
        """k-d tree of the centres of the blocked cells that border a non-blocked cell."""
        from scipy.spatial import cKDTree

        inner = ndimage.binary_erosion(self.blocked, border_value=1)
        iy, ix = np.nonzero(self.blocked & ~inner)
        centres = np.column_stack([(ix + 0.5) * self.resolution_m, (iy + 0.5) * self.resolution_m])
        return centres, (cKDTree(centres) if len(centres) else None)

    def segment_distance(self, a_m: np.ndarray, b_m: np.ndarray) -> np.ndarray:
        """Exact distance (K,) [m] from the segments a_m[k] -> b_m[k] to the blocked cells."""
        a = np.ascontiguousarray(np.asarray(a_m, dtype=float).reshape(-1, 2))
        b = np.ascontiguousarray(np.asarray(b_m, dtype=float).reshape(-1, 2))
        centres, tree = self._boundary
        if tree is None:
            return np.full(len(a), np.inf)
        half = 0.5 * self.resolution_m
        mid = 0.5 * (a + b)
        reach = 0.5 * np.hypot(*(b - a).T)
        _, nearest = tree.query(mid)
        first = np.arange(len(a) + 1)
        upper = _candidate_distances(a, b, centres, first, nearest.astype(np.int64), half)
        radius = upper + reach + half * np.sqrt(2.0) + 1e-12
        lists = tree.query_ball_point(mid, radius, return_sorted=False)
        counts = np.fromiter((len(m) for m in lists), dtype=np.int64, count=len(lists))
        offsets = np.concatenate([[0], np.cumsum(counts)])
        members = np.fromiter((j for m in lists for j in m), dtype=np.int64, count=offsets[-1])
        return np.minimum(upper, _candidate_distances(a, b, centres, offsets, members, half))

    def anchors(self, h: float, in_region: np.ndarray) -> np.ndarray:
        """One point (m, 2) [m] inside each hole the map's cells make in the planning region.

        A hole is an 8-connected component of the planning cells outside `in_region` that
        holds a blocked map cell and does not touch the room border.
        """
        outside = ~np.asarray(in_region, dtype=bool)
        labels, count = ndimage.label(outside, structure=np.ones((3, 3), dtype=bool))
        if count == 0:
            return np.zeros((0, 2))
        ny, nx = labels.shape
        border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
        blocked = self.planning_blocked(h, labels.shape)
        holding = np.unique(labels[blocked & outside])
        keep = np.setdiff1d(holding[holding > 0], border)
        if keep.size == 0:
            return np.zeros((0, 2))
        flat = labels.ravel()
        order = np.argsort(flat, kind="stable")
        first = order[np.searchsorted(flat[order], keep)]
        iy, ix = np.divmod(first, nx)
        return np.column_stack([(ix + 0.5) * h, (iy + 0.5) * h])
