"""The naive baseline of the Monte-Carlo benchmark: a fresh sparse direct solve per pair.

For every start/goal pair it imposes the Dirichlet conditions phi(start) = 1, phi(goal) = 0
on the assembled finite-volume Laplacian L (drop the two rows and columns; the known values
move to the right-hand side, ``A phi_free = -L[free, start]``) and calls
``scipy.sparse.linalg.spsolve`` (SuperLU with its default COLAMD ordering: order, factor and
solve again for every pair). That is what a straightforward implementation does; the engine
instead factors L once per map and answers the pairs with triangular solves shared by
blocks of pairs (:mod:`hpfcan.planning.potential`). Assembly of L itself is not repeated
here, which only flatters the baseline. Everything after the potential (start circle,
streamline, SNR sampling, metrics) is the same :func:`hpfcan.pipeline.pair.solve_pairs` code.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import fields, replace

import numpy as np
import scipy.sparse.linalg as spla

from hpfcan.pipeline import PlanningContext
from hpfcan.planning.potential import PotentialField, PotentialOperator

__all__ = ["NaiveDirichletOperator", "naive_context"]


class NaiveDirichletOperator(PotentialOperator):
    """A :class:`PotentialOperator` that re-solves the Dirichlet problem from scratch per pair."""

    def solve_pairs(self, cell_pairs, block_size=None) -> Iterator[PotentialField]:
        """phi with phi(start) = 1, phi(goal) = 0 by one `spsolve` per pair (no blocks)."""
        for start_cell, goal_cell in cell_pairs:
            yield self._dirichlet_solve(start_cell, goal_cell)

    def _dirichlet_solve(self, start_cell, goal_cell) -> PotentialField:
        s, g = int(self.node_of[start_cell]), int(self.node_of[goal_cell])
        free = np.ones(self.nodes, dtype=bool)
        free[[s, g]] = False
        L = self.laplacian.tocsr()
        rows = L[free]
        A = rows[:, free].tocsc()
        b = -rows[:, [s]].toarray().ravel()
        phi_nodes = np.empty(self.nodes)
        phi_nodes[free] = spla.spsolve(A, b)
        phi_nodes[s], phi_nodes[g] = 1.0, 0.0
        return self._field(start_cell, goal_cell, phi_nodes)


def naive_context(ctx: PlanningContext) -> PlanningContext:
    """`ctx` with both operators replaced by their naive per-pair counterparts."""
    naive = {
        name: NaiveDirichletOperator(**{f.name: getattr(op, f.name) for f in fields(op)})
        for name, op in ctx.operators.items()
    }
    return replace(ctx, operators=naive)
