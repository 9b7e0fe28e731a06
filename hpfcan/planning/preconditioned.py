"""Solving on a changed map without a new factor: conjugate gradients preconditioned by the
factor of a nearby map.

A re-plan on a re-predicted map (:mod:`hpfcan.methods.csi_online`) needs the grounded
operator ``A'`` of the new conductivity; the map differs from a map already factored
(``A = L D L^T``, :class:`~hpfcan.planning.potential.LDLFactor`) by a bounded ratio of face
conductances. Both are weighted graph Laplacians of the same grid with the same node
grounded, so for every x the Rayleigh quotient

    x^T A' x / x^T A x = sum_f w'_f (dx_f)^2 / sum_f w_f (dx_f)^2  in  [min w'/w, max w'/w]

and the condition number of ``A^-1 A'`` is at most ``kappa = max(w'/w) / min(w'/w)``
(:func:`condition_bound`; the scale of either map cancels). Conjugate gradients
preconditioned by ``A^-1`` (one solve on the old factor and one sparse product per
iteration) reduce the ``A'``-norm error by ``2 ((sqrt(kappa) - 1) / (sqrt(kappa) + 1))^k``
after k iterations (the residual criterion below takes a few more): measured on the
partial-CSI study's maps, 10 to 14 iterations for kappa <= 1.5 and about 25 for kappa = 4 to
a relative residual of 1e-12.

The accuracy check's ``max(A'^-1 d)`` needs no solve to full accuracy, only a rigorous upper
bound (:meth:`PreconditionedSolver.max_of_solve`: an iterate whose true residual is within
:data:`GAIN_TOLERANCE` of d entrywise, since ``A'^-1 >= 0``): about 7 iterations instead of
20.

When it pays (:data:`MAX_KAPPA`): on the default 200 x 200 grid one iteration costs about
2.5 ms of CPU (a dense solve on a factor of 0.75 M entries), a new SuperLU factor about
0.08 s on the ordering of the last one (:func:`factor_like`), i.e. some 30 iterations; a
re-plan by iteration needs the pair's potential (10 to 25 iterations) and the bound, so the
iteration is the cheaper choice up to kappa about 2.

:class:`PreconditionedSolver` has the solve interface of
:class:`~hpfcan.planning.potential.LDLFactor` that
:class:`~hpfcan.planning.potential.PotentialOperator` uses (``solve``, ``solve_block``), so
an operator made by :func:`solve_on_factor` goes through the operator's own a-posteriori
accuracy check (and refinement) unchanged: a field it returns is accurate to the same
:data:`~hpfcan.planning.potential.ACCURACY_TOL` as one solved on its own factor. A solve that
does not reach :data:`RELATIVE_RESIDUAL` in :data:`MAX_ITERATIONS` raises
:class:`NotConvergedError`; the caller factors the new map instead.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from hpfcan.planning.potential import LDLFactor, PotentialOperator

__all__ = [
    "GAIN_TOLERANCE",
    "MAX_ITERATIONS",
    "MAX_KAPPA",
    "RELATIVE_RESIDUAL",
    "NotConvergedError",
    "PreconditionedSolver",
    "condition_bound",
    "factor_like",
    "solve_on_factor",
]

#: Stop when ``||A' x - b||_2 <= RELATIVE_RESIDUAL ||b||_2``.
RELATIVE_RESIDUAL = 1e-12
#: Iterations before a solve counts as not converged (kappa up to about 60).
MAX_ITERATIONS = 100
#: ``eps`` at which the bound on ``max(A'^-1 d)`` of the a-posteriori check stops
#: (:meth:`PreconditionedSolver.max_of_solve`): at most ``1 / (1 - eps)``, a third, too high.
#: The check's estimates are ~1e-9 against its tolerance of 1e-6, so a third is immaterial,
#: and it saves four of the eleven iterations a bound to 1e-3 takes.
GAIN_TOLERANCE = 0.25
#: Largest :func:`condition_bound` for which solving by iteration beats a new factor.
MAX_KAPPA = 2.0


def _inner(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sum(a * b))


def _norm(a: np.ndarray) -> float:
    return math.sqrt(_inner(a, a))


class NotConvergedError(ArithmeticError):
    """The preconditioned iteration did not reach its tolerance: factor the map instead."""


@dataclass(frozen=True, eq=False)
class PreconditionedSolver:
    """``A'^-1 b`` by conjugate gradients preconditioned by the factor of a nearby ``A``.

    Attributes
    ----------
    matrix : (n, n) sparse matrix
        The grounded operator ``A'`` (CSR).
    preconditioner : LDLFactor
        The factor of ``A`` (same grid, region and grounded node).
    iterations : list of int
        Iterations of every solve so far, in order (a record for cost reports).
    """

    matrix: sp.csr_matrix
    preconditioner: LDLFactor
    iterations: list[int] = field(default_factory=list)

    @property
    def unknowns(self) -> int:
        """Order n of the system."""
        return self.matrix.shape[0]

    @property
    def lu_nnz(self) -> int:
        """Non-zeros of the factor it reuses (it computes none of its own)."""
        return self.preconditioner.lu_nnz

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A'^-1 b`` (n,) for a dense right-hand side, to :data:`RELATIVE_RESIDUAL`."""
        b = np.asarray(b, dtype=float)
        target = RELATIVE_RESIDUAL * _norm(b)
        return self._iterate(b, lambda x, r: _norm(r) <= target)

    def max_of_solve(self, b: np.ndarray) -> float:
        """An upper bound on ``max(A'^-1 b)`` for ``b > 0`` (A' an M-matrix), to within
        :data:`GAIN_TOLERANCE`.

        With an approximation x and its true residual ``r = b - A' x``, ``A'^-1 >= 0`` gives
        ``|A'^-1 b - x| = |A'^-1 r| <= eps A'^-1 b`` for ``eps = max_c |r_c| / b_c``, hence
        ``A'^-1 b <= x / (1 - eps)`` entrywise: the iteration stops once
        ``eps <= GAIN_TOLERANCE`` (about a third of the iterations of a full solve) and
        returns ``max(x) / (1 - eps)``.
        """
        b = np.asarray(b, dtype=float)
        if not np.all(b > 0):
            return float(self.solve(b).max())
        spread = {}

        def bounded(x, r):
            spread["eps"] = float(np.max(np.abs(b - self.matrix @ x) / b))
            return spread["eps"] <= GAIN_TOLERANCE

        x = self._iterate(b, bounded)
        return float(x.max()) / (1.0 - spread["eps"])

    def _iterate(self, b: np.ndarray, done) -> np.ndarray:
        """Preconditioned conjugate gradients from x = 0 until ``done(x, r)`` (r the recursive
        residual), checked before every step.

        The inner products are numpy reductions, not BLAS calls: a multi-threaded BLAS on a
        loaded machine spends more time waking its threads than the products take.
        """
        x = np.zeros_like(b)
        r = b.copy()
        z = self.preconditioner.solve(r)
        p = z.copy()
        rz = _inner(r, z)
        for k in range(MAX_ITERATIONS + 1):
            if done(x, r):
                self.iterations.append(k)
                return x
            if k == MAX_ITERATIONS:
                break
            q = self.matrix @ p
            alpha = rz / _inner(p, q)
            x += alpha * p
            r -= alpha * q
            z = self.preconditioner.solve(r)
            rz, rz_old = _inner(r, z), rz
            p = z + (rz / rz_old) * p
        self.iterations.append(MAX_ITERATIONS)
        raise NotConvergedError(
            f"conjugate gradients left a relative residual of "
            f"{_norm(r) / _norm(b):.1e} after {MAX_ITERATIONS} iterations"
        )

    def solve_block(self, sources: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """``A'^-1 b_j`` (m, n) for sparse right-hand sides ``(indices, values)``."""
        out = np.empty((len(sources), self.unknowns))
        for j, (indices, values) in enumerate(sources):
            b = np.zeros(self.unknowns)
            np.add.at(b, np.asarray(indices, dtype=np.int64), np.asarray(values, dtype=float))
            out[j] = self.solve(b)
        return out


def condition_bound(operator: PotentialOperator, near: PotentialOperator) -> float:
    """``max(w'/w) / min(w'/w)`` over the open faces: a bound on the condition number of
    ``near^-1 operator`` (both grounded at the same node; same region)."""
    ratios = np.concatenate(
        [
            operator.weight_x[near.weight_x > 0] / near.weight_x[near.weight_x > 0],
            operator.weight_y[near.weight_y > 0] / near.weight_y[near.weight_y > 0],
        ]
    )
    return float(ratios.max() / ratios.min())


def factor_like(operator: PotentialOperator, near: PotentialOperator) -> PotentialOperator:
    """A copy of `operator` factored now with the fill-reducing ordering and the grounded node
    of the factored `near` (same grid and region: the same sparsity pattern), which saves the
    ordering's share of a factorisation (about a sixth on the default grid)."""
    _check_same_region(operator, near)
    copy = dataclasses.replace(operator)
    copy.__dict__["ground"] = near.ground
    copy.__dict__["factor"] = LDLFactor.of(
        copy.grounded_laplacian, copy.label, ordering=near.factor.perm_c
    )
    return copy


def _check_same_region(operator: PotentialOperator, near: PotentialOperator) -> None:
    if near.in_region.shape != operator.in_region.shape or not np.array_equal(
        near.in_region, operator.in_region
    ):
        raise ValueError("the preconditioning operator must have the same region")


def solve_on_factor(operator: PotentialOperator, near: PotentialOperator) -> PotentialOperator:
    """A copy of `operator` whose solves run by :class:`PreconditionedSolver` on the factor of
    `near` instead of a factor of its own (`operator` itself is left as it is).

    `near` must be an operator of the same grid and region; the copy is grounded at `near`'s
    grounded node (phi does not depend on which node is grounded).
    """
    _check_same_region(operator, near)
    copy = dataclasses.replace(operator)
    # set the copy's cached properties before first use (functools.cached_property keeps
    # its values in the instance dictionary)
    copy.__dict__["ground"] = near.ground
    copy.__dict__["factor"] = PreconditionedSolver(copy.grounded_laplacian.tocsr(), near.factor)
    return copy
