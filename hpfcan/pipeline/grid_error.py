"""The a-posteriori grid error of a planned path: the same planner on the grid of cell 2h.

A user has one grid, of cell side h. Its path differs from the converged path (h -> 0) by an
amount the planner cannot see on that grid alone. The classic Richardson-style estimate does
it with a second grid: if the path converges to first order, ``D(P_h, P_0) ~ C h`` and

    D(P_h, P_2h) ~ 2 C h - C h = C h ~ D(P_h, P_0),

so the Hausdorff distance of the path on h and its counterpart on a grid of twice the cell
size estimates how far the h path is from its limit (measured on the shipped scenarios: the
distance to the h/2 path is about half of it, as first order says, and bounded by it).

The counterpart is the planner's own answer on the 2h grid: its potential, its rho on S
(same radius and directions), its start and streamline. Tracing the 2h field from the h
path's point of S instead would isolate the field's error, but it misses what the grid does
to the start and the route. Measured on the shipped scenarios (30 random pairs each, grids of
0.1 to 0.0125 m, natively rasterised): both distances converge to first order (median
D(h, h/2) / D(h, 2h) 0.41 to 0.59 for both), and D(h, 2h) plus the route spread plus 2 cells
bounds D(h, h/2) on every pair that agrees or lies in the reported spread either way; of the
pairs the grid study could not explain, the own planning covers a streamline that leaves
0.10 m from an obstacle and fans out (0.6 m on the 2h grid against 0.21 m to h/2) and a route
that goes around another rack (6.7 m against 4.0 m), where the traced one gives 0.54 m for
the latter.

The 2h grid is made from the h grid (so it works for every input kind: scenario shapes,
raster maps, outside channel maps) by 2 x 2 blocks of cells:

- a 2h cell is free only if its four h cells are in the planning region; the 2h region is
  the largest 4-connected component of those (a passage one h cell wide closes);
- the conductivity of a 2h cell is the geometric mean of its four: ``ln gamma_2h`` is the
  mean of ``ln gamma`` over the block (the SNR in dB averaged);
- a trailing row or column of an odd grid is left out (outside the 2h grid);
- the streamline step and goal tolerance are twice the h planner's.

A start or goal in a 2h cell that is not free (or outside the 2h region), a failed 2h solve
or a 2h path that does not reach the goal gives no estimate: NaN, with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from hpfcan.errors import SolverError
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.potential import PotentialOperator, build_operator
from hpfcan.planning.start_circle import sample_start_circle
from hpfcan.planning.trajectory import Trajectory, trace_from_best_start

__all__ = ["NO_ESTIMATE", "CoarseGrid", "GridError", "coarse_grid", "grid_error"]


@dataclass(frozen=True, eq=False)
class GridError:
    """A path's grid error: `distance_m` [m] (NaN: no estimate, `reason` says why) and the
    2h path it was measured against (empty without one)."""

    distance_m: float
    reason: str = ""
    xy_m: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))


#: The estimate was not asked for (``planner.grid_error`` off).
NO_ESTIMATE = GridError(float("nan"), "not computed (planner.grid_error is off)")


@dataclass(frozen=True, eq=False)
class CoarseGrid:
    """The 2h planning grid of a map: its region and each planner's factored operator.

    `resolution_m` is 2h [m]; `step_m` and `goal_tolerance_m` the 2h streamline's [m].
    """

    resolution_m: float
    in_region: np.ndarray
    operators: dict[str, PotentialOperator]
    step_m: float
    goal_tolerance_m: float

    def contains(self, point_m) -> bool:
        """True when the point [m] lies in a cell of the 2h region."""
        ny, nx = self.in_region.shape
        ix, iy = np.floor(np.asarray(point_m, dtype=float) / self.resolution_m).astype(int)
        return bool(0 <= ix < nx and 0 <= iy < ny and self.in_region[iy, ix])


def _blocks(values: np.ndarray) -> np.ndarray:
    """The (ny // 2, 2, nx // 2, 2) view of the 2 x 2 blocks of a (ny, nx) array."""
    ny, nx = values.shape[0] // 2, values.shape[1] // 2
    return values[: 2 * ny, : 2 * nx].reshape(ny, 2, nx, 2)


def coarse_grid(
    in_region: np.ndarray,
    gammas: dict[str, np.ndarray],
    resolution_m: float,
    step_m: float,
    goal_tolerance_m: float,
) -> CoarseGrid | None:
    """The 2h grid of the h grid's planning region `in_region` (ny, nx) and conductivities
    `gammas` (planner -> (ny, nx), positive on the region), by the block rules of the module
    docstring; None when no 2h cell is free."""
    free = _blocks(np.asarray(in_region, dtype=bool)).all(axis=(1, 3))
    labels, count = ndimage.label(free)
    if count == 0:
        return None
    largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    region = labels == largest
    operators = {}
    for planner, gamma in gammas.items():
        log_gamma = np.log(np.where(in_region, gamma, 1.0))
        coarse = np.exp(_blocks(log_gamma).mean(axis=(1, 3)))
        operators[planner] = build_operator(
            coarse, region, 2 * resolution_m, f"{planner} (grid of 2 x {resolution_m:g} m)"
        )
    return CoarseGrid(2 * resolution_m, region, operators, 2 * step_m, 2 * goal_tolerance_m)


def grid_error(
    coarse: CoarseGrid | None,
    planner: str,
    start_m: np.ndarray,
    goal_m: np.ndarray,
    chosen: Trajectory,
    radius_m: float,
    directions: int,
    max_length_m: float,
) -> GridError:
    """The grid error of the `planner`'s `chosen` path (module docstring): the Hausdorff
    distance [m] to the same planner's path on the 2h grid (rho on S of radius `radius_m` [m]
    at `directions` points, its maximum, its streamline); NaN with the reason when there is
    none."""
    if coarse is None:
        return GridError(float("nan"), "the grid of twice the cell size has no free cell")
    if not chosen.reached:
        return GridError(float("nan"), f"the path did not reach the goal ({chosen.status})")
    cell = f"{coarse.resolution_m:g} m"
    for name, point in (("start", start_m), ("goal", goal_m)):
        if not coarse.contains(point):
            return GridError(
                float("nan"),
                f"the {name} ({point[0]:g}, {point[1]:g}) lies in a cell of the {cell} grid "
                "that is not free (one of its four cells is blocked, or a passage closes there)",
            )
    try:
        potential = coarse.operators[planner].solve(start_m, goal_m)
    except SolverError as err:
        return GridError(float("nan"), f"the potential on the {cell} grid failed: {err}")
    circle = sample_start_circle(potential, start_m, radius_m, directions)
    path = trace_from_best_start(
        potential,
        start_m,
        goal_m,
        circle,
        coarse.step_m,
        coarse.goal_tolerance_m,
        max_length_m,
    )
    if not path.reached:
        return GridError(
            float("nan"),
            f"the path on the {cell} grid did not reach the goal ({path.status})",
            path.xy_m,
        )
    return GridError(hausdorff_m(chosen.xy_m, path.xy_m), "", path.xy_m)
