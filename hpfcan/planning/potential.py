"""Harmonic potential fields: div(gamma grad phi) = 0 by finite volumes, factored once per map.

Discretisation (cell-centred finite volumes on the workspace grid, 5-point stencil): for every
free cell c, ``sum_f g_f (phi_nb(f) - phi_c) = 0`` over its four faces f, with the face
conductance the harmonic mean ``g_f = 2 g_c g_nb / (g_c + g_nb)``. A face towards an obstacle,
another free region or the outside has ``g_f = 0``: zero flux, the Neumann condition of eq. 6,
with no special code. Positive weights make the matrix an M-matrix, so the discrete maximum
principle holds exactly (checked after every solve).

Factor once, solve per pair (`docs/method.md`, "One factorisation per map"): the graph Laplacian
L depends on the map only. With one node grounded, the reduced L is symmetric positive
definite and factored once (SuperLU, symmetric mode, kept as L D L^T: :class:`LDLFactor`).
For a start cell s and goal cell g, ``L x = e_s - e_g`` injects unit current at s and
extracts it at g; x is discrete-harmonic at every other node, so
``phi = (x - x_g) / (x_s - x_g)`` is exactly the solution with ``phi(s) = 1`` and
``phi(g) = 0``. Start and goal are single cells (point conditions): the streamline geometry
and the argmax of rho on S converge under refinement, while the overall scale of grad phi
drifts like 1/ln(1/h), which affects the reported rho but no path.

Conductivity: communication-aware ``gamma = 10^(max(snr_db, gamma_floor_db)/10)`` (linear
SNR, floored so that it stays positive); communication-blind ``gamma = 1``. Only ln gamma
matters, so gamma is scaled by its maximum before assembly for conditioning.
"""

from __future__ import annotations

import math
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
    "MAXIMUM_PRINCIPLE_TOL",
]

#: Allowed excursion of phi outside [0, 1]: a few hundred ulps of the O(1) values, far below
#: any violation a wrong stencil or sign would produce (those are O(1e-2) or larger).
MAXIMUM_PRINCIPLE_TOL = 1e-9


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
def _solve_dipole(Lp, Li, Lx, d, perm_r, perm_c, parent, a, b):
    """x = A^-1 (e_a - e_b) from ``P A P^T = L D L^T`` (a or b = -1: that term is absent).

    Forward: ``L^-1 e_a`` is non-zero only on the ancestors of a in the elimination tree
    (``parent``), so only those columns are visited. Then the diagonal, then a full
    backward pass with L^T (column dot products).
    """
    n = d.size
    y = np.zeros(n)
    i = perm_r[a] if a >= 0 else -1
    j = perm_r[b] if b >= 0 else -1
    if i >= 0:
        y[i] = 1.0
    if j >= 0:
        y[j] -= 1.0
    while i != -1 or j != -1:  # the union of both ancestor paths, in increasing order
        if j == -1 or (i != -1 and i < j):
            col = i
            i = parent[i]
        elif i == -1 or j < i:
            col = j
            j = parent[j]
        else:
            col = i
            i = parent[i]
            j = parent[j]
        y_col = y[col]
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
    """``P A P^T = L D L^T`` of a symmetric positive definite matrix, for dipole right-hand sides.

    SuperLU factors A in symmetric mode without pivoting (the matrix is SPD), so its row and
    column permutations coincide and its U equals D L^T; only the unit lower factor L (CSC,
    diagonal first in each column), the diagonal D and the elimination tree are kept. A solve
    with ``e_a - e_b`` then skips the zero part of the forward substitution
    (:func:`_solve_dipole`): about half the work of a general solve.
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

    def solve_dipole(self, a: int, b: int) -> np.ndarray:
        """``A^-1 (e_a - e_b)`` (n,); an index of -1 leaves its term out."""
        return _solve_dipole(
            self.Lp, self.Li, self.Lx, self.d, self.perm_r, self.perm_c, self.parent, a, b
        )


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
        s, g = int(self.node_of[start_cell]), int(self.node_of[goal_cell])
        if s < 0 or g < 0:
            raise SolverError(f"start {start_cell} or goal {goal_cell} is not in the region")
        if s == g:
            raise SolverError("start and goal fall in the same grid cell; refine the grid")
        # node 0 is grounded (x_0 = 0) and not an unknown: x[k - 1] is the potential of node k
        x = self.factor.solve_dipole(s - 1, g - 1)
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
