"""The workspace grid: cell centres, the rasterised obstacles, the robot's configuration space.

Axis order everywhere in hpfcan: arrays over the grid are indexed ``[iy, ix]`` (row = y).
Cell ``(iy, ix)`` covers ``[ix h, (ix+1) h] x [iy h, (iy+1) h]`` with its centre at
``((ix + 0.5) h, (iy + 0.5) h)``; a cell is `blocked` (physically) when its centre lies inside
an obstacle. Free cells are connected through their four faces (the stencil of the potential
solver).

Configuration space (a round body of radius r = `inflation_m`, ``planner.inflation_m``): the
planner moves the body's centre, which must keep a distance of at least r from every obstacle
and from the room border. A streamline runs anywhere inside the free cells, not only through
their centres, so a cell is free for the centre only if *all* of it is far enough: a cell is
`inflated` (blocked for planning) when its closed box comes closer than r to an obstacle's
exact shape or to the border, ``dist(cell, obstacle) < r``
(:func:`~hpfcan.scenario.geometry.box_distance`).
Then every point of every free cell, hence every path that stays in free cells, has a
clearance of at least r. Testing the cell centre instead would let a path pass up to
``h / sqrt(2)`` closer. With r = 0 the configuration space is the physical grid. The
channel never sees the inflation: radio waves meet the physical obstacles only.

A robot map (``workspace.map``) adds raster obstacles (:mod:`hpfcan.scenario.raster`, which
says how a planning grid finer or coarser than the map stays exact): its blocked cells block
the planning cells they share interior with, inflation grows them by the same box-distance
rule, and clearances are measured to their cells.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from hpfcan.errors import WorkspaceError
from hpfcan.scenario.config import CircleObstacle, ScenarioConfig, WorkspaceConfig
from hpfcan.scenario.geometry import (
    PackedShapes,
    box_distance,
    contains,
    pack_shapes,
    polygon_vertices,
    polyline_clearance,
    segment_distance,
)
from hpfcan.scenario.grid import cell_index
from hpfcan.scenario.raster import RasterObstacles

__all__ = ["Workspace", "build_workspace", "check_agent", "map_raster"]


@dataclass(frozen=True, eq=False)
class Workspace:
    """Rasterised room.

    Attributes
    ----------
    resolution_m : float
        Cell side h [m].
    x_m : (nx,) ndarray
        Cell-centre x coordinates [m].
    y_m : (ny,) ndarray
        Cell-centre y coordinates [m].
    blocked : (ny, nx) bool ndarray
        True inside obstacles (cell centre inside an obstacle shape).
    region : (ny, nx) int ndarray
        Label of the 4-connected region of each cell free for planning (0 where `inflated`).
    obstacle_id : (ny, nx) int ndarray
        Index of the obstacle that blocks a cell (-1 for cells that are not `blocked`).
    inflated : (ny, nx) bool ndarray
        Cells blocked for the body's centre: closer than `inflation_m` to an obstacle or the
        border (equal to `blocked` when `inflation_m` is 0).
    inflation_m : float
        Radius r the obstacles and the border are grown by [m].
    obstacles : tuple
        The physical obstacle shapes (``workspace.obstacles``), for exact clearances.
    raster : RasterObstacles or None
        The cells of ``workspace.map`` (None without a map).
    """

    resolution_m: float
    x_m: np.ndarray
    y_m: np.ndarray
    blocked: np.ndarray
    region: np.ndarray
    obstacle_id: np.ndarray
    inflated: np.ndarray
    inflation_m: float = 0.0
    obstacles: tuple = ()
    raster: RasterObstacles | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (ny, nx)."""
        return self.blocked.shape

    @property
    def size_m(self) -> tuple[float, float]:
        """Room extent (width, height) [m]."""
        ny, nx = self.shape
        return nx * self.resolution_m, ny * self.resolution_m

    def cell_of(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        """Indices (iy, ix) of the cells holding the points `xy_m` (..., 2), clipped to the grid."""
        return cell_index(xy_m, self.resolution_m, self.shape)

    def is_free(self, xy_m) -> np.ndarray:
        """True for points inside the room and in a cell free for planning (not `inflated`)."""
        xy = np.asarray(xy_m, dtype=float)
        width, height = self.size_m
        inside = (
            (xy[..., 0] >= 0) & (xy[..., 0] < width) & (xy[..., 1] >= 0) & (xy[..., 1] < height)
        )
        iy, ix = self.cell_of(xy)
        return inside & ~self.inflated[iy, ix]

    def region_of(self, xy_m) -> np.ndarray:
        """Planning-region label at the points (0 where inflated)."""
        iy, ix = self.cell_of(xy_m)
        return self.region[iy, ix]

    def free_fraction(self) -> float:
        """Share of cells free for planning."""
        return float(1.0 - self.inflated.mean())

    def obstacle_distances_m(self, xy_m) -> np.ndarray:
        """Distance [m] from one point to every obstacle (k,), the map's cells (when there is a
        map) and, last, to the room border."""
        return self.clearances_m(np.asarray(xy_m, dtype=float).reshape(1, 2))[0]

    def clearances_m(self, xy_m: np.ndarray) -> np.ndarray:
        """Distances (K - 1, k + 1) [m] from each segment of a polyline (K, 2) to each obstacle,
        then (with a map, one more column) to the map's blocked cells, and (last column) to the
        room border; a single point counts as one segment."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        a, b = (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)
        width, height = self.size_m
        border = np.minimum.reduce(
            [
                np.minimum(a[:, 0], b[:, 0]),
                np.minimum(a[:, 1], b[:, 1]),
                width - np.maximum(a[:, 0], b[:, 0]),
                height - np.maximum(a[:, 1], b[:, 1]),
            ]
        )
        columns = [segment_distance(shape, a, b) for shape in self.obstacles]
        if self.raster is not None:
            columns.append(self.raster.segment_distance(a, b))
        return np.column_stack([*columns, np.maximum(border, 0.0)])

    @cached_property
    def packed_obstacles(self) -> PackedShapes:
        """The physical obstacle shapes packed once for :meth:`clearance_m`."""
        return pack_shapes(self.obstacles)

    def clearance_m(self, xy_m: np.ndarray) -> float:
        """Least distance [m] from a polyline (K, 2) to the physical obstacles, the map's
        blocked cells and the border: the minimum of :meth:`clearances_m`, one compiled pass
        over the shapes (:func:`~hpfcan.scenario.geometry.polyline_clearance`)."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        gap = polyline_clearance(self.packed_obstacles, xy, self.size_m)
        if self.raster is not None:
            a, b = (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)
            gap = min(gap, float(self.raster.segment_distance(a, b).min()))
        return gap

    def summary(self) -> str:
        """One line for the CLI."""
        ny, nx = self.shape
        width, height = self.size_m
        grown = (
            f", obstacles grown by {self.inflation_m:g} m for the body" if self.inflation_m else ""
        )
        return (
            f"workspace {width:g} x {height:g} m, {nx} x {ny} cells of {self.resolution_m:g} m, "
            f"{100 * self.free_fraction():.1f} % free{grown}, "
            f"{int(self.region.max())} free region(s)"
        )


def _bounding_box(shape) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(shape, CircleObstacle):
        centre = np.asarray(shape.center_m)
        return centre - shape.radius_m, centre + shape.radius_m
    vertices = polygon_vertices(shape)
    return vertices.min(axis=0), vertices.max(axis=0)


def _inflate(cfg: WorkspaceConfig, blocked: np.ndarray, inflation_m: float) -> np.ndarray:
    """Cells whose box lies closer than `inflation_m` to an obstacle or the border."""
    h = cfg.resolution_m
    ny, nx = blocked.shape
    out = blocked.copy()
    edge_x = np.arange(nx + 1) * h
    edge_y = np.arange(ny + 1) * h
    width, height = nx * h, ny * h
    near_x = (edge_x[:-1] < inflation_m) | (width - edge_x[1:] < inflation_m)
    near_y = (edge_y[:-1] < inflation_m) | (height - edge_y[1:] < inflation_m)
    out[near_y, :] = True
    out[:, near_x] = True
    for shape in cfg.obstacles:
        lo, hi = _bounding_box(shape)
        i0, j0 = (np.floor((lo - inflation_m) / h).astype(int) - 1).clip(0)
        i1 = min(int(np.ceil((hi[0] + inflation_m) / h)) + 1, nx)
        j1 = min(int(np.ceil((hi[1] + inflation_m) / h)) + 1, ny)
        if i0 >= i1 or j0 >= j1:
            continue
        ix, iy = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1))
        box_lo = np.column_stack([edge_x[ix.ravel()], edge_y[iy.ravel()]])
        box_hi = np.column_stack([edge_x[ix.ravel() + 1], edge_y[iy.ravel() + 1]])
        near = (box_distance(shape, box_lo, box_hi) < inflation_m).reshape(ix.shape)
        out[j0:j1, i0:i1] |= near
    return out


