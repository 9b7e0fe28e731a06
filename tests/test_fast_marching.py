"""The double-double fast marching: the reference solver where it works, and beyond it."""

from __future__ import annotations

import numpy as np
import pytest

from hpfcan.planning.fast_marching import march

H = 0.05
#: Second order with an exact source disc: the largest error beyond 1 m from a point source in
#: a uniform medium, measured 0.63 % (scikit-fmm, from a one-cell circle: 1.2 %).
UNIFORM_RTOL = 0.007
#: Against scikit-fmm on a two-speed map where it converges, T relative to a reference cell
#: (the two differ by their source treatment): measured 0.39 % of the largest value.
REFERENCE_RTOL = 0.006


def _grid(n):
    centres = (np.arange(n) + 0.5) * H
    return np.meshgrid(centres, centres)


def _two_speed_cost(n, contrast):
    """Cost 0.1 on the right half, `contrast` times more on the left half (the source's)."""
    cost = np.full((n, n), 0.1)
    cost[:, : n // 2] *= contrast
    return cost


def test_point_source_in_a_uniform_medium_gives_the_scaled_distance():
    n = 120
    xx, yy = _grid(n)
    distance = np.hypot(xx - 1.0, yy - 1.0)
    T = march(np.full((n, n), 10.0), np.ones((n, n), bool), H, (1.0, 1.0)).value
    far = distance > 1.0
    np.testing.assert_allclose(T[far], 10.0 * distance[far], rtol=UNIFORM_RTOL)


def test_matches_scikit_fmm_where_it_converges():
    skfmm = pytest.importorskip("skfmm")
    n = 120
    xx, yy = _grid(n)
    cost = _two_speed_cost(n, 100.0)
    source = (1.0, 1.0)
    distance = np.hypot(xx - source[0], yy - source[1])
    ours = march(cost, np.ones((n, n), bool), H, source).value
    theirs = np.asarray(skfmm.travel_time(distance - H, 1.0 / cost, dx=H, order=2))
    far = distance > 1.0
    ref = (int(2.5 / H), int(1.0 / H))
    ours, theirs = ours - ours[ref], theirs - theirs[ref]
    assert np.max(np.abs(ours[far] - theirs[far])) < REFERENCE_RTOL * np.max(np.abs(theirs[far]))


@pytest.mark.parametrize("contrast", [1e6, 1e12, 1e18])
def test_steps_survive_behind_a_dark_region(contrast):
    # T on the bright half is about contrast * 0.25 m; its steps of 0.1 * H must still be seen:
    # the bright half is a uniform medium, so |grad T| = 0.1 there
    n = 100
    cost = _two_speed_cost(n, contrast)
    field = march(cost, np.ones((n, n), bool), H, (1.0, 2.5))
    grad_x, grad_y = field.face_gradients()
    gx = 0.5 * (grad_x[:, 1:] + grad_x[:, :-1])
    gy = 0.5 * (grad_y[1:, :] + grad_y[:-1, :])
    bright = np.hypot(gx, gy)[5:-5, n // 2 + 5 : -5]
    assert np.all(np.isfinite(field.value))
    assert np.median(bright) == pytest.approx(0.1, rel=0.02)
    assert np.min(bright) > 0.05


def test_no_free_cell_at_the_source_is_an_error():
    from hpfcan.errors import SolverError

    free = np.zeros((10, 10), bool)
    free[8:, 8:] = True
    with pytest.raises(SolverError, match="no free cell around it"):
        march(np.ones((10, 10)), free, H, (0.1, 0.1))
