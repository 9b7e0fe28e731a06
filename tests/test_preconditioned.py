"""Re-planning without a new factor: conjugate gradients on the factor of a nearby map."""

from __future__ import annotations

import numpy as np
import pytest

from hpfcan.planning.potential import build_operator
from hpfcan.planning.preconditioned import (
    MAX_ITERATIONS,
    NotConvergedError,
    PreconditionedSolver,
    condition_bound,
    solve_on_factor,
)


def _room(n: int = 40):
    """A square room with a wall stub, and a smooth log-normal conductivity (20 dB range)."""
    in_region = np.ones((n, n), dtype=bool)
    in_region[n // 2, : n // 2] = False
    y, x = np.mgrid[0:n, 0:n] / n
    snr_db = 10 + 10 * np.sin(3 * x) * np.cos(2 * y)
    return in_region, snr_db


def _operator(snr_db, in_region, label="aware"):
    return build_operator(10 ** (snr_db / 10), in_region, 0.1, label)


def test_iteration_on_a_nearby_factor_gives_the_factored_field():
    in_region, snr_db = _room()
    near = _operator(snr_db, in_region)
    changed = snr_db + 1.5 * np.exp(-((np.arange(40)[None, :] - 30) ** 2) / 20.0)  # +1.5 dB
    factored = _operator(changed, in_region)
    iterative = solve_on_factor(_operator(changed, in_region), near)
    kappa = condition_bound(iterative, near)
    assert 1.2 < kappa < 10 ** (3.0 / 10)  # face ratios inside 10^(+-1.5/10)
    start, goal = (0.42, 3.07), (3.55, 0.61)
    exact = factored.solve(start, goal)
    field = iterative.solve(start, goal)
    assert isinstance(iterative.factor, PreconditionedSolver)
    # the same field to the solver's accuracy; both pass the same a-posteriori check
    assert np.nanmax(np.abs(field.phi - exact.phi)) < 1e-9
    assert field.error_estimate <= 1e-6 and field.refinements == 0
    # the iteration count follows the condition bound (the A'-norm error falls by
    # (sqrt(k) - 1) / (sqrt(k) + 1) a step; the residual criterion costs a few steps more):
    # here 12 and 13 against 11.6, where plain CG would need hundreds
    rate = (np.sqrt(kappa) - 1) / (np.sqrt(kappa) + 1)
    bound = np.log(2e12) / -np.log(rate)
    assert len(iterative.factor.iterations) == 2  # the pair and the accuracy check's A^-1 d
    assert all(1 <= k <= 1.5 * bound for k in iterative.factor.iterations)
    # the operator handed in keeps its own (lazy) factor
    assert "factor" not in factored.__dict__ or factored.factor is not iterative.factor


def test_condition_bound_is_the_spread_of_face_ratios_and_ignores_scale():
    in_region, snr_db = _room(12)
    a = _operator(snr_db, in_region)
    assert condition_bound(_operator(snr_db + 7.0, in_region), a) == pytest.approx(1.0)
    bumped = snr_db.copy()
    bumped[3, 3] += 3.0  # its four faces' harmonic means change
    bound = condition_bound(_operator(bumped, in_region), a)
    assert 1.0 < bound < 10**0.3


def test_a_far_map_does_not_converge_and_says_so():
    in_region, snr_db = _room()
    near = _operator(snr_db, in_region)
    far = solve_on_factor(_operator(-snr_db * 3, in_region), near)  # 60 dB the other way
    assert condition_bound(far, near) > 1e4
    with pytest.raises(NotConvergedError, match="relative residual"):
        far.factor.solve(np.ones(far.factor.unknowns))
    assert far.factor.iterations == [MAX_ITERATIONS]


def test_the_preconditioner_must_share_the_region():
    in_region, snr_db = _room(12)
    other = in_region.copy()
    other[0, 0] = False
    with pytest.raises(ValueError, match="same region"):
        solve_on_factor(_operator(snr_db, in_region), _operator(snr_db, other))