def map_raster(cfg: WorkspaceConfig) -> RasterObstacles | None:
    """The raster obstacles of ``cfg.map`` with their ``map_loss_db`` (None without a map)."""
    occupancy = cfg.occupancy
    if occupancy is None:
        return None
    return RasterObstacles(
        occupancy.resolution_m,
        occupancy.blocked,
        occupancy.occupied,
        occupancy.loss_db(cfg.map_loss_db),
    )


def build_workspace(cfg: WorkspaceConfig, inflation_m: float = 0.0) -> Workspace:
    """Rasterise the obstacles of `cfg` (shapes and map), grow them by `inflation_m` [m], label
    the free regions."""
    nx, ny = cfg.shape_xy
    h = cfg.resolution_m
    x_m = (np.arange(nx) + 0.5) * h
    y_m = (np.arange(ny) + 0.5) * h
    xx, yy = np.meshgrid(x_m, y_m)
    obstacle_id = np.full((ny, nx), -1, dtype=np.int32)
    for index, shape in enumerate(cfg.obstacles):
        obstacle_id[contains(shape, xx, yy) & (obstacle_id < 0)] = index
    blocked = obstacle_id >= 0
    raster = map_raster(cfg)
    if raster is not None:
        blocked |= raster.planning_blocked(h, (ny, nx))
    inflated = _inflate(cfg, blocked, inflation_m) if inflation_m > 0 else blocked
    if raster is not None and inflation_m > 0:
        inflated |= raster.inflated(h, (ny, nx), inflation_m)
    region, _ = ndimage.label(~inflated)  # default structure: 4-connectivity
    return Workspace(
        h,
        x_m,
        y_m,
        blocked,
        region.astype(np.int32),
        obstacle_id,
        inflated,
        float(inflation_m),
        tuple(cfg.obstacles),
        raster,
    )


