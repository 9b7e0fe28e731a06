"""The 'before' of the start-circle benchmark: the planner as it was before the near-field fix.

Kept only here, as the per-pair cost baseline: a single-cell source and sink (the start and
goal cells' centres, one dipole solve, no accuracy check), and rho on S from the plain
bilinear interpolation of the lattice field times the conductivity of the cell holding each
point (the grid-snapped start direction of issue 9). Everything else is the same
:func:`hpfcan.pipeline.pair.solve_pair`.
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from hpfcan.errors import SolverError
from hpfcan.pipeline import PlanningContext
from hpfcan.planning.potential import PotentialField, PotentialOperator, _potential_on_grid
from hpfcan.planning.start_circle import StartCircle
from hpfcan.planning.trajectory import gradient_at
from hpfcan.scenario.grid import cell_index

__all__ = ["GridSnappedOperator", "grid_snapped_context", "grid_snapped_start_circle"]


class GridSnappedOperator(PotentialOperator):
    """Unit current from the start cell to the goal cell (one dipole solve, no check)."""

    def solve_pairs(self, point_pairs, block_size=None):
        """One :meth:`solve` per pair (no blocks), a SolverError in place of a failed pair."""
        for start_m, goal_m in point_pairs:
            try:
                yield self.solve(start_m, goal_m)
            except SolverError as err:
                yield err

    def solve(self, start_m, goal_m) -> PotentialField:
        start_cell, goal_cell = self.cell_of(start_m), self.cell_of(goal_m)
        s, g = int(self.node_of[start_cell]), int(self.node_of[goal_cell])
        nodes = np.array([s, g])
        keep = nodes != self.ground
        reduced = nodes[keep] - (nodes[keep] > self.ground)
        x = self.factor.solve_sparse(reduced, np.array([1.0, -1.0])[keep])
        x = np.insert(x, self.ground, 0.0)
        span = x[s] - x[g]
        phi, grad_x, grad_y, low, high = _potential_on_grid(
            self.in_region, self.weight_x, self.weight_y, x, x[g], span, self.resolution_m
        )
        if low < -1e-9 or high > 1 + 1e-9:
            raise SolverError("maximum principle")
        return PotentialField(self, start_cell, goal_cell, phi, grad_x, grad_y, 1 / span)


def grid_snapped_start_circle(field, start_m, radius_m, directions) -> StartCircle:
    """rho = gamma(cell) |I_h grad phi| on S, the sampling before the near-field correction."""
    op = field.operator
    angles = np.arange(directions) * 360.0 / directions
    rad = np.deg2rad(angles)
    start = np.asarray(start_m, dtype=float)
    points = start + radius_m * np.column_stack([np.cos(rad), np.sin(rad)])
    h = op.resolution_m
    ny, nx = op.shape
    iy, ix = cell_index(points, h, op.shape)
    ray = start + np.linspace(0, 1, 9)[:, None, None] * (points - start)
    inside = (ray >= 0).all(axis=-1) & (ray[..., 0] < nx * h) & (ray[..., 1] < ny * h)
    ray_iy, ray_ix = cell_index(ray, h, op.shape)
    free = np.all(inside & op.in_region[ray_iy, ray_ix], axis=0)
    grad = gradient_at(field, points)
    rho = np.where(free, op.gamma[iy, ix] * np.hypot(grad[:, 0], grad[:, 1]), np.nan)
    return StartCircle(angles, points, rho)


def grid_snapped_context(ctx: PlanningContext) -> PlanningContext:
    """`ctx` with both operators replaced by grid-snapped ones sharing their factors."""
    snapped = {}
    for name, op in ctx.operators.items():
        snapped[name] = GridSnappedOperator(**{f.name: getattr(op, f.name) for f in fields(op)})
        snapped[name].__dict__["factor"] = op.factor  # same map-level work, shared
    return replace(ctx, operators=snapped)
