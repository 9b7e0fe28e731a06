"""Harmonic potential fields: div(gamma grad phi) = 0 by finite volumes, factored once per map.

Discretisation (cell-centred finite volumes on the workspace grid, 5-point stencil): for every
free cell c, ``sum_f g_f (phi_nb(f) - phi_c) = 0`` over its four faces f, with the face
conductance the harmonic mean ``g_f = 2 g_c g_nb / (g_c + g_nb)``. A face towards an obstacle,
another free region or the outside has ``g_f = 0``: zero flux, the Neumann condition of eq. 6,
with no special code. Positive weights make the matrix an M-matrix, so the discrete maximum
principle holds exactly (checked after every solve).

Factor once, solve per pair (`../shared/reference/hpf-vva.md` sec. 3.4): the graph Laplacian
L depends on the map only. With one node grounded, the reduced L is symmetric positive
definite and factored once (SuperLU, symmetric mode, kept as L D L^T: :class:`LDLFactor`).
For a start cell s and goal cell g, ``L x = e_s - e_g`` injects unit current at s and
extracts it at g; x is discrete-harmonic at every other node, so
``phi = (x - x_g) / (x_s - x_g)`` is exactly the solution with ``phi(s) = 1`` and
``phi(g) = 0``. Start and goal are single cells (point conditions): the streamline geometry
and the argmax of rho on S converge under refinement, while the overall scale of grad phi
drifts like 1/ln(1/h), which affects the reported rho but no path.

Many pairs, one pass (:meth:`PotentialOperator.solve_pairs`): the forward substitution of
``e_s - e_g`` only touches the columns of L on the elimination-tree paths of s and g (about
a tenth of L on the default map), but the backward pass reads all of L. Pairs are therefore
solved in blocks of :data:`BLOCK_SIZE` with the block's values of each unknown side by side
in memory: the forward pass visits the union of the block's tree paths (which share their
upper part), the backward pass reads L once for the whole block. Each right-hand side gets
bit for bit the values it gets alone (:func:`_solve_block`), whatever the block.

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

from hpfcan.errors import SolverError

__all__ = [
    "PotentialOperator",
    "PotentialField",
    "build_operator",
    "LDLFactor",
    "aware_conductivity",
    "block_size_for",
    "BLOCK_SIZE",
    "BLOCK_BYTES",
    "MAXIMUM_PRINCIPLE_TOL",
]

#: Allowed excursion of phi outside [0, 1]: a few hundred ulps of the O(1) values, far below
#: any violation a wrong stencil or sign would produce (those are O(1e-2) or larger).
MAXIMUM_PRINCIPLE_TOL = 1e-9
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


def aware_conductivity(snr_db: np.ndarray, gamma_floor_db: float) -> np.ndarray:
    """Linear SNR with a floor: ``10^(max(snr_db, floor)/10)`` (ny, nx)."""
    return 10.0 ** (np.maximum(snr_db, gamma_floor_db) / 10.0)


def _zero_if_nan(value: float) -> float:
    """``numpy.nan_to_num`` for one finite-or-NaN scalar, without its per-call overhead."""
    return 0.0 if math.isnan(value) else value


def _harmonic_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((a > 0) & (b > 0), 2 * a * b / (a + b), 0.0)


@njit(cache=True)
def _potential_on_grid(in_region, weight_x, weight_y, values, grounded, x_goal, span, h):
    """Normalised phi on the grid, its face gradients and its range, in one pass.

    Node k (nodes are numbered in row-major order of `in_region`, see
    :func:`build_operator`) has the raw potential ``x_k = values[k]``, or with `grounded`
    ``x_0 = 0`` and ``x_k = values[k - 1]`` (the reduced solve's unknowns); its cell gets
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
                k = node - 1 if grounded else node  # k = -1: the grounded node
                raw = values[k] if k >= 0 else 0.0
                value = (raw - x_goal) / span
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
    ``k = src_ptr[j] .. src_ptr[j + 1] - 1``. Row i of Y holds unknown i of all m
    right-hand sides side by side, so every pass reads each column of L once per block.
    Forward substitution ``L z = P b`` visits only the columns where some ``L^-1 b_j`` can
    be non-zero (:func:`_forward_columns` of all their entries); in such a column a
    right-hand side whose own tree paths miss it holds an exact +0, so its update subtracts
    an exact zero and changes no bit. The diagonal and the backward pass
    ``L^T y = D^-1 z`` then run over all unknowns. Each right-hand side thus gets exactly the
    values of a block of one: the result does not depend on the block.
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


@dataclass(frozen=True, eq=False)
class LDLFactor:
    """``P A P^T = L D L^T`` of a symmetric positive definite matrix, for dipole right-hand sides.

    SuperLU factors A in symmetric mode without pivoting (the matrix is SPD), so its row and
    column permutations coincide and its U equals D L^T; only the unit lower factor L (CSC,
    diagonal first in each column), the diagonal D and the elimination tree are kept. Solves
    of sparse right-hand sides (``e_a - e_b`` for a pair) skip the zero part of the forward
    substitution and share the backward pass per block (:func:`_solve_block`).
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
    def of(cls, A: sp.csc_matrix, label: str) -> LDLFactor:
        """Factor `A` (its label names it in errors)."""
        try:
            lu = spla.splu(
                A,
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0,
                options={"SymmetricMode": True},
            )
        except RuntimeError as err:  # exactly singular: a disconnected region slipped through
            raise SolverError(f"the {label} potential system is singular ({err})") from None
        if not np.array_equal(lu.perm_r, lu.perm_c):
            raise SolverError(f"the {label} factorisation pivoted off the diagonal")
        L = lu.L.tocsc()
        L.sort_indices()
        Lp = L.indptr.astype(np.int64)
        Li = L.indices.astype(np.int64)
        n = A.shape[0]
        has_below = np.diff(Lp) > 1
        parent = np.full(n, -1, dtype=np.int64)
        parent[has_below] = Li[Lp[:-1][has_below] + 1]
        return cls(
            Lp,
            Li,
            L.data,
            lu.U.diagonal().copy(),
            lu.perm_r.astype(np.int64),
            lu.perm_c.astype(np.int64),
            parent,
            int(lu.L.nnz + lu.U.nnz),
        )

    @property
    def unknowns(self) -> int:
        """Order n of the factored matrix."""
        return self.d.size

    def solve_sparse(self, sources: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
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

    def solve_dipoles(self, dipoles: list[tuple[int, int]]) -> np.ndarray:
        """``A^-1 (e_a - e_b)`` (m, n) for m pairs (a, b); an index of -1 leaves its term out."""
        sources = []
        for a, b in dipoles:
            terms = [(node, value) for node, value in ((a, 1.0), (b, -1.0)) if node >= 0]
            sources.append(
                (np.array([t[0] for t in terms], dtype=np.int64), np.array([t[1] for t in terms]))
            )
        return self.solve_sparse(sources)

    def solve_dipole(self, a: int, b: int) -> np.ndarray:
        """``A^-1 (e_a - e_b)`` (n,); an index of -1 leaves its term out."""
        return self.solve_dipoles([(a, b)])[0]


@dataclass(frozen=True, eq=False)
class PotentialField:
    """phi for one start/goal pair on one operator.

    Attributes
    ----------
    phi : (ny, nx) ndarray
        Potential at cell centres; NaN outside the operator's region.
    grad_x : (ny, nx + 1) ndarray
        d phi / dx [1/m] on the vertical faces at x = ix h (0 on closed faces).
    grad_y : (ny + 1, nx) ndarray
        d phi / dy [1/m] on the horizontal faces at y = iy h.
    flux : float
        Total current ``sum_f g_f (phi_s - phi_nb)`` leaving the start cell (equal to the
        current entering the goal); in units of the normalised conductance.
    """

    operator: PotentialOperator
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    phi: np.ndarray
    grad_x: np.ndarray
    grad_y: np.ndarray
    flux: float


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
    def factor(self) -> LDLFactor:
        """L D L^T of L with node 0 grounded (computed on first use, then reused)."""
        return LDLFactor.of(self.laplacian[1:, 1:].tocsc(), self.label)

    def __getstate__(self):
        """Pickle without the factor: a worker refactors once on first use."""
        state = self.__dict__.copy()
        state.pop("factor", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    def solve(self, start_cell: tuple[int, int], goal_cell: tuple[int, int]) -> PotentialField:
        """phi with phi(start) = 1, phi(goal) = 0 for cells (iy, ix) of the region."""
        (result,) = self.solve_pairs([(start_cell, goal_cell)], block_size=1)
        if isinstance(result, SolverError):
            raise result
        return result

    def solve_pairs(
        self, cell_pairs: Iterable[tuple[tuple[int, int], tuple[int, int]]], block_size=None
    ) -> Iterator[PotentialField | SolverError]:
        """The field of every (start cell, goal cell) pair, in order, solved in blocks.

        The pairs are cut into equal blocks of at most `block_size` (default
        :func:`block_size_for`); each block shares one pass over the factor
        (:meth:`LDLFactor.solve_dipoles`). A block is solved when its first field is asked
        for, so only one block of node potentials is held.
        A pair that cannot be solved yields its :class:`~hpfcan.errors.SolverError` instead
        of a field. Every field is bit for bit the one :meth:`solve` gives alone.
        """
        cell_pairs = list(cell_pairs)
        largest = block_size or block_size_for(self.nodes)
        blocks = max(1, -(-len(cell_pairs) // largest))
        block = max(1, -(-len(cell_pairs) // blocks))  # equal blocks: no short last one
        for first in range(0, len(cell_pairs), block):
            pairs = cell_pairs[first : first + block]
            nodes = [self._pair_nodes(start, goal) for start, goal in pairs]
            dipoles = [(n[0] - 1, n[1] - 1) for n in nodes if not isinstance(n, SolverError)]
            potentials = iter(self.factor.solve_dipoles(dipoles) if dipoles else ())
            for (start, goal), pair_nodes in zip(pairs, nodes, strict=True):
                if isinstance(pair_nodes, SolverError):
                    yield pair_nodes
                    continue
                try:
                    yield self._normalised_field(start, goal, *pair_nodes, next(potentials))
                except SolverError as err:
                    yield err

    def _pair_nodes(self, start_cell, goal_cell) -> tuple[int, int] | SolverError:
        """Nodes (s, g) of a pair, or why the pair cannot be solved."""
        s, g = int(self.node_of[start_cell]), int(self.node_of[goal_cell])
        if s < 0 or g < 0:
            return SolverError(f"start {start_cell} or goal {goal_cell} is not in the region")
        if s == g:
            return SolverError("start and goal fall in the same grid cell; refine the grid")
        return s, g

    def _normalised_field(self, start_cell, goal_cell, s: int, g: int, x: np.ndarray):
        """The field ``phi = (x - x_g) / (x_s - x_g)`` of the grounded solution `x` (nodes - 1,).

        Node 0 is grounded (x_0 = 0) and not an unknown: ``x[k - 1]`` is the potential of
        node k.
        """
        x_s = x[s - 1] if s > 0 else 0.0
        x_g = x[g - 1] if g > 0 else 0.0
        span = x_s - x_g
        if not np.isfinite(span) or span <= 0:
            raise SolverError(
                f"the {self.label} potential solve failed (phi_s - phi_g = {span}); "
                "the conductivity map may be degenerate, raise planner.gamma_floor_db"
            )
        phi, grad_x, grad_y, low, high = _potential_on_grid(
            self.in_region, self.weight_x, self.weight_y, x, True, x_g, span, self.resolution_m
        )
        if low < -MAXIMUM_PRINCIPLE_TOL or high > 1 + MAXIMUM_PRINCIPLE_TOL:
            raise SolverError(
                f"the {self.label} potential violates the maximum principle "
                f"(min {low:.3e}, max {high:.3e}); raise planner.gamma_floor_db"
            )
        return self._assemble_field(start_cell, goal_cell, phi, grad_x, grad_y)

    def _field(self, start_cell, goal_cell, phi_nodes: np.ndarray) -> PotentialField:
        """The field of given node potentials `phi_nodes` (nodes), already normalised."""
        phi, grad_x, grad_y, _, _ = _potential_on_grid(
            self.in_region,
            self.weight_x,
            self.weight_y,
            phi_nodes,
            False,
            0.0,
            1.0,
            self.resolution_m,
        )
        return self._assemble_field(start_cell, goal_cell, phi, grad_x, grad_y)

    def _assemble_field(self, start_cell, goal_cell, phi, grad_x, grad_y) -> PotentialField:
        flux = self.cell_outflow(phi, start_cell)
        return PotentialField(self, start_cell, goal_cell, phi, grad_x, grad_y, flux)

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