def _nearest_obstacle_name(ws: Workspace, cfg: ScenarioConfig, point: np.ndarray) -> str:
    distances = ws.obstacle_distances_m(point)
    index = int(np.argmin(distances))
    if index == len(distances) - 1:
        return "the room border"
    if index == len(cfg.workspace.obstacles):
        return f"the blocked cells of workspace.map ({cfg.workspace.map})"
    return f"workspace.obstacles[{index}] ({cfg.workspace.obstacles[index].shape})"


def check_agent(ws: Workspace, cfg: ScenarioConfig, start_m=None, goal_m=None) -> None:
    """Raise WorkspaceError unless start and goal lie in free cells of one free region.

    Without `start_m` and `goal_m`, every robot of the scenario is checked, and all must share
    the free region of the first robot's start. Messages name the scenario's file
    (:attr:`ScenarioConfig.source`) and the field.
    """
    if start_m is not None or goal_m is not None:
        agent = cfg.robot_fields[0][1]
        start = agent.start_m if start_m is None else start_m
        goal = agent.goal_m if goal_m is None else goal_m
        _check_pair(ws, cfg, "agent", np.asarray(start, float), np.asarray(goal, float))
        return
    first = np.asarray(cfg.robot_fields[0][1].start_m, dtype=float)
    for label, agent in cfg.robot_fields:
        start = np.asarray(agent.start_m, dtype=float)
        _check_pair(ws, cfg, label, start, np.asarray(agent.goal_m, dtype=float))
        if ws.region_of(start) != ws.region_of(first):
            raise WorkspaceError(
                f"{cfg.source}: {label}.start_m: ({start[0]:g}, {start[1]:g}) lies in another "
                f"free region than {cfg.robot_fields[0][0]}.start_m; all robots must share one"
            )


def _check_pair(ws: Workspace, cfg: ScenarioConfig, label: str, start, goal) -> None:
    for name, point in (("start_m", start), ("goal_m", goal)):
        if ws.is_free(point):
            continue
        iy, ix = ws.cell_of(point)
        index = int(ws.obstacle_id[iy, ix])
        width, height = ws.size_m
        if not (0 <= point[0] < width and 0 <= point[1] < height):
            what = "outside the workspace"
        elif ws.blocked[iy, ix] and index < 0:
            what = f"in an occupied or unknown cell of workspace.map ({cfg.workspace.map})"
        elif index >= 0:
            what = (
                f"inside obstacle workspace.obstacles[{index}] "
                f"({cfg.workspace.obstacles[index].shape})"
            )
        else:
            what = (
                f"within planner.inflation_m = {ws.inflation_m:g} m (the robot's body) of "
                f"{_nearest_obstacle_name(ws, cfg, point)}, in the grown obstacles"
            )
        raise WorkspaceError(
            f"{cfg.source}: {label}.{name}: ({point[0]:g}, {point[1]:g}) lies {what}; "
            "move it to free space"
        )
    if ws.region_of(start) != ws.region_of(goal):
        grown = (
            f" grown by planner.inflation_m = {ws.inflation_m:g} m (the robot's body)"
            if ws.inflation_m
            else ""
        )
        raise WorkspaceError(
            f"{cfg.source}: {label}.goal_m: ({goal[0]:g}, {goal[1]:g}) cannot be reached from "
            f"{label}.start_m ({start[0]:g}, {start[1]:g}): obstacles{grown} separate them into "
            "different free regions"
        )
