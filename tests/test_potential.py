"""Finite-volume harmonic potentials: exact 1-D solutions, maximum principle, conservation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy import ndimage

from hpfcan.errors import ConfigError, SolverError
from hpfcan.planning.potential import aware_conductivity, build_operator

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


def _centre(cell, h):
    """The centre (x, y) [m] of cell (iy, ix): a point source there is a one-cell condition."""
    return ((cell[1] + 0.5) * h, (cell[0] + 0.5) * h)


def test_one_dimensional_strip_is_exact():
    """In series, the potential drops across each face in proportion to its resistance."""
    gamma = np.array([[1.0, 2.0, 4.0, 0.5, 3.0, 1.0, 8.0]])
    op = build_operator(gamma, np.ones_like(gamma, dtype=bool), 0.1, "strip")
    field = op.solve(_centre((0, 0), 0.1), _centre((0, 6), 0.1))
    g = gamma[0] / gamma.max()
    resistance = 1 / (2 * g[:-1] * g[1:] / (g[:-1] + g[1:]))
    expected = 1 - np.concatenate([[0.0], np.cumsum(resistance)]) / resistance.sum()
    assert np.allclose(field.phi[0], expected, atol=SOLVE_TOL)
    # uniform gamma: linear
    op = build_operator(np.ones((1, 11)), np.ones((1, 11), dtype=bool), 0.1, "uniform")
    phi = op.solve(_centre((0, 0), 0.1), _centre((0, 10), 0.1)).phi[0]
    assert np.allclose(phi, np.linspace(1, 0, 11), atol=SOLVE_TOL)


def test_maximum_principle_and_conservation(rng):
    gamma, region = _random_map(rng)
    op = build_operator(gamma, region, 0.05, "aware")
    for _ in range(5):
        s, g = _two_cells(region, rng)
        field = op.solve(_centre(s, 0.05), _centre(g, 0.05))
        phi = field.phi
        assert np.isnan(phi[~region]).all()
        assert phi[s] == pytest.approx(1.0) and phi[g] == pytest.approx(0.0, abs=1e-15)
        assert field.error_estimate < 1e-8 and field.refinements == 0
        assert np.nanmin(phi) >= -field.error_estimate
        assert np.nanmax(phi) <= 1 + field.error_estimate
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
    field = op.solve(_centre(s, 0.1), _centre(g, 0.1))
    assert np.allclose(field.phi[region], phi_ref[op.node_of[region]], atol=SOLVE_TOL)


def test_conductivity_scale_does_not_matter(rng):
    gamma, region = _random_map(rng, shape=(25, 25))
    s, g = _two_cells(region, rng)
    a = build_operator(gamma, region, 0.1, "a").solve(_centre(s, 0.1), _centre(g, 0.1)).phi
    b = build_operator(1e6 * gamma, region, 0.1, "b").solve(_centre(s, 0.1), _centre(g, 0.1)).phi
    assert np.allclose(a, b, atol=SOLVE_TOL, equal_nan=True)


def test_walls_carry_no_flux_and_gradients_vanish_there(rng):
    gamma, region = _random_map(rng, shape=(30, 40))
    op = build_operator(gamma, region, 0.1, "aware")
    s, g = _two_cells(region, rng)
    field = op.solve(_centre(s, 0.1), _centre(g, 0.1))
    closed_x = ~(region[:, :-1] & region[:, 1:])
    assert np.all(op.weight_x[closed_x] == 0)
    assert np.all(field.grad_x[:, 1:-1][closed_x] == 0)
    assert np.all(field.grad_x[:, [0, -1]] == 0) and np.all(field.grad_y[[0, -1], :] == 0)


def test_factor_survives_pickling(rng):
    import pickle

    gamma, region = _random_map(rng, shape=(20, 20))
    op = build_operator(gamma, region, 0.1, "aware")
    a, b = _two_cells(region, rng)
    s, g = _centre(a, 0.1), np.add(_centre(b, 0.1), (0.013, -0.021))  # one off-centre point
    before = op.solve(s, g).phi
    clone = pickle.loads(pickle.dumps(op))
    assert "factor" not in clone.__dict__
    assert np.allclose(clone.solve(s, g).phi, before, equal_nan=True)


def test_block_solves_are_the_solves_alone_bit_for_bit(rng):
    """Any block size gives each pair exactly its own solve; a bad pair fails alone."""
    gamma, region = _random_map(rng)
    h = 0.05
    op = build_operator(gamma, region, h, "aware")
    # points anywhere in their cells: sources and sinks spread over up to four cells each
    pairs = []
    for _ in range(11):
        s, g = _two_cells(region, rng)
        offset = rng.uniform(-0.45, 0.45, size=(2, 2)) * h
        pairs.append((np.add(_centre(s, h), offset[0]), np.add(_centre(g, h), offset[1])))
    pairs.insert(4, (pairs[0][0], pairs[0][0]))  # same cell: a SolverError at its place
    outside = _centre(tuple(np.argwhere(~region)[0]), h)
    pairs.insert(7, (pairs[1][0], outside))  # goal outside the region: a SolverError too
    bad = (4, 7)
    alone = [op.solve(s, g) for k, (s, g) in enumerate(pairs) if k not in bad]
    assert any(len(f.source.cells) > 1 for f in alone)
    for block_size in (1, 3, 5, 16, None):
        fields = list(op.solve_pairs(pairs, block_size=block_size))
        assert all(isinstance(fields[k], SolverError) for k in bad)
        solved = [f for k, f in enumerate(fields) if k not in bad]
        for got, expected in zip(solved, alone, strict=True):
            assert np.array_equal(got.phi, expected.phi, equal_nan=True)
            assert np.array_equal(got.grad_x, expected.grad_x)
            assert np.array_equal(got.grad_y, expected.grad_y)
            assert got.flux == expected.flux
            assert got.error_estimate == expected.error_estimate
            assert got.refinements == expected.refinements
            assert got.source.strength == expected.source.strength
            assert got.sink.strength == expected.sink.strength


def test_block_solves_refine_each_field_as_alone(rng, monkeypatch):
    """A map that needs refinement: every field of a block is checked and refined by itself."""
    from hpfcan.planning import potential

    gamma = 10 ** rng.choice([-3.0, 3.0], size=(20, 20))  # +-30 dB cell to cell
    region = np.ones(gamma.shape, dtype=bool)
    op = build_operator(gamma, region, 0.1, "aware")
    monkeypatch.setattr(potential, "ACCURACY_TOL", 1e-13)  # forces refinement steps
    pairs = [tuple(_centre(c, 0.1) for c in _two_cells(region, rng)) for _ in range(6)]
    alone = []
    for s, g in pairs:
        try:
            alone.append(op.solve(s, g))
        except SolverError as err:
            alone.append(err)
    assert any(not isinstance(f, SolverError) and f.refinements > 0 for f in alone)
    for block_size in (1, 4, None):
        for got, expected in zip(op.solve_pairs(pairs, block_size), alone, strict=True):
            if isinstance(expected, SolverError):
                assert isinstance(got, SolverError) and str(got) == str(expected)
                continue
            assert got.refinements == expected.refinements
            assert got.error_estimate == expected.error_estimate
            assert np.array_equal(got.phi, expected.phi, equal_nan=True)


def test_sparse_right_hand_sides_match_a_general_solve(rng):
    """Many-term right-hand sides (the forward part walks the union of their tree paths)."""
    gamma, region = _random_map(rng, shape=(30, 30))
    op = build_operator(gamma, region, 0.1, "aware")
    A = op.grounded_laplacian
    n = A.shape[0]
    sources = []
    for terms in (1, 2, 7, 8, 40):
        indices = rng.choice(n, size=terms, replace=False)
        sources.append((indices, rng.normal(size=terms)))
    X = op.factor.solve_block(sources)
    for (indices, values), x in zip(sources, X, strict=True):
        b = np.zeros(n)
        b[indices] = values
        assert np.allclose(x, spla.spsolve(A, b), rtol=0, atol=SOLVE_TOL * np.abs(x).max())
        assert np.array_equal(x, op.factor.solve_sparse(indices, values))
    with pytest.raises(ValueError, match="indices"):
        op.factor.solve_block([(np.array([n]), np.array([1.0]))])


def test_bad_inputs_raise_solver_errors():
    region = np.ones((5, 5), dtype=bool)
    with pytest.raises(SolverError, match="positive"):
        build_operator(np.zeros((5, 5)), region, 0.1, "aware")
    op = build_operator(np.ones((5, 5)), region, 0.1, "blind")
    with pytest.raises(SolverError, match="same grid cell"):
        op.solve((0.11, 0.12), (0.17, 0.19))


def test_aware_conductivity_floor():
    gamma = aware_conductivity(np.array([-50.0, -30.0, 0.0, 20.0]), -30.0)
    assert np.allclose(gamma, [1e-3, 1e-3, 1.0, 100.0])


def test_gamma_floor_is_checked_against_the_maps_range():
    snr = np.array([[-10.0, 5.0], [12.0, 40.0]])
    region = np.array([[True, True], [True, False]])  # 40 dB lies outside the region
    assert aware_conductivity(snr, 11.0, region)[1, 0] == pytest.approx(10**1.2)
    with pytest.raises(ConfigError, match=r"planner.gamma_floor_db: 12 dB .* \(12.0 dB\)"):
        aware_conductivity(snr, 12.0, region)


def test_a_point_source_is_spread_bilinearly_about_the_point(rng):
    """Off a cell centre, each of the four cells around the point injects its bilinear share."""
    gamma, region = _random_map(rng, shape=(30, 30), obstacle_share=0.0)
    op = build_operator(gamma, region, 0.1, "aware")
    start, goal = (1.234, 0.876), (2.21, 2.47)
    field = op.solve(start, goal)
    assert np.nanmin(phi := field.phi) >= -field.error_estimate
    assert np.nanmax(phi) <= 1 + field.error_estimate
    # cell centres around (1.234, 0.876): x 1.15/1.25 (ix 11/12), y 0.85/0.95 (iy 8/9)
    tx, ty = (1.234 - 1.15) / 0.1, (0.876 - 0.85) / 0.1
    shares = {(8, 11): (1 - tx) * (1 - ty), (8, 12): tx * (1 - ty), (9, 11): (1 - tx) * ty}
    shares[(9, 12)] = tx * ty
    spread = dict(zip(map(tuple, field.source.cells), field.source.weights, strict=True))
    assert spread == pytest.approx(shares)
    for cell, share in shares.items():
        assert op.cell_outflow(phi, cell) == pytest.approx(share * field.flux, rel=1e-9)


def _exact_potential(op, start_cell, goal_cell):
    """phi with phi(start) = 1, phi(goal) = 0 in exact rational arithmetic (small maps only)."""
    from fractions import Fraction

    n = op.nodes
    A = [dict() for _ in range(n)]
    for weights, a, b in (
        (op.weight_x, op.node_of[:, :-1], op.node_of[:, 1:]),
        (op.weight_y, op.node_of[:-1, :], op.node_of[1:, :]),
    ):
        for w, i, j in zip(weights.ravel(), a.ravel(), b.ravel(), strict=True):
            if w > 0:
                w = Fraction(float(w))
                A[i][j] = A[i].get(j, 0) - w
                A[j][i] = A[j].get(i, 0) - w
                A[i][i] = A[i].get(i, 0) + w
                A[j][j] = A[j].get(j, 0) + w
    s, g = int(op.node_of[start_cell]), int(op.node_of[goal_cell])
    free = [k for k in range(n) if k not in (s, g)]
    index = {k: r for r, k in enumerate(free)}
    rows = [{index[j]: v for j, v in A[k].items() if j in index} for k in free]
    rhs = [-A[k].get(s, 0) for k in free]
    for k in range(len(free)):  # Gaussian elimination (sparse rows; SPD, no pivoting)
        pivot_row = rows[k]
        for i in [i for i in pivot_row if i > k]:
            factor = rows[i][k] / pivot_row[k]
            for j, v in pivot_row.items():
                if j >= k:
                    rows[i][j] = rows[i].get(j, 0) - factor * v
            rhs[i] -= factor * rhs[k]
    x = [Fraction(0)] * len(free)
    for k in reversed(range(len(free))):
        total = rhs[k] - sum(v * x[j] for j, v in rows[k].items() if j > k)
        x[k] = total / rows[k][k]
    phi = np.zeros(n)
    phi[s] = 1.0
    phi[free] = [float(v) for v in x]
    return phi


def test_an_inaccurate_solve_is_flagged_and_refined(monkeypatch):
    """+-60 dB cell to cell: the factor loses the weak faces; the check catches and fixes it."""
    import hpfcan.planning.potential as potential

    rng = np.random.default_rng(2)
    gamma = 10.0 ** rng.choice([-6, 6], size=(10, 10))
    op = build_operator(gamma, np.ones((10, 10), dtype=bool), 0.1, "aware")
    s, g = (2, 1), (9, 8)
    exact = _exact_potential(op, s, g)[op.node_of]
    # without refinement: really off by more than the tolerance, and flagged
    monkeypatch.setattr(potential, "MAX_REFINEMENTS", 0)
    with pytest.raises(SolverError, match="not accurate to 1e-06"):
        op.solve(_centre(s, 0.1), _centre(g, 0.1))
    monkeypatch.setattr(potential, "ACCURACY_TOL", np.inf)
    raw = op.solve(_centre(s, 0.1), _centre(g, 0.1))
    assert np.abs(raw.phi - exact).max() > 1e-6
    assert raw.error_estimate > np.abs(raw.phi - exact).max()
    monkeypatch.undo()
    # refined on the factor: accurate, and the estimate says so
    field = op.solve(_centre(s, 0.1), _centre(g, 0.1))
    assert field.refinements > 0
    assert np.abs(field.phi - exact).max() < 1e-9
    assert field.error_estimate < potential.ACCURACY_TOL


def test_a_solve_that_stays_inaccurate_is_an_error(monkeypatch):
    import hpfcan.planning.potential as potential

    rng = np.random.default_rng(2)
    gamma = 10.0 ** rng.choice([-6, 6], size=(10, 10))
    op = build_operator(gamma, np.ones((10, 10), dtype=bool), 0.1, "aware")
    monkeypatch.setattr(potential, "ACCURACY_TOL", 1e-30)  # below round-off: never reached
    with pytest.raises(SolverError, match="after 4 refinements.*gamma_floor_db"):
        op.solve((0.25, 0.15), (0.85, 0.95))


def test_valid_solves_on_a_smooth_log_normal_map_pass_at_round_off():
    """20 dB log-normal shadowing: every solve passes (the guard scales with the estimate)."""
    rng = np.random.default_rng(7)
    field = ndimage.gaussian_filter(rng.standard_normal((100, 100)), 6)
    snr_db = 20 * field / field.std()
    op = build_operator(10 ** (snr_db / 10), np.ones((100, 100), dtype=bool), 0.1, "aware")
    L = op.laplacian.tocsr()
    for _ in range(6):
        s, g = _two_cells(np.ones((100, 100), dtype=bool), rng)
        result = op.solve(_centre(s, 0.1), _centre(g, 0.1))
        assert result.error_estimate < 1e-6
        # an independent Dirichlet solve (spsolve, partial pivoting: its own round-off on
        # this 60 dB-range map is ~1e-9) agrees well within the tolerance
        known = np.array([op.node_of[s], op.node_of[g]])
        free = np.setdiff1d(np.arange(op.nodes), known)
        x = spla.spsolve(L[free][:, free].tocsc(), -L[free][:, [known[0]]].toarray().ravel())
        assert np.abs(result.phi.ravel()[free] - x).max() < 1e-7


def test_residual_is_the_plain_face_sum_bit_for_bit():
    """The compiled residual ``r = rhs - L phi`` face by face and its ``max |r_c| / d_c``
    (grounded node left out) equal a plain loop over the cells to the last bit, on a room with
    walls and a varying conductivity, for the solved field and a perturbed one (whose worst
    cell is not the first)."""
    from hpfcan.planning.potential import _residual

    n = 24
    rng = np.random.default_rng(4)
    free = np.ones((n, n), dtype=bool)
    free[8:16, 10] = False
    free[6, 2:9] = False
    cases = []
    for gamma in (np.exp(rng.normal(0.0, 1.0, (n, n))), np.ones((n, n))):
        op = build_operator(gamma, free, 0.1, "aware")
        field = op.solve((0.35, 0.35), (2.05, 2.05))
        cases.append((op, field.phi, np.zeros(op.nodes)))
        # the running maximum of |r| / d rises by small steps: every cell must be compared
        cases += [(op, field.phi, rng.normal(0.0, 1e-3, op.nodes)) for _ in range(10)]
        cases.append((op, field.phi + rng.normal(0.0, 1e-6, field.phi.shape), cases[-1][2]))
    for op, phi, rhs in cases:
        r, worst = _residual(op.in_region, op.weight_x, op.weight_y, phi, rhs, op.ground)
        plain_r, plain_worst, node = [], 0.0, 0
        for iy in range(n):
            for ix in range(n):
                if not op.in_region[iy, ix]:
                    continue
                total = degree = 0.0
                for w, other in (
                    (op.weight_x[iy, ix - 1] if ix > 0 else 0.0, (iy, ix - 1)),
                    (op.weight_x[iy, ix] if ix < n - 1 else 0.0, (iy, ix + 1)),
                    (op.weight_y[iy - 1, ix] if iy > 0 else 0.0, (iy - 1, ix)),
                    (op.weight_y[iy, ix] if iy < n - 1 else 0.0, (iy + 1, ix)),
                ):
                    if w > 0:
                        total += w * (phi[iy, ix] - phi[other])
                        degree += w
                plain_r.append(rhs[node] - total)
                if node != op.ground and degree > 0:
                    plain_worst = max(plain_worst, abs(plain_r[-1]) / degree)
                node += 1
        assert np.array_equal(r, plain_r) and worst == plain_worst
