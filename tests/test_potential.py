"""Finite-volume harmonic potentials: exact 1-D solutions, maximum principle, conservation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy import ndimage

from hpfcan.errors import SolverError
from hpfcan.planning.potential import MAXIMUM_PRINCIPLE_TOL, aware_conductivity, build_operator

#: Direct-solver agreement: residuals of SuperLU on these small SPD systems are ~1e-13.
SOLVE_TOL = 1e-9


def _random_map(rng, shape=(40, 50), obstacle_share=0.15):
    gamma = 10 ** rng.uniform(-3, 3, size=shape)  # six decades of conductivity
    blocked = ndimage.binary_dilation(rng.random(shape) < obstacle_share / 5, iterations=1)
    labels, _ = ndimage.label(~blocked)
    largest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
    return gamma, labels == largest


def _two_cells(region, rng):
    cells = np.argwhere(region)
    a, b = rng.choice(len(cells), size=2, replace=False)
    return tuple(cells[a]), tuple(cells[b])


def test_one_dimensional_strip_is_exact():
    """In series, the potential drops across each face in proportion to its resistance."""
    gamma = np.array([[1.0, 2.0, 4.0, 0.5, 3.0, 1.0, 8.0]])
    op = build_operator(gamma, np.ones_like(gamma, dtype=bool), 0.1, "strip")
    field = op.solve((0, 0), (0, 6))
    g = gamma[0] / gamma.max()
    resistance = 1 / (2 * g[:-1] * g[1:] / (g[:-1] + g[1:]))
    expected = 1 - np.concatenate([[0.0], np.cumsum(resistance)]) / resistance.sum()
    assert np.allclose(field.phi[0], expected, atol=SOLVE_TOL)
    # uniform gamma: linear
    op = build_operator(np.ones((1, 11)), np.ones((1, 11), dtype=bool), 0.1, "uniform")
    assert np.allclose(op.solve((0, 0), (0, 10)).phi[0], np.linspace(1, 0, 11), atol=SOLVE_TOL)


def test_maximum_principle_and_conservation(rng):
    gamma, region = _random_map(rng)
    op = build_operator(gamma, region, 0.05, "aware")
    for _ in range(5):
        s, g = _two_cells(region, rng)
        field = op.solve(s, g)
        phi = field.phi
        assert np.isnan(phi[~region]).all()
        assert phi[s] == pytest.approx(1.0) and phi[g] == pytest.approx(0.0, abs=1e-15)
        assert np.nanmin(phi) >= -MAXIMUM_PRINCIPLE_TOL
        assert np.nanmax(phi) <= 1 + MAXIMUM_PRINCIPLE_TOL
        # flux out of the start equals the flux into the goal, and is positive
        outflow_goal = op.cell_outflow(phi, g)
        assert field.flux > 0
        assert field.flux == pytest.approx(-outflow_goal, rel=1e-9)
        # every other cell conserves current: L phi = 0 there
        residual = op.laplacian @ phi[region]
        nodes = op.node_of
        residual[[nodes[s], nodes[g]]] = 0.0
        assert np.abs(residual).max() < SOLVE_TOL * field.flux
        # Dirichlet principle: the energy phi^T L phi equals the current Q
        energy = phi[region] @ (op.laplacian @ phi[region])
        assert energy == pytest.approx(field.flux, rel=1e-9)


def test_matches_dirichlet_elimination_with_spsolve(rng):
    """The factor-once point-flux trick equals the textbook Dirichlet solve."""
    gamma, region = _random_map(rng, shape=(30, 30))
    op = build_operator(gamma, region, 0.1, "aware")
    s, g = _two_cells(region, rng)
    L = op.laplacian.tocsr()
    known = np.array([op.node_of[s], op.node_of[g]])
    values = np.array([1.0, 0.0])
    free = np.setdiff1d(np.arange(op.nodes), known)
    rhs = -L[free][:, known] @ values
    x = spla.spsolve(L[free][:, free].tocsc(), rhs)
    phi_ref = np.empty(op.nodes)
    phi_ref[known] = values
    phi_ref[free] = x
    field = op.solve(s, g)
    assert np.allclose(field.phi[region], phi_ref[op.node_of[region]], atol=SOLVE_TOL)


def test_conductivity_scale_does_not_matter(rng):
    gamma, region = _random_map(rng, shape=(25, 25))
    s, g = _two_cells(region, rng)
    a = build_operator(gamma, region, 0.1, "a").solve(s, g).phi
    b = build_operator(1e6 * gamma, region, 0.1, "b").solve(s, g).phi
    assert np.allclose(a, b, atol=SOLVE_TOL, equal_nan=True)


def test_walls_carry_no_flux_and_gradients_vanish_there(rng):
    gamma, region = _random_map(rng, shape=(30, 40))
    op = build_operator(gamma, region, 0.1, "aware")
    field = op.solve(*_two_cells(region, rng))
    closed_x = ~(region[:, :-1] & region[:, 1:])
    assert np.all(op.weight_x[closed_x] == 0)
    assert np.all(field.grad_x[:, 1:-1][closed_x] == 0)
    assert np.all(field.grad_x[:, [0, -1]] == 0) and np.all(field.grad_y[[0, -1], :] == 0)


def test_factor_survives_pickling(rng):
    import pickle

    gamma, region = _random_map(rng, shape=(20, 20))
    op = build_operator(gamma, region, 0.1, "aware")
    s, g = _two_cells(region, rng)
    before = op.solve(s, g).phi
    clone = pickle.loads(pickle.dumps(op))
    assert "factor" not in clone.__dict__
    assert np.allclose(clone.solve(s, g).phi, before, equal_nan=True)


def test_block_solves_are_the_solves_alone_bit_for_bit(rng):
    """Any block size gives each pair exactly its own solve; a bad pair fails alone."""
    gamma, region = _random_map(rng)
    op = build_operator(gamma, region, 0.05, "aware")
    pairs = [_two_cells(region, rng) for _ in range(11)]
    pairs.insert(4, (pairs[0][0], pairs[0][0]))  # same cell: a SolverError at its place
    alone = [op.solve(s, g) for s, g in pairs if s != g]
    for block_size in (1, 3, 5, 16, None):
        fields = list(op.solve_pairs(pairs, block_size=block_size))
        assert isinstance(fields[4], SolverError)
        solved = fields[:4] + fields[5:]
        for got, expected in zip(solved, alone, strict=True):
            assert np.array_equal(got.phi, expected.phi, equal_nan=True)
            assert np.array_equal(got.grad_x, expected.grad_x)
            assert np.array_equal(got.grad_y, expected.grad_y)
            assert got.flux == expected.flux


def test_sparse_right_hand_sides_match_a_general_solve(rng):
    """Many-term right-hand sides (the forward part walks the union of their tree paths)."""
    gamma, region = _random_map(rng, shape=(30, 30))
    op = build_operator(gamma, region, 0.1, "aware")
    A = op.laplacian[1:, 1:].tocsc()
    n = A.shape[0]
    sources = []
    for terms in (1, 2, 7, 40):
        indices = rng.choice(n, size=terms, replace=False)
        sources.append((indices, rng.normal(size=terms)))
    X = op.factor.solve_sparse(sources)
    for (indices, values), x in zip(sources, X, strict=True):
        b = np.zeros(n)
        b[indices] = values
        assert np.allclose(x, spla.spsolve(A, b), rtol=0, atol=SOLVE_TOL * np.abs(x).max())
    with pytest.raises(ValueError, match="indices"):
        op.factor.solve_sparse([(np.array([n]), np.array([1.0]))])


def test_bad_inputs_raise_solver_errors():
    region = np.ones((5, 5), dtype=bool)
    with pytest.raises(SolverError, match="positive"):
        build_operator(np.zeros((5, 5)), region, 0.1, "aware")
    op = build_operator(np.ones((5, 5)), region, 0.1, "blind")
    with pytest.raises(SolverError, match="same grid cell"):
        op.solve((1, 1), (1, 1))


def test_aware_conductivity_floor():
    gamma = aware_conductivity(np.array([-50.0, -30.0, 0.0, 20.0]), -30.0)
    assert np.allclose(gamma, [1e-3, 1e-3, 1.0, 100.0])
