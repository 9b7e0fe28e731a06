"""Harmonic potential fields: div(gamma grad phi) = 0 by finite volumes, factored once per map.

Discretisation (cell-centred finite volumes on the workspace grid, 5-point stencil): for every
free cell c, ``sum_f g_f (phi_nb(f) - phi_c) = b_c`` over its four faces f, with the face
conductance the harmonic mean ``g_f = 2 g_c g_nb / (g_c + g_nb)``. A face towards an obstacle,
another free region or the outside has ``g_f = 0``: zero flux, the Neumann condition of eq. 6,
with no special code. Positive weights make the matrix an M-matrix, so the discrete maximum
principle holds exactly (checked after every solve, to the solve's estimated accuracy).

Factor once, solve per pair (`docs/method.md`, "One factorisation per map"): the graph
Laplacian L depends on the map only. With one node grounded (:attr:`PotentialOperator.ground`,
the best-connected cell), the reduced L is symmetric positive definite and factored once
(SuperLU, symmetric mode, kept as L D L^T: :class:`LDLFactor`). A start/goal pair is a unit
current injected at
the start point and extracted at the goal point (:class:`PointSource`: each spread bilinearly
over the surrounding cell centres, so the discrete source sits at the point, not at a cell
centre); x = L^-1 b is discrete-harmonic everywhere else, and
``phi = (x - min_sink x) / (max_source x - min_sink x)`` is in [0, 1]. A point on a cell
centre is exactly the Dirichlet condition phi = 1 (or 0) at that cell. The sparse right-hand
side makes the forward substitution visit only its elimination-tree paths. Near a source phi
is dominated by its singular part ``-strength ln(r) / (2 pi)``; rho on the start circle is
evaluated with that part exact (:mod:`hpfcan.planning.start_circle`).

Many pairs, one pass (:meth:`PotentialOperator.solve_pairs`): the forward substitution of a
pair's right-hand side (its source and sink, each spread over up to four cells) only touches
the columns of L on the elimination-tree paths of its non-zeros (about a tenth of L on the
default map), but the backward pass reads all of L. Pairs are therefore solved in blocks of
:data:`BLOCK_SIZE` with the block's values of each unknown side by side in memory: the
forward pass visits the union of the block's tree paths (which share their upper part), the
backward pass reads L once for the whole block. Each right-hand side gets bit for bit the
values it gets alone (:func:`_solve_block`), whatever the block; the accuracy check below
(and any refinement) then runs on each field by itself, exactly as for a pair solved alone.

Accuracy (a posteriori, every solve): the residual ``r = b / span - L phi`` is computed face by
face. The grounded matrix A is an M-matrix, so ``A^-1 >= 0`` entrywise and
``|error| <= max_c(|r_c| / d_c) A^-1 d`` (d its diagonal): with ``error_gain = max(A^-1 d)``
(one solve per map) the bound costs one pass over the grid per pair; on the shipped
scenarios it is ~1e-9 at round-off. Above :data:`ACCURACY_TOL` the solve is refined on the
factor (``x += A^-1 r``, one full solve per step; on a smooth 20 dB log-normal map this
happens for a few pairs in ten): a +-60 dB cell-to-cell map loses its weak faces to round-off
in the factor (phi off by ~2e-5 unrefined on 10 x 10 cells, checked against exact rational
arithmetic in the tests; a first correction of 2e-3 on 20 x 20), and two refinements bring
it to ~1e-13. After two or more corrections of sizes
``c_k`` the estimate is also ``c_k q / (1 - q)`` with ``q = c_k / c_(k-1)`` the observed
contraction. A solve whose estimate stays above the tolerance after :data:`MAX_REFINEMENTS`
steps raises :class:`SolverError`. The maximum-principle guard allows the estimated error
plus the round-off of ``x - min_sink x``, so a valid solve is never rejected at round-off.

Ordering: SuperLU's multiple minimum degree on ``A + A^T`` (measured against the
alternatives on the default scenario's aware operator, entries of L): METIS nested
dissection (the pymetis package, then SuperLU in natural order) 742,393 vs 753,072 at
0.05 m (-1.4 %), 3.52 M vs 3.83 M at 0.025 m (-8 %), 16.4 M vs 19.2 M at 0.0125 m (-15 %);
a geometric nested dissection of the grid (median line separators) +54 %, COLAMD +84 %.
On the default grid computing the METIS ordering (0.15 s per operator) costs more than the
1.4 % saves over a whole 4000-pair study, so minimum degree is kept and no dependency added;
on grids of 0.0125 m nested dissection would pay for itself after a few hundred pairs.

Conductivity: communication-aware ``gamma = 10^(max(snr_db, gamma_floor_db)/10)`` (linear
SNR, floored so that it stays positive); communication-blind ``gamma = 1``. Only ln gamma
matters, so gamma is scaled by its maximum before assembly for conditioning.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

from hpfcan.errors import ConfigError, SolverError

__all__ = [
    "PotentialOperator",
    "PotentialField",
    "build_operator",
    "LDLFactor",
    "aware_conductivity",
    "ACCURACY_TOL",
    "PointSource",
    "block_size_for",
    "BLOCK_SIZE",
    "BLOCK_BYTES",
]

#: Largest accepted estimated error of phi (a-posteriori check of every solve).
ACCURACY_TOL = 1e-6
#: Steps of iterative refinement on the factor before a solve counts as inaccurate.
MAX_REFINEMENTS = 4
#: Right-hand sides per backward pass (measured on the default 200 x 200 map: the time per
#: right-hand side falls from 1.2 ms alone to 0.3 ms at 16 and is flat beyond; see
#: ``tests/benchmarks/test_bench_montecarlo.py``).
BLOCK_SIZE = 16
#: Largest block of node potentials kept at once [bytes]: on fine grids the block shrinks so
#: that ``block x unknowns x 8 B`` stays below this.
BLOCK_BYTES = 32 * 2**20


def block_size_for(unknowns: int) -> int:
    """Right-hand sides per block: :data:`BLOCK_SIZE`, fewer when the block would exceed
    :data:`BLOCK_BYTES`."""
    return max(1, min(BLOCK_SIZE, BLOCK_BYTES // (8 * max(unknowns, 1))))


def aware_conductivity(
    snr_db: np.ndarray, gamma_floor_db: float, in_region: np.ndarray | None = None
) -> np.ndarray:
    """Linear SNR with a floor: ``10^(max(snr_db, floor)/10)`` (ny, nx).

    With `in_region`, the floor is checked against the map's range there: a floor at or
    above the highest SNR would make the aware conductivity uniform (the aware planner
    silently blind), a :class:`ConfigError` naming ``planner.gamma_floor_db``.
    """
    if in_region is not None and np.any(in_region):
        highest = float(np.nanmax(np.where(in_region, snr_db, -np.inf)))
        if gamma_floor_db >= highest:
            raise ConfigError(
                f"planner.gamma_floor_db: {gamma_floor_db:g} dB is at or above the highest "
                f"planning SNR of the region ({highest:.1f} dB), so the aware conductivity "
                f"would be uniform; set it below {highest:.1f} dB"
            )
    return 10.0 ** (np.maximum(snr_db, gamma_floor_db) / 10.0)


def _zero_if_nan(value: float) -> float:
    """``numpy.nan_to_num`` for one finite-or-NaN scalar, without its per-call overhead."""
    return 0.0 if math.isnan(value) else value


def _harmonic_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((a > 0) & (b > 0), 2 * a * b / (a + b), 0.0)


@njit(cache=True)
def _potential_on_grid(in_region, weight_x, weight_y, values, x_goal, span, h):
    """Normalised phi on the grid, its face gradients and its range, in one pass.

    Node k (nodes are numbered in row-major order of `in_region`, see
    :func:`build_operator`) has the raw potential ``x_k = values[k]``; its cell gets
    ``phi = (x_k - x_goal) / span`` (NaN outside the region). On an open face (weight > 0)
    the gradient is ``(phi_right - phi_left) / h``; every other face gets 0. Returns
    ``(phi, grad_x, grad_y, min phi, max phi)`` (min and max NaN if any phi is NaN). These
    are exactly numpy's elementwise operations, so the results are the same bit for bit.
    """
    ny, nx = in_region.shape
    phi = np.empty((ny, nx))
    low = np.inf
    high = -np.inf
    has_nan = False
    node = 0
    for iy in range(ny):
        for ix in range(nx):
            if in_region[iy, ix]:
                value = (values[node] - x_goal) / span
                phi[iy, ix] = value
                if value != value:
                    has_nan = True
                else:
                    low = min(low, value)
                    high = max(high, value)
                node += 1
            else:
                phi[iy, ix] = np.nan
    if has_nan:
        low = high = np.nan
    grad_x = np.zeros((ny, nx + 1))
    grad_y = np.zeros((ny + 1, nx))
    for iy in range(ny):
        for ix in range(nx - 1):
            if weight_x[iy, ix] > 0:
                grad_x[iy, ix + 1] = (phi[iy, ix + 1] - phi[iy, ix]) / h
    for iy in range(ny - 1):
        for ix in range(nx):
            if weight_y[iy, ix] > 0:
                grad_y[iy + 1, ix] = (phi[iy + 1, ix] - phi[iy, ix]) / h
    return phi, grad_x, grad_y, low, high


@njit(cache=True)
def _forward_columns(parent, marked, buffer, seeds):
    """Columns of ``L^-1 b`` that can be non-zero for b non-zero on `seeds`, increasing.

    That set is the union of the elimination-tree paths from each seed to its root
    (``parent``); each path is walked until it meets a node already collected. `marked`
    (n,) is all False on entry and on return; `buffer` (n,) is scratch space.
    """
    count = 0
    for seed in seeds:
        node = seed
        while node != -1 and not marked[node]:
            marked[node] = True
            buffer[count] = node
            count += 1
            node = parent[node]
    columns = np.sort(buffer[:count])
    for node in columns:
        marked[node] = False
    return columns


@njit(cache=True)
def _solve_block(Lp, Li, Lx, d, perm_r, perm_c, parent, src_ptr, src_idx, src_val):
    """X (m, n) with ``A X[j] = b_j`` from ``P A P^T = L D L^T``, m sparse right-hand sides.

    Right-hand side j is ``b_j = sum_k src_val[k] e_{src_idx[k]}`` over
    ``k = src_ptr[j] .. src_ptr[j + 1] - 1`` (repeated indices add up, in order: the
    ``numpy.add.at`` of a single solve). Row i of Y holds unknown i of all m right-hand
    sides side by side, so every pass reads each column of L once per block. Forward
    substitution ``L z = P b`` visits only the columns where some ``L^-1 b_j`` can be
    non-zero (:func:`_forward_columns` of all their entries); in such a column a right-hand
    side whose own tree paths miss it holds an exact zero, so its update subtracts an exact
    zero and changes no value. The diagonal and the backward pass ``L^T y = D^-1 z`` then
    run over all unknowns. Each right-hand side thus gets exactly the values of a block of
    one: the result does not depend on the block.
    """
    n = d.size
    m = src_ptr.size - 1
    Y = np.zeros((n, m))
    seeds = np.empty(src_idx.size, dtype=np.int64)
    for j in range(m):
        for k in range(src_ptr[j], src_ptr[j + 1]):
            row = perm_r[src_idx[k]]
            Y[row, j] += src_val[k]
            seeds[k] = row
    marked = np.zeros(n, dtype=np.bool_)
    buffer = np.empty(n, dtype=np.int64)
    for col in _forward_columns(parent, marked, buffer, seeds):
        y_col = Y[col]
        for k in range(Lp[col] + 1, Lp[col + 1]):
            y_row = Y[Li[k]]
            weight = Lx[k]
            for j in range(m):
                y_row[j] -= weight * y_col[j]
    total = np.empty(m)
    for col in range(n - 1, -1, -1):
        y_col = Y[col]
        d_col = d[col]
        for j in range(m):
            total[j] = y_col[j] / d_col
        for k in range(Lp[col] + 1, Lp[col + 1]):
            y_row = Y[Li[k]]
            weight = Lx[k]
            for j in range(m):
                total[j] -= weight * y_row[j]
        for j in range(m):
            y_col[j] = total[j]
    X = np.empty((m, n))
    for k in range(n):
        y_row = Y[perm_c[k]]
        for j in range(m):
            X[j, k] = y_row[j]
    return X


@njit(cache=True)
def _ldl_solve(Lp, Li, Lx, d, perm_r, perm_c, b, columns):
    """x = A^-1 b from ``P A P^T = L D L^T`` for a dense b, the forward pass over `columns`.

    `columns` lists the columns of the forward pass in increasing order (all of them for a
    dense b; the refinement steps and :attr:`PotentialOperator.error_gain`). Then the
    diagonal, then a full backward pass with L^T (column dot products). Sparse right-hand
    sides go through :func:`_solve_block`.
    """
    n = d.size
    y = np.zeros(n)
    for k in range(n):
        y[perm_r[k]] = b[k]
    for col in columns:
        y_col = y[col]
        if y_col != 0.0:
            for k in range(Lp[col] + 1, Lp[col + 1]):
                y[Li[k]] -= Lx[k] * y_col
    for col in range(n):
        y[col] /= d[col]
    for col in range(n - 1, -1, -1):
        total = y[col]
        for k in range(Lp[col] + 1, Lp[col + 1]):
            total -= Lx[k] * y[Li[k]]
        y[col] = total
    x = np.empty(n)
    for k in range(n):
        x[k] = y[perm_c[k]]
    return x


@dataclass(frozen=True, eq=False)
class LDLFactor:
    """``P A P^T = L D L^T`` of a symmetric positive definite matrix, for sparse right-hand sides.

    SuperLU factors A in symmetric mode without pivoting (the matrix is SPD), so its row and
    column permutations coincide and its U equals D L^T; only the unit lower factor L (CSC,
    diagonal first in each column), the diagonal D and the elimination tree are kept. Solves
    of sparse right-hand sides (a pair's point source and sink) skip the zero part of the
    forward substitution and share the backward pass per block (:func:`_solve_block`).
    """

    Lp: np.ndarray
    Li: np.ndarray
    Lx: np.ndarray
    d: np.ndarray
    perm_r: np.ndarray
    perm_c: np.ndarray
    parent: np.ndarray
    lu_nnz: int

    @classmethod
    def of(cls, A: sp.csc_matrix, label: str, ordering: np.ndarray | None = None) -> LDLFactor:
        """Factor `A` (its label names it in errors).

        `ordering`: the permutation (``perm_c``) of a factor of a matrix with the same
        sparsity pattern, reused instead of a new minimum-degree ordering (which depends on
        the pattern only): A is permuted by it and factored in natural order.
        """
        inverse = None if ordering is None else np.argsort(ordering)
        try:
            lu = spla.splu(
                A if inverse is None else A[inverse][:, inverse].tocsc(),
                permc_spec="MMD_AT_PLUS_A" if inverse is None else "NATURAL",
                diag_pivot_thresh=0.0,
                options={"SymmetricMode": True},
            )
        except RuntimeError as err:  # exactly singular: a disconnected region slipped through
            raise SolverError(f"the {label} potential system is singular ({err})") from None
        if not np.array_equal(lu.perm_r, lu.perm_c):
            raise SolverError(f"the {label} factorisation pivoted off the diagonal")
        perm = lu.perm_c if ordering is None else lu.perm_c[ordering]
        L = lu.L.tocsc()
        L.sort_indices()
        Lp = L.indptr.astype(np.int64)
        Li = L.indices.astype(np.int32)  # half the index traffic of a solve: ~15 % faster
        n = A.shape[0]
        has_below = np.diff(Lp) > 1
        parent = np.full(n, -1, dtype=np.int64)
        parent[has_below] = Li[Lp[:-1][has_below] + 1]
        return cls(
            Lp,
            Li,
            L.data,
            lu.U.diagonal().copy(),
            perm.astype(np.int64),
            perm.astype(np.int64),
            parent,
            int(lu.L.nnz + lu.U.nnz),
        )

    @property
    def unknowns(self) -> int:
        """Order n of the factored matrix."""
        return self.d.size

    def solve_sparse(self, nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``A^-1 b`` (n,) for b non-zero only at `nodes` (with `values`): a block of one."""
        return self.solve_block([(nodes, values)])[0]

    def solve_block(self, sources: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """``A^-1 b_j`` (m, n) for m sparse right-hand sides, all in one block.

        `sources` holds ``(indices, values)`` per right-hand side: ``b_j`` is the sum of
        ``values[k] e_{indices[k]}``. The factor is read once for the block
        (:func:`_solve_block`); row j is bit for bit the solve of ``b_j`` alone.
        """
        counts = [len(indices) for indices, _ in sources]
        src_ptr = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)]).astype(np.int64)
        empty_i, empty_v = np.empty(0, dtype=np.int64), np.empty(0)
        src_idx = np.concatenate([np.asarray(i, dtype=np.int64) for i, _ in sources] or [empty_i])
        src_val = np.concatenate([np.asarray(v, dtype=float) for _, v in sources] or [empty_v])
        if src_idx.size and (src_idx.min() < 0 or src_idx.max() >= self.unknowns):
            raise ValueError(f"right-hand side indices must lie in 0..{self.unknowns - 1}")
        return _solve_block(
            self.Lp,
            self.Li,
            self.Lx,
            self.d,
            self.perm_r,
            self.perm_c,
            self.parent,
            src_ptr,
            src_idx,
            src_val,
        )

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^-1 b`` (n,) for a dense right-hand side."""
        return self._solve(np.asarray(b, dtype=float), np.arange(self.d.size, dtype=np.int64))

    def max_of_solve(self, b: np.ndarray) -> float:
        """An upper bound on ``max(A^-1 b)`` for ``b > 0``: here the value itself."""
        return float(self.solve(b).max())

    def _solve(self, b, columns):
        return _ldl_solve(self.Lp, self.Li, self.Lx, self.d, self.perm_r, self.perm_c, b, columns)


def _with_ground(reduced: np.ndarray, ground: int) -> np.ndarray:
    """All node values (n,) from the grounded system's (n - 1,): 0 inserted at `ground`
    (``numpy.insert``'s result, without its generic index handling)."""
    full = np.empty(reduced.size + 1)
    full[:ground] = reduced[:ground]
    full[ground] = 0.0
    full[ground + 1 :] = reduced[ground:]
    return full


#: 1 - 2^-40: ``|r| < worst d (1 - 2^-40)`` implies ``fl(|r| / d) <= worst`` (round-off 2^-52)
_BELOW = 1.0 - 2.0**-40


@njit(cache=True)
def _residual(in_region, weight_x, weight_y, phi, rhs, ground):
    """Residual ``r = rhs - L phi`` (nodes,) in face form, and ``max |r_c| / d_c`` (ground out).

    ``(L phi)_c = sum_f g_f (phi_c - phi_nb)`` over the open faces of cell c (d_c their sum),
    computed face by face: the round-off of r is that of the potential differences.
    """
    ny, nx = in_region.shape
    r = np.empty(rhs.size)
    worst = 0.0
    node = 0
    for iy in range(ny):
        for ix in range(nx):
            if not in_region[iy, ix]:
                continue
            centre = phi[iy, ix]
            total = 0.0
            degree = 0.0
            # the open faces left, right, below, above, in this order
            if ix > 0 and weight_x[iy, ix - 1] > 0:
                total += weight_x[iy, ix - 1] * (centre - phi[iy, ix - 1])
                degree += weight_x[iy, ix - 1]
            if ix < nx - 1 and weight_x[iy, ix] > 0:
                total += weight_x[iy, ix] * (centre - phi[iy, ix + 1])
                degree += weight_x[iy, ix]
            if iy > 0 and weight_y[iy - 1, ix] > 0:
                total += weight_y[iy - 1, ix] * (centre - phi[iy - 1, ix])
                degree += weight_y[iy - 1, ix]
            if iy < ny - 1 and weight_y[iy, ix] > 0:
                total += weight_y[iy, ix] * (centre - phi[iy + 1, ix])
                degree += weight_y[iy, ix]
            r[node] = rhs[node] - total
            # |r| / d can beat `worst` only when |r| is above worst d (less round-off)
            if node != ground and degree > 0 and not abs(r[node]) < worst * degree * _BELOW:
                worst = max(worst, abs(r[node]) / degree)
            node += 1
    return r, worst


@dataclass(frozen=True, eq=False)
class PointSource:
    """A unit current injected (``current = 1``) or extracted (``-1``) at a point.

    The current is spread bilinearly over the centres of the (up to) four cells around
    `point_m`, so that the discrete source sits at the point itself (its dipole moment about
    the point is zero), not at a cell centre; a share that falls on a cell outside the region
    is folded onto its mirror cell across the closed face (the image of a Neumann wall).
    `strength` is the coefficient of the singular part ``phi ~ -strength ln(r) / (2 pi)``
    of the normalised potential [1], ``current / (k span)`` with k the local normalised
    conductance.
    """

    point_m: np.ndarray
    cells: np.ndarray
    weights: np.ndarray
    current: float
    strength: float


@dataclass(frozen=True, eq=False)
class _PairRHS:
    """One pair's right-hand side: its point source and sink, on the grid and as nodes.

    `rhs` (nodes,) is the full b; `reduced_source` is ``(indices, values)`` of b on the
    grounded system's unknowns (the ground left out).
    """

    start_m: object
    goal_m: object
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    src_cells: np.ndarray
    src_w: np.ndarray
    snk_cells: np.ndarray
    snk_w: np.ndarray
    src_nodes: np.ndarray
    snk_nodes: np.ndarray
    rhs: np.ndarray
    reduced_source: tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class PotentialField:
    """phi for one start/goal pair on one operator.

    Attributes
    ----------
    phi : (ny, nx) ndarray
        Potential at cell centres, in [0, 1] (1 at the highest source cell, 0 at the lowest
        sink cell); NaN outside the operator's region.
    grad_x : (ny, nx + 1) ndarray
        d phi / dx [1/m] on the vertical faces at x = ix h (0 on closed faces).
    grad_y : (ny + 1, nx) ndarray
        d phi / dy [1/m] on the horizontal faces at y = iy h.
    flux : float
        Total current from source to sink for this normalisation of phi, ``1 / span`` [in
        units of the normalised conductance].
    source, sink : PointSource
        The unit current injected at the start and extracted at the goal (None for a field
        made by hand).
    error_estimate : float
        Estimated largest error of phi (a posteriori, see :meth:`PotentialOperator.solve`).
    refinements : int
        Steps of iterative refinement the solve needed (0 for almost every map).
    """

    operator: PotentialOperator
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    phi: np.ndarray
    grad_x: np.ndarray
    grad_y: np.ndarray
    flux: float
    source: PointSource | None = None
    sink: PointSource | None = None
    error_estimate: float = 0.0
    refinements: int = 0


def interior_cells(free: np.ndarray) -> np.ndarray:
    """Cells (ny, nx) bool whose 3 x 3 block of cells is all `free` (the room's border cells
    never are): a segment shorter than a cell from such a cell meets no other cell."""
    free = np.asarray(free, dtype=bool)
    inner = np.zeros_like(free)
    ny, nx = free.shape
    inner[1:-1, 1:-1] = np.logical_and.reduce(
        [free[1 + dy : ny - 1 + dy, 1 + dx : nx - 1 + dx] for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
    )
    return inner


@dataclass(frozen=True, eq=False)
class PotentialOperator:
    """Factored finite-volume operator of one conductivity map over one free region.

    Attributes
    ----------
    label : str
        ``"aware"`` or ``"blind"`` (or any name the caller gives).
    gamma : (ny, nx) ndarray
        Conductivity (linear SNR for aware, 1 for blind), NaN outside the region.
    in_region : (ny, nx) bool ndarray
        Cells that are unknowns of the system.
    weight_x, weight_y : (ny, nx - 1), (ny - 1, nx) ndarray
        Normalised face conductances between horizontal / vertical neighbours.
    """

    label: str
    resolution_m: float
    gamma: np.ndarray
    in_region: np.ndarray
    weight_x: np.ndarray
    weight_y: np.ndarray
    node_of: np.ndarray = field(repr=False)
    laplacian: sp.csc_matrix = field(repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (ny, nx)."""
        return self.in_region.shape

    @property
    def nodes(self) -> int:
        """Number of unknowns (free cells of the region)."""
        return self.laplacian.shape[0]

    @cached_property
    def blocked(self) -> np.ndarray:
        """Cells outside the region (ny, nx) bool."""
        return ~self.in_region

    @cached_property
    def interior(self) -> np.ndarray:
        """:func:`interior_cells` of the region (ny, nx) bool."""
        return interior_cells(self.in_region)

    @cached_property
    def factor(self) -> LDLFactor:
        """L D L^T of L with node `ground` grounded (computed on first use, then reused)."""
        return LDLFactor.of(self.grounded_laplacian, self.label)

    @cached_property
    def ground(self) -> int:
        """The grounded node (x = 0): the best-connected cell (largest diagonal of L).

        Grounding where the conductance is high keeps ``A^-1 d`` (:attr:`error_gain`) small;
        a ground in a weak corner would make it scale with the map's contrast.
        """
        return int(np.argmax(self.laplacian.diagonal()))

    @property
    def grounded_laplacian(self) -> sp.csc_matrix:
        """L without the row and column of :attr:`ground` (symmetric positive definite)."""
        keep = np.arange(self.nodes) != self.ground
        return self.laplacian[keep][:, keep].tocsc()

    @cached_property
    def error_gain(self) -> float:
        """``max(A^-1 d)`` for the grounded matrix A and its diagonal d (one solve per map).

        A is a non-singular M-matrix, so ``A^-1 >= 0`` entrywise: a residual with
        ``|r_c| <= rho d_c`` leaves an error ``|A^-1 r| <= rho A^-1 d``. A solver that only
        iterates returns an upper bound instead (``max_of_solve``), which keeps the check safe.
        """
        return self.factor.max_of_solve(np.delete(self.laplacian.diagonal(), self.ground))

    @cached_property
    def conductance(self) -> np.ndarray:
        """Normalised conductivity gamma / max(gamma) (ny, nx), 0 outside the region."""
        return np.where(self.in_region, self.gamma / np.nanmax(self.gamma), 0.0)

    def __getstate__(self):
        """Pickle without the factor: a worker refactors once on first use."""
        state = self.__dict__.copy()
        state.pop("factor", None)
        state.pop("error_gain", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    def cell_of(self, point_m) -> tuple[int, int]:
        """(iy, ix) of the cell holding `point_m` (floor(x / h), clipped to the grid)."""
        ny, nx = self.shape
        h = self.resolution_m
        ix = min(max(math.floor(float(point_m[0]) / h), 0), nx - 1)
        iy = min(max(math.floor(float(point_m[1]) / h), 0), ny - 1)
        return iy, ix

    def point_source(self, point_m) -> tuple[np.ndarray, np.ndarray]:
        """Cells (k, 2) and weights (k,) of the bilinear spread of a point (see PointSource)."""
        h = self.resolution_m
        ny, nx = self.shape
        fx = float(point_m[0]) / h - 0.5
        fy = float(point_m[1]) / h - 0.5
        ix0, iy0 = math.floor(fx), math.floor(fy)
        tx, ty = fx - ix0, fy - iy0
        shares: dict[tuple[int, int], float] = {}
        home = self.cell_of(point_m)
        for dy, wy in ((0, 1 - ty), (1, ty)):
            for dx, wx in ((0, 1 - tx), (1, tx)):
                if wx * wy == 0.0:
                    continue
                cell = (iy0 + dy, ix0 + dx)
                partners = (cell, (cell[0], ix0 + 1 - dx), (iy0 + 1 - dy, cell[1]), home)
                for iy, ix in partners:  # itself, then its mirror across x, across y
                    if 0 <= iy < ny and 0 <= ix < nx and self.in_region[iy, ix]:
                        shares[(iy, ix)] = shares.get((iy, ix), 0.0) + wx * wy
                        break
        cells = np.array(list(shares), dtype=np.int64).reshape(-1, 2)
        weights = np.array(list(shares.values()))
        return cells, weights / weights.sum()

    def solve(self, start_m, goal_m) -> PotentialField:
        """phi for a unit current from the point `start_m` to the point `goal_m` [m].

        ``L x = b`` with b the two bilinearly spread point currents (:class:`PointSource`),
        one sparse solve on the factor; ``phi = (x - min_sink x) / span`` with
        ``span = max_source x - min_sink x``, so that phi is in [0, 1] by the discrete
        maximum principle (a source or sink on a cell centre is the Dirichlet condition
        phi = 1 or 0 at that cell). Then the a-posteriori check (module docstring):
        refined on the factor while the estimated error is above :data:`ACCURACY_TOL`, a
        :class:`SolverError` if it stays above. This is :meth:`solve_pairs` with a block of
        one.
        """
        (result,) = self.solve_pairs([(start_m, goal_m)], block_size=1)
        if isinstance(result, SolverError):
            raise result
        return result

    def solve_pairs(
        self, point_pairs: Iterable[tuple[object, object]], block_size: int | None = None
    ) -> Iterator[PotentialField | SolverError]:
        """The field of every (start point, goal point) pair [m], in order, solved in blocks.

        The pairs are cut into equal blocks of at most `block_size` (default
        :func:`block_size_for`); the block's right-hand sides (each pair's source and sink
        spread over their cells) share one pass over the factor
        (:meth:`LDLFactor.solve_block`). Each field then gets the a-posteriori check, any
        refinement and the maximum-principle guard of :meth:`solve` by itself. A block is
        solved when its first field is asked for, so only one block of node potentials is
        held. A pair that cannot be solved (or fails its check) yields its
        :class:`~hpfcan.errors.SolverError` instead of a field. Every field is bit for bit
        the one :meth:`solve` gives alone.
        """
        point_pairs = list(point_pairs)
        largest = block_size or block_size_for(self.nodes)
        blocks = max(1, -(-len(point_pairs) // largest))
        block = max(1, -(-len(point_pairs) // blocks))  # equal blocks: no short last one
        for first in range(0, len(point_pairs), block):
            prepared = []
            for start_m, goal_m in point_pairs[first : first + block]:
                try:
                    prepared.append(self._pair_rhs(start_m, goal_m))
                except SolverError as err:
                    prepared.append(err)
            sources = [p.reduced_source for p in prepared if not isinstance(p, SolverError)]
            potentials = iter(self._solve_reduced_block(sources) if sources else ())
            for pair in prepared:
                if isinstance(pair, SolverError):
                    yield pair
                    continue
                x = _with_ground(next(potentials), self.ground)
                try:
                    yield self._checked_field(pair, x)
                except SolverError as err:
                    yield err

    def _pair_rhs(self, start_m, goal_m) -> _PairRHS:
        """The right-hand side of one pair (its point source and sink), or a SolverError."""
        start_cell, goal_cell = self.cell_of(start_m), self.cell_of(goal_m)
        for name, cell in (("start", start_cell), ("goal", goal_cell)):
            if not self.in_region[cell]:
                raise SolverError(f"the {name} cell {cell} is not in the {self.label} region")
        if start_cell == goal_cell:
            raise SolverError("start and goal fall in the same grid cell; refine the grid")
        src_cells, src_w = self.point_source(start_m)
        snk_cells, snk_w = self.point_source(goal_m)
        src_nodes = self.node_of[src_cells[:, 0], src_cells[:, 1]]
        snk_nodes = self.node_of[snk_cells[:, 0], snk_cells[:, 1]]
        nodes = np.concatenate([src_nodes, snk_nodes])
        values = np.concatenate([src_w, -snk_w])
        rhs = np.zeros(self.nodes)
        np.add.at(rhs, nodes, values)
        unknown = nodes != self.ground  # x_ground = 0; reduced index k - (k > ground)
        reduced = nodes[unknown] - (nodes[unknown] > self.ground)
        return _PairRHS(
            start_m,
            goal_m,
            start_cell,
            goal_cell,
            src_cells,
            src_w,
            snk_cells,
            snk_w,
            src_nodes,
            snk_nodes,
            rhs,
            (reduced, values[unknown]),
        )

    def _checked_field(self, pair: _PairRHS, x: np.ndarray) -> PotentialField:
        """The checked (and if need be refined) field of one pair from its solution `x`."""
        x, span, grid, error, refinements = self._checked(
            x, pair.rhs, pair.src_nodes, pair.snk_nodes
        )
        phi, grad_x, grad_y, low, high = grid
        # round-off allowance of the maximum principle: the error estimate, plus the
        # cancellation in x - bottom for potentials far from the grounded node's
        slack = error + 64 * np.finfo(float).eps * max(1.0, np.abs(x).max() / span)
        if low < -slack or high > 1 + slack:
            raise SolverError(
                f"the {self.label} potential violates the maximum principle "
                f"(min {low:.3e}, max {high:.3e}); raise planner.gamma_floor_db"
            )
        source = self._source(pair.start_m, pair.src_cells, pair.src_w, 1.0, span)
        sink = self._source(pair.goal_m, pair.snk_cells, pair.snk_w, -1.0, span)
        return PotentialField(
            self,
            pair.start_cell,
            pair.goal_cell,
            phi,
            grad_x,
            grad_y,
            1.0 / span,
            source,
            sink,
            error,
            refinements,
        )

    def _checked(self, x, rhs, src_nodes, snk_nodes):
        """The a-posteriori check and refinement of :meth:`solve`.

        Returns ``(x, span, grid, error, refinements)``: the (refined) reduced solution, the
        normalisation ``phi = (x - min_sink x) / span``, :func:`_potential_on_grid` of it and
        the estimated largest error of phi.
        """
        refinements = 0
        steps: list[float] = []  # sizes of the refinement corrections, in units of phi
        while True:
            bottom = x[snk_nodes].min()
            span = x[src_nodes].max() - bottom
            if not np.isfinite(span) or span <= 0:
                raise SolverError(
                    f"the {self.label} potential solve failed (phi_s - phi_g = {span}); "
                    "the conductivity map may be degenerate, raise planner.gamma_floor_db"
                )
            grid = _potential_on_grid(
                self.in_region,
                self.weight_x,
                self.weight_y,
                x,
                bottom,
                span,
                self.resolution_m,
            )
            residual, worst = _residual(
                self.in_region, self.weight_x, self.weight_y, grid[0], rhs / span, self.ground
            )
            error = 2 * worst * self.error_gain
            if len(steps) >= 2 and steps[-1] < steps[-2]:
                # contracting refinement: the remaining error is about q / (1 - q) times the
                # last correction, q the observed contraction factor
                q = steps[-1] / steps[-2]
                error = min(error, 2 * steps[-1] * q / (1 - q))
            if error <= ACCURACY_TOL or refinements == MAX_REFINEMENTS:
                break
            correction = (
                _with_ground(self.factor.solve(np.delete(residual, self.ground)), self.ground)
                * span
            )
            steps.append(float(np.abs(correction).max() / span))
            x = x + correction
            refinements += 1
        if not error <= ACCURACY_TOL:
            raise SolverError(
                f"the {self.label} potential is not accurate to {ACCURACY_TOL:g} (estimated "
                f"error {error:.1e} after {refinements} refinements): the conductivity map's "
                "contrast is too high for double precision; raise planner.gamma_floor_db or "
                "smooth the map"
            )
        return x, span, grid, error, refinements

    def _solve_reduced_block(self, sources: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """``A^-1 b_j`` (m, nodes - 1) of the grounded system for sparse right-hand sides
        ``(nodes, values)``, one block (the benchmark's naive baseline swaps it)."""
        return self.factor.solve_block(sources)

    def _source(self, point_m, cells, weights, current, span) -> PointSource:
        k = 1.0 / np.sum(weights / self.conductance[cells[:, 0], cells[:, 1]])
        return PointSource(
            np.asarray(point_m, dtype=float), cells, weights, current, current / (k * span)
        )

    def cell_outflow(self, phi: np.ndarray, cell: tuple[int, int]) -> float:
        """Net current ``sum_f g_f (phi_c - phi_nb)`` leaving `cell` through its four faces.

        NaN neighbours (outside the region) count as 0; their faces are closed anyway.
        """
        iy, ix = cell
        ny, nx = self.shape
        centre = phi[iy, ix]
        total = 0.0
        if ix > 0:
            total += self.weight_x[iy, ix - 1] * (centre - _zero_if_nan(phi[iy, ix - 1]))
        if ix < nx - 1:
            total += self.weight_x[iy, ix] * (centre - _zero_if_nan(phi[iy, ix + 1]))
        if iy > 0:
            total += self.weight_y[iy - 1, ix] * (centre - _zero_if_nan(phi[iy - 1, ix]))
        if iy < ny - 1:
            total += self.weight_y[iy, ix] * (centre - _zero_if_nan(phi[iy + 1, ix]))
        return float(total)

    def summary(self) -> str:
        """One line for the CLI."""
        return f"{self.label} operator: {self.nodes:,} unknowns, factor nnz {self.factor_nnz:,}"

    @property
    def factor_nnz(self) -> int:
        """Non-zeros of the L and U factors SuperLU computed."""
        return self.factor.lu_nnz


def build_operator(
    gamma: np.ndarray, in_region: np.ndarray, resolution_m: float, label: str
) -> PotentialOperator:
    """Assemble the finite-volume graph Laplacian of conductivity `gamma` over `in_region`.

    Parameters
    ----------
    gamma : (ny, nx) ndarray
        Positive conductivity (any scale).
    in_region : (ny, nx) bool ndarray
        The 4-connected free region that holds start and goal.
    """
    in_region = np.asarray(in_region, dtype=bool)
    g = np.where(in_region, np.asarray(gamma, dtype=float), 0.0)
    if not np.all(np.isfinite(g)) or np.any(g[in_region] <= 0):
        raise SolverError(f"the {label} conductivity must be finite and positive on free cells")
    g = g / g.max()
    weight_x = _harmonic_mean(g[:, :-1], g[:, 1:])
    weight_y = _harmonic_mean(g[:-1, :], g[1:, :])
    node_of = np.full(in_region.shape, -1, dtype=np.int64)
    node_of[in_region] = np.arange(int(in_region.sum()))
    rows, cols, vals = [], [], []
    for weights, a, b in (
        (weight_x, node_of[:, :-1], node_of[:, 1:]),
        (weight_y, node_of[:-1, :], node_of[1:, :]),
    ):
        open_face = weights > 0
        rows.append(a[open_face])
        cols.append(b[open_face])
        vals.append(weights[open_face])
    i = np.concatenate(rows)
    j = np.concatenate(cols)
    w = np.concatenate(vals)
    n = int(in_region.sum())
    off = sp.coo_matrix((-w, (i, j)), shape=(n, n))
    off = off + off.T
    degree = -np.asarray(off.sum(axis=1)).ravel()
    laplacian = (off + sp.diags(degree)).tocsc()
    return PotentialOperator(
        label=label,
        resolution_m=resolution_m,
        gamma=np.where(in_region, gamma, np.nan),
        in_region=in_region,
        weight_x=weight_x,
        weight_y=weight_y,
        node_of=node_of,
        laplacian=laplacian,
    )
