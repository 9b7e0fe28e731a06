"""The naive baseline of the Monte-Carlo benchmark: a fresh sparse direct solve per pair.

For every start/goal pair it solves the same grounded system ``A x = b`` as the engine (the
start and goal point currents, :meth:`PotentialOperator.solve`) with
``scipy.sparse.linalg.spsolve`` (SuperLU with its default COLAMD ordering: order, factor and
solve again for every pair). That is what a straightforward implementation does; the engine
instead factors L once per map and answers the pairs with sparse triangular solves shared
by blocks of pairs (:mod:`hpfcan.planning.potential`). Assembly of L itself is not repeated
here, which only flatters the baseline. Everything else (normalisation, the accuracy check,
start circle, streamline, SNR sampling, metrics) is the same
:func:`hpfcan.pipeline.pair.solve_pairs` code.
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import scipy.sparse.linalg as spla

from hpfcan.pipeline import PlanningContext
from hpfcan.planning.potential import PotentialOperator

__all__ = ["NaiveDirichletOperator", "naive_context"]


class NaiveDirichletOperator(PotentialOperator):
    """A :class:`PotentialOperator` whose linear solve starts from scratch for every pair."""

    def _solve_reduced(self, nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``A^-1 b`` by one `spsolve` of the grounded system."""
        b = np.zeros(self.nodes - 1)
        np.add.at(b, nodes, values)
        return spla.spsolve(self.grounded_laplacian, b)

    def _solve_reduced_block(self, sources) -> np.ndarray:
        """One `spsolve` per right-hand side of the block (no shared passes)."""
        return np.array([self._solve_reduced(nodes, values) for nodes, values in sources])


def naive_context(ctx: PlanningContext) -> PlanningContext:
    """`ctx` with both operators replaced by their naive per-pair counterparts."""
    naive = {
        name: NaiveDirichletOperator(**{f.name: getattr(op, f.name) for f in fields(op)})
        for name, op in ctx.operators.items()
    }
    return replace(ctx, operators=naive)
