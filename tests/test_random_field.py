"""Exponential Gaussian fields: unit variance everywhere, Euclidean (not Manhattan) correlation."""

from __future__ import annotations

import numpy as np
import pytest

from hpfcan.radio.models.winner.random_field import draw_exponential_field

DECORRELATION_M = 2.0
#: Independent realisations; each contributes PAIRS_PER_FIELD well-separated pairs.
REALISATIONS = 150
PAIRS_PER_FIELD = 9
#: Std of a sample correlation near 1/e from n = 1350 pairs: (1 - rho^2)/sqrt(n) = 0.024, so
#: 0.08 is 3.4 sigma, while the Manhattan law exp(-sqrt(2)) = 0.243 at the diagonal lag is
#: 0.125 away (5 sigma): the test tells the two apart.
CORRELATION_TOL = 0.08
#: Std of a sample variance of n = 1350 unit normals is sqrt(2/n) = 0.038.
VARIANCE_TOL = 0.15


def _pairs(lag_xy):
    """Start points of well separated pairs (12 m apart, exp(-6) correlated) in a 36 m room."""
    grid = np.arange(3) * 12.0 + 3.2  # off the lattice nodes, so interpolation is exercised
    xx, yy = np.meshgrid(grid, grid)
    start = np.stack([xx.ravel(), yy.ravel()], axis=-1)
    return start, start + np.asarray(lag_xy)


def test_correlation_at_the_decorrelation_distance_is_one_over_e_in_every_direction():
    lags = {
        "x": (DECORRELATION_M, 0.0),
        "y": (0.0, DECORRELATION_M),
        "diagonal": (DECORRELATION_M / np.sqrt(2),) * 2,
    }
    start, _ = _pairs((0, 0))
    ends = {name: _pairs(lag)[1] for name, lag in lags.items()}
    a, b = [], {name: [] for name in lags}
    for seed in range(REALISATIONS):
        field = draw_exponential_field((0, 0, 36, 36), DECORRELATION_M, np.random.default_rng(seed))
        a.append(field.at(start[:, 0], start[:, 1]))
        for name, end in ends.items():
            b[name].append(field.at(end[:, 0], end[:, 1]))
    a = np.concatenate(a)
    assert np.var(a) == pytest.approx(1.0, abs=VARIANCE_TOL)
    for name in lags:
        other = np.concatenate(b[name])
        assert np.var(other) == pytest.approx(1.0, abs=VARIANCE_TOL), name
        assert np.corrcoef(a, other)[0, 1] == pytest.approx(np.exp(-1), abs=CORRELATION_TOL), name


def test_lattice_covariance_is_exact():
    """Over many draws the lattice values have the covariance exp(-d / lambda)."""
    draws = 1500
    values = np.stack(
        [
            draw_exponential_field(
                (0, 0, 0.25, 0.25), 1.0, np.random.default_rng(seed)
            ).values.ravel()
            for seed in range(draws)
        ]
    )
    field = draw_exponential_field((0, 0, 0.25, 0.25), 1.0, np.random.default_rng(0))
    ny, nx = field.values.shape
    iy, ix = np.divmod(np.arange(ny * nx), nx)
    d = field.spacing_m * np.hypot(ix[:, None] - ix[None, :], iy[:, None] - iy[None, :])
    sample = values.T @ values / draws
    # entries are sample covariances of n = 1500 pairs: std <= sqrt(2/n) = 0.037
    np.testing.assert_allclose(sample, np.exp(-d / 1.0), atol=0.15)


def test_values_between_nodes_keep_unit_variance_exactly():
    field = draw_exponential_field((0, 0, 4, 4), 2.0, np.random.default_rng(5))
    x0, y0 = field.origin_m
    h = field.spacing_m
    nodes = field.at(np.array([x0 + 3 * h]), np.array([y0 + 2 * h]))
    assert nodes[0] == pytest.approx(field.values[2, 3], abs=1e-12)
    # the normalisation is the interpolation's own std: check it on the exact covariance
    w = np.array([0.25, 0.25, 0.25, 0.25])
    edge, diagonal = np.exp(-h / 2.0), np.exp(-np.sqrt(2) * h / 2.0)
    cov = np.array(
        [
            [1, edge, edge, diagonal],
            [edge, 1, diagonal, edge],
            [edge, diagonal, 1, edge],
            [diagonal, edge, edge, 1],
        ]
    )
    centre = field.at(np.array([x0 + 2.5 * h]), np.array([y0 + 1.5 * h]))[0]
    corners = field.values[1:3, 2:4].ravel()  # (iy, ix), (iy, ix+1), (iy+1, ix), (iy+1, ix+1)
    assert centre == pytest.approx(w @ corners / np.sqrt(w @ cov @ w), abs=1e-12)


def test_same_seed_same_field_any_evaluation_order():
    field = draw_exponential_field((0, 0, 10, 10), 3.0, np.random.default_rng(9))
    again = draw_exponential_field((0, 0, 10, 10), 3.0, np.random.default_rng(9))
    points = np.random.default_rng(1).uniform(0, 10, (500, 2))
    whole = field.at(points[:, 0], points[:, 1])
    pieces = np.concatenate([again.at(p[:, 0], p[:, 1]) for p in np.array_split(points[::-1], 7)])
    np.testing.assert_array_equal(whole, pieces[::-1])
