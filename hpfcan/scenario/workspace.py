"""The workspace grid: cell centres, the rasterised obstacle mask and the free regions.

Axis order everywhere in hpfcan: arrays over the grid are indexed ``[iy, ix]`` (row = y).
Cell ``(iy, ix)`` covers ``[ix h, (ix+1) h] x [iy h, (iy+1) h]`` with its centre at
``((ix + 0.5) h, (iy + 0.5) h)``; a cell is blocked when its centre lies inside an obstacle.
Free cells are connected through their four faces (the stencil of the potential solver).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hpfcan.errors import WorkspaceError
from hpfcan.scenario.config import ScenarioConfig, WorkspaceConfig
from hpfcan.scenario.geometry import contains
from hpfcan.scenario.grid import cell_index

__all__ = ["Workspace", "build_workspace", "check_agent"]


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
        True inside obstacles.
    region : (ny, nx) int ndarray
        Label of the 4-connected free region of each cell (0 for blocked cells).
    obstacle_id : (ny, nx) int ndarray
        Index of the obstacle that blocks a cell (-1 for free cells).
    """

    resolution_m: float
    x_m: np.ndarray
    y_m: np.ndarray
    blocked: np.ndarray
    region: np.ndarray
    obstacle_id: np.ndarray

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
        """True for points inside the room and in a free cell."""
        xy = np.asarray(xy_m, dtype=float)
        width, height = self.size_m
        inside = (
            (xy[..., 0] >= 0) & (xy[..., 0] < width) & (xy[..., 1] >= 0) & (xy[..., 1] < height)
        )
        iy, ix = self.cell_of(xy)
        return inside & ~self.blocked[iy, ix]

    def region_of(self, xy_m) -> np.ndarray:
        """Free-region label at the points (0 where blocked)."""
        iy, ix = self.cell_of(xy_m)
        return self.region[iy, ix]

    def free_fraction(self) -> float:
        """Share of cells that are free."""
        return float(1.0 - self.blocked.mean())

    def summary(self) -> str:
        """One line for the CLI."""
        ny, nx = self.shape
        width, height = self.size_m
        return (
            f"workspace {width:g} x {height:g} m, {nx} x {ny} cells of {self.resolution_m:g} m, "
            f"{100 * self.free_fraction():.1f} % free, {int(self.region.max())} free region(s)"
        )


def build_workspace(cfg: WorkspaceConfig) -> Workspace:
    """Rasterise the obstacles of `cfg` and label the 4-connected free regions."""
    nx, ny = cfg.shape_xy
    h = cfg.resolution_m
    x_m = (np.arange(nx) + 0.5) * h
    y_m = (np.arange(ny) + 0.5) * h
    xx, yy = np.meshgrid(x_m, y_m)
    obstacle_id = np.full((ny, nx), -1, dtype=np.int32)
    for index, shape in enumerate(cfg.obstacles):
        obstacle_id[contains(shape, xx, yy) & (obstacle_id < 0)] = index
    blocked = obstacle_id >= 0
    region, _ = ndimage.label(~blocked)  # default structure: 4-connectivity
    return Workspace(h, x_m, y_m, blocked, region.astype(np.int32), obstacle_id)


def check_agent(ws: Workspace, cfg: ScenarioConfig, start_m=None, goal_m=None) -> None:
    """Raise WorkspaceError unless start and goal lie in free cells of one free region.

    Without `start_m` and `goal_m`, every robot of the scenario is checked, and all must share
    the free region of the first robot's start.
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
                f"{label}.start_m: ({start[0]:g}, {start[1]:g}) lies in another free region "
                f"than {cfg.robot_fields[0][0]}.start_m; all robots must share one region"
            )


def _check_pair(ws: Workspace, cfg: ScenarioConfig, label: str, start, goal) -> None:
    for name, point in (("start_m", start), ("goal_m", goal)):
        if not ws.is_free(point):
            iy, ix = ws.cell_of(point)
            index = int(ws.obstacle_id[iy, ix])
            what = (
                f"inside obstacle workspace.obstacles[{index}] "
                f"({cfg.workspace.obstacles[index].shape})"
                if index >= 0
                else "outside the workspace"
            )
            raise WorkspaceError(
                f"{label}.{name}: ({point[0]:g}, {point[1]:g}) lies {what}; move it to free space"
            )
    if ws.region_of(start) != ws.region_of(goal):
        raise WorkspaceError(
            f"{label}.goal_m: ({goal[0]:g}, {goal[1]:g}) cannot be reached from {label}.start_m "
            f"({start[0]:g}, {start[1]:g}): obstacles separate them into different free regions"
        )
