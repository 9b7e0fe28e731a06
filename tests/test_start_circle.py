"""rho on the start circle S against continuum references, and the start direction's convergence.

References: blind, the Neumann rectangle's source-sink pair by its image series (closed form in
x, exponentially convergent in y); aware, the analytic GHPF gamma = exp(2 kappa x), for which
phi = exp(-kappa x) psi turns div(gamma grad phi) = 0 into lap(psi) = kappa^2 psi, whose point
source is K0(kappa r) / (2 pi). Before the near-field correction rho on S was off by 10 to
60 % (normalised) and the start direction by up to 170 deg on these cases.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import k0, k1

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.lattice_green import potential_kernel
from hpfcan.planning.potential import build_operator
from hpfcan.planning.start_circle import near_field_gradient, sample_start_circle
from hpfcan.scenario.config import load_config
from hpfcan.scenario.gallery import empty_room, wall_room

RADIUS_M = 0.1
DIRECTIONS = 72
STEP_DEG = 360 / DIRECTIONS
#: the issue's bar for rho(theta) / mean after normalisation
RHO_TOL = 0.01
FINE = np.linspace(0, 2 * np.pi, 7200, endpoint=False)


def _circle(start, angles_rad):
    return np.asarray(start) + RADIUS_M * np.column_stack([np.cos(angles_rad), np.sin(angles_rad)])


def _rectangle_gradient(p, source, sink, width, height, terms=12):
    """grad phi (k, 2) of a unit source and sink in a Neumann rectangle [0, W] x [0, H].

    The four mirror images of each point repeat with periods 2W, 2H; summing the x images in
    closed form, ``sum_n ln|z - z_j - 2 W n| = ln|sin(pi (z - z_j) / 2W)|``, leaves the complex
    velocity ``-(1/2 pi) sum_j q_j sum_m (pi / 2W) cot(pi (z - z_j - 2 i H m) / 2W)``, whose
    y images cancel exponentially (zero net charge).
    """
    z = p[:, 0] + 1j * p[:, 1]
    total = np.zeros(len(z), dtype=complex)
    for charge, (x0, y0) in ((1, source), (-1, sink)):
        for zj in (x0 + 1j * y0, -x0 + 1j * y0, x0 - 1j * y0, -x0 - 1j * y0):
            for m in range(-terms, terms + 1):
                total += (
                    charge
                    * np.pi
                    / (2 * width)
                    / np.tan(np.pi * (z - zj - 2j * height * m) / (2 * width))
                )
    velocity = -total / (2 * np.pi)
    return np.column_stack([velocity.real, -velocity.imag])


def _ghpf_rho(p, source, sink, kappa):
    """gamma |grad phi| (k,) of the free-space GHPF with gamma = exp(2 kappa x)."""
    grad = np.zeros(p.shape)
    for charge, c in ((1, source), (-1, sink)):
        d = p - np.asarray(c)
        r = np.hypot(d[:, 0], d[:, 1])
        amp = charge * np.exp(-kappa * c[0]) / (2 * np.pi)
        psi = amp * k0(kappa * r)
        dpsi = -amp * kappa * k1(kappa * r)[:, None] * d / r[:, None]
        dpsi[:, 0] -= kappa * psi
        grad += np.exp(-kappa * p[:, 0])[:, None] * dpsi
    return np.exp(2 * kappa * p[:, 0]) * np.hypot(grad[:, 0], grad[:, 1])


def _angle_error(a_deg, b_deg):
    return abs((a_deg - b_deg + 180) % 360 - 180)


def test_lattice_green_function_exact_values_and_asymptotics():
    a = potential_kernel(40)[:41, :41]
    assert a[1, 0] == pytest.approx(0.25, abs=1e-14)
    assert a[1, 1] == pytest.approx(1 / np.pi, abs=1e-14)
    assert a[2, 0] == pytest.approx(1 - 2 / np.pi, abs=1e-14)
    m, n = np.meshgrid(np.arange(41), np.arange(41), indexing="ij")
    r, theta = np.hypot(m, n), np.arctan2(n, m)
    far = r >= 10
    expansion = (np.log(r[far]) + np.euler_gamma + 1.5 * np.log(2)) / (2 * np.pi) - np.cos(
        4 * theta[far]
    ) / (24 * np.pi * r[far] ** 2)
    assert np.abs(a[far] - expansion).max() < 5e-6  # the O(r^-4) term
    # the 5-point Laplacian of G = -a is -delta
    full = -a[np.abs(np.arange(-30, 31))[:, None], np.abs(np.arange(-30, 31))[None, :]]
    lap = full[:-2, 1:-1] + full[2:, 1:-1] + full[1:-1, :-2] + full[1:-1, 2:] - 4 * full[1:-1, 1:-1]
    delta = np.zeros_like(lap)
    delta[29, 29] = 1.0
    assert np.abs(lap + delta).max() < 1e-12


#: blind pairs in a 4 m x 3 m rectangle: start anywhere in its cell, bearing on and off the axes
BLIND_PAIRS = [
    ((1.0, 1.5), 0.0),
    ((1.03, 1.21), 20.0),
    ((0.93, 0.87), 30.0),
    ((1.11, 0.77), 45.0),
    ((1.37, 0.66), 65.0),
    ((2.9, 1.9), 160.0),
    ((2.13, 2.31), 250.0),
]


@pytest.mark.parametrize("resolution_m", [0.1, 0.05, 0.025])
def test_blind_rho_on_s_matches_the_image_series(resolution_m):
    width, height = 4.0, 3.0
    shape = (round(height / resolution_m), round(width / resolution_m))
    op = build_operator(np.ones(shape), np.ones(shape, dtype=bool), resolution_m, "blind")
    for start, bearing in BLIND_PAIRS:
        b = np.deg2rad(bearing)
        goal = (start[0] + 1.6 * np.cos(b), start[1] + 1.6 * np.sin(b))
        circle = sample_start_circle(op.solve(start, goal), start, RADIUS_M, DIRECTIONS)
        ref = np.hypot(*_rectangle_gradient(circle.points_m, start, goal, width, height).T)
        np.testing.assert_allclose(circle.rho / circle.rho.mean(), ref / ref.mean(), atol=RHO_TOL)
        fine = np.hypot(*_rectangle_gradient(_circle(start, FINE), start, goal, width, height).T)
        best = np.rad2deg(FINE[np.argmax(fine)])
        assert _angle_error(circle.angles_deg[circle.best], best) <= STEP_DEG / 2 + 1e-9


#: starts whose S crosses the room's border (one of them in a corner), with their goals
WALL_PAIRS = [
    ((0.05, 1.5), (3.5, 1.0)),
    ((0.03, 1.2), (2.5, 2.0)),
    ((1.9, 0.07), (1.0, 2.5)),
    ((0.06, 0.08), (3.0, 2.0)),
    ((3.93, 2.5), (1.0, 1.2)),
    ((2.0, 2.95), (2.5, 0.5)),
    ((0.09, 2.0), (2.0, 0.4)),
]


@pytest.mark.parametrize("resolution_m", [0.1, 0.05, 0.025])
def test_blind_rho_on_s_next_to_the_walls_matches_the_image_series(resolution_m):
    """S crosses the wall: rho / mean on its free samples within 1e-3 of the image series
    (measured at most 6e-4; without the wall correction 2 to 15 % at 0.05 m), the start the
    reference's best free sample."""
    width, height = 4.0, 3.0
    shape = (round(height / resolution_m), round(width / resolution_m))
    op = build_operator(np.ones(shape), np.ones(shape, dtype=bool), resolution_m, "blind")
    for start, goal in WALL_PAIRS:
        circle = sample_start_circle(op.solve(start, goal), start, RADIUS_M, DIRECTIONS)
        free = np.isfinite(circle.rho)
        assert 0 < free.sum() < DIRECTIONS
        rho = circle.rho[free]
        ref = np.hypot(*_rectangle_gradient(circle.points_m[free], start, goal, width, height).T)
        np.testing.assert_allclose(rho / rho.mean(), ref / ref.mean(), atol=1e-3)
        assert circle.angles_deg[circle.best] == circle.angles_deg[free][np.argmax(ref)]


def test_aware_rho_on_s_matches_the_analytic_ghpf():
    """gamma = exp(2 kappa x), kappa = 1/m (8.7 dB/m) in a 6 m room; second-order convergence."""
    kappa, size = 1.0, 6.0
    cases = [((2.63, 3.11), 20.0), ((3.13, 2.79), 135.0), ((2.98, 3.33), 250.0)]
    errors = []
    for resolution_m in (0.1, 0.05, 0.025):
        n = round(size / resolution_m)
        x = (np.arange(n) + 0.5) * resolution_m
        gamma = np.exp(2 * kappa * x)[None, :].repeat(n, axis=0)
        op = build_operator(gamma, np.ones((n, n), dtype=bool), resolution_m, "aware")
        worst = 0.0
        for start, bearing in cases:
            b = np.deg2rad(bearing)
            goal = (start[0] + 1.2 * np.cos(b), start[1] + 1.2 * np.sin(b))
            circle = sample_start_circle(op.solve(start, goal), start, RADIUS_M, DIRECTIONS)
            ref = _ghpf_rho(circle.points_m, start, goal, kappa)
            worst = max(worst, np.abs(circle.rho / circle.rho.mean() - ref / ref.mean()).max())
            best = np.rad2deg(FINE[np.argmax(_ghpf_rho(_circle(start, FINE), start, goal, kappa))])
            # rho is flat near its maximum (1e-3 between neighbours): within one step
            assert _angle_error(circle.angles_deg[circle.best], best) <= STEP_DEG
        errors.append(worst)
    # S is one cell wide at 0.1 m: 3.4 %; then 0.85 % and 0.2 %
    assert errors[0] < 0.04 and errors[1] < RHO_TOL and errors[2] < RHO_TOL / 2
    assert errors[0] / errors[1] > 3 and errors[1] / errors[2] > 3


def test_start_direction_and_path_length_converge_over_four_grids():
    """0.1 / 0.05 / 0.025 / 0.0125 m, blind and aware (before: 315 / 95 / 355 / 15 deg)."""
    bearing = np.deg2rad(30)
    empty = ((0.83, 1.07), (0.83 + 3 * np.cos(bearing), 1.07 + 3 * np.sin(bearing)))
    for make, (start, goal) in ((empty_room, empty), (wall_room, ((0.6, 2.8), (3.4, 2.8)))):
        angles, lengths = {"blind": [], "aware": []}, {"blind": [], "aware": []}
        for resolution_m in (0.1, 0.05, 0.025, 0.0125):
            ctx = build_context(make(resolution_m=resolution_m, start_m=start, goal_m=goal))
            pair = solve_pair(ctx, start, goal)
            for planner in angles:
                path = pair.planners[planner].trajectory
                assert path.status == "reached"
                angles[planner].append(path.start_angle_deg)
                lengths[planner].append(path.length_m)
        for planner in angles:
            finest = angles[planner][-1]
            assert all(_angle_error(a, finest) <= STEP_DEG for a in angles[planner])
            assert np.allclose(lengths[planner], lengths[planner][-1], rtol=0.015)
        if make is empty_room:  # nearly straight: 3.30 m for a 3.00 m pair before
            assert lengths["blind"][-1] == pytest.approx(3.0, rel=0.01)


def _plain_conductivity(field, pts):
    """gamma at points written out in numpy: ln gamma interpolated bilinearly between the
    region's cell centres, the own cell's gamma where none of the four is in the region."""
    op = field.operator
    h = op.resolution_m
    ny, nx = op.shape
    fx, fy = pts[:, 0] / h - 0.5, pts[:, 1] / h - 0.5
    ix0, iy0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = fx - ix0, fy - iy0
    log_sum, weight_sum = np.zeros(len(pts)), np.zeros(len(pts))
    for dy, wy in ((0, 1 - ty), (1, ty)):
        for dx, wx in ((0, 1 - tx), (1, tx)):
            cy, cx = iy0 + dy, ix0 + dx
            inside = (cy >= 0) & (cy < ny) & (cx >= 0) & (cx < nx)
            cy, cx = np.clip(cy, 0, ny - 1), np.clip(cx, 0, nx - 1)
            use = inside & op.in_region[cy, cx]
            w = np.where(use, wx * wy, 0.0)
            log_sum += w * np.log(np.where(use, op.gamma[cy, cx], 1.0))
            weight_sum += w
    home = op.gamma[
        np.clip(np.floor(pts[:, 1] / h).astype(int), 0, ny - 1),
        np.clip(np.floor(pts[:, 0] / h).astype(int), 0, nx - 1),
    ]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight_sum > 0, np.exp(log_sum / weight_sum), home)


def test_conductivity_on_s_is_the_plain_interpolation_bit_for_bit():
    """The compiled gamma at points equals the numpy formula to the last bit on the default
    room's aware map (points anywhere: free, next to walls, inside obstacles, on the border),
    and is the cell's own gamma at a free cell's centre."""
    from hpfcan.planning.start_circle import conductivity_at

    ctx = build_context(load_config())
    field = ctx.operators["aware"].solve((1.0, 9.0), (9.0, 9.0))
    rng = np.random.default_rng(7)
    pts = np.vstack([rng.uniform(0.0, 10.0, (4000, 2)), [[0.0, 0.0], [10.0, 10.0], [5.0, 0.0]]])
    got, expected = conductivity_at(field, pts), _plain_conductivity(field, pts)
    assert np.array_equal(got, expected, equal_nan=True)
    assert np.isfinite(got).sum() > 3000
    op = field.operator
    iy, ix = np.argwhere(op.interior)[::97].T
    centres = np.column_stack([(ix + 0.5), (iy + 0.5)]) * op.resolution_m
    np.testing.assert_allclose(conductivity_at(field, centres), op.gamma[iy, ix], rtol=1e-13)


def _plain_regular_faces(field, pts, images=()):
    """The regular part's face gradients around `pts` written out in numpy (window, lattice
    Green's functions of the sources within reach subtracted, closed faces from the continuum
    singular part)."""
    from hpfcan.planning.start_circle import (
        MAX_OFFSET_CELLS,
        _points_window,
        _singular_gradient,
    )

    op = field.operator
    h = op.resolution_m
    ny, nx = op.shape
    ix0, iy0, ix1, iy1 = _points_window(pts, h)
    ix0, iy0, ix1, iy1 = max(ix0, 0), max(iy0, 0), min(ix1, nx), min(iy1, ny)
    iy, ix = np.mgrid[iy0:iy1, ix0:ix1]
    regular = field.phi[iy0:iy1, ix0:ix1].copy()
    included = []
    for src in (field.source, field.sink, *images):
        dy = np.abs(iy[..., None] - src.cells[:, 0])
        dx = np.abs(ix[..., None] - src.cells[:, 1])
        reach = int(max(dx.max(), dy.max()))
        if reach > MAX_OFFSET_CELLS:
            continue
        regular += src.strength * (potential_kernel(reach)[dy, dx] @ src.weights)
        included.append(src)
    height, width = regular.shape
    xs, ys = (ix0 + np.arange(width + 1)) * h, (iy0 + np.arange(height) + 0.5) * h
    face_x = -_singular_gradient(included, np.stack(np.meshgrid(xs, ys), axis=-1))[..., 0]
    xs, ys = (ix0 + np.arange(width) + 0.5) * h, (iy0 + np.arange(height + 1)) * h
    face_y = -_singular_gradient(included, np.stack(np.meshgrid(xs, ys), axis=-1))[..., 1]
    open_x = op.weight_x[iy0:iy1, ix0 : ix1 - 1] > 0
    open_y = op.weight_y[iy0 : iy1 - 1, ix0:ix1] > 0
    face_x[:, 1:-1] = np.where(open_x, np.diff(regular, axis=1) / h, face_x[:, 1:-1])
    face_y[1:-1, :] = np.where(open_y, np.diff(regular, axis=0) / h, face_y[1:-1, :])
    return face_x, face_y, (ix0, iy0), included


def test_regular_faces_are_the_plain_formula_bit_for_bit():
    """The compiled face gradients of the regular part around S equal the numpy formula to
    the last bit, with and without wall images, on pairs of the default room whose start is
    in open space, next to a wall or in a corner, and whose goal is near S or far from it."""
    from hpfcan.planning.start_circle import _regular_faces, _wall_images, _wall_mirrors

    ctx = build_context(load_config())
    seen = {"images": 0, "sink": 0}
    for start, goal in (
        ((1.0, 9.0), (9.0, 9.0)),  # open space, sink far away
        ((1.0, 9.0), (1.8, 9.3)),  # the sink within reach of S
        ((4.07, 1.0), (8.0, 3.0)),  # next to the first wall (x = 4 + inflation)
        ((0.2, 0.2), (3.0, 1.0)),  # the room's corner
    ):
        for planner in ("aware", "blind"):
            field = ctx.operators[planner].solve(start, goal)
            pts = sample_start_circle(field, start, 0.1, 72).points_m
            for images in ((), _wall_images(field, _wall_mirrors(field, 0.1))):
                got = _regular_faces(field, pts, images)
                expected = _plain_regular_faces(field, pts, images)
                seen["images"] += len(images) > 0
                seen["sink"] += any(s is field.sink for s in got[4])
                assert got[2] == expected[2]
                assert [s.point_m.tolist() for s in got[4]] == [
                    s.point_m.tolist() for s in expected[3]
                ]
                for face, plain in zip(got[:2], expected[:2], strict=True):
                    assert np.array_equal(face, plain, equal_nan=True)
    assert seen["images"] >= 2 and seen["sink"] >= 2


def _field_on(gamma: np.ndarray, resolution_m: float):
    op = build_operator(gamma, np.ones(gamma.shape, dtype=bool), resolution_m, "aware")
    return op.solve((0.5, 0.5), (1.5, 1.5))


def test_the_conductivity_error_on_s_is_zero_on_smooth_maps_and_the_jump_at_an_edge():
    """conductivity_uncertainty: 0 (to round-off) on a uniform and on an exponential map (ln
    gamma linear, where the interpolation is exact), O(h^2) on a curved one, and at a 10 dB
    edge between two cell centres the distance of the interpolated ln gamma to the farther
    side, 0 beyond."""
    from hpfcan.planning.start_circle import conductivity_at, conductivity_uncertainty

    h, n = 0.05, 40
    centres = (np.arange(n) + 0.5) * h
    x = np.linspace(0.3, 1.7, 141)
    pts = np.column_stack([x, np.full_like(x, 1.01)])
    for gamma in (np.ones((n, n)), np.exp(3.0 * centres)[None, :].repeat(n, axis=0)):
        field = _field_on(gamma, h)
        assert np.all(conductivity_uncertainty(field, pts, conductivity_at(field, pts)) < 1e-12)
    # ln gamma = c x^2: second difference 2 c h^2 everywhere
    curved = np.exp(2.0 * centres**2)[None, :].repeat(n, axis=0)
    field = _field_on(curved, h)
    e = conductivity_uncertainty(field, pts, conductivity_at(field, pts))
    assert np.all(e <= 2 * 2.0 * h**2 + 1e-12) and e.max() > 0
    # an edge at x = 1.0 m (a cell face): the centres 0.975 and 1.025 straddle it
    jump = np.log(10.0)
    step = np.where(centres < 1.0, 1.0, 10.0)[None, :].repeat(n, axis=0)
    field = _field_on(step, h)
    gamma_at = conductivity_at(field, pts)
    e = conductivity_uncertainty(field, pts, gamma_at)
    between = (x > 0.975) & (x < 1.025)
    log_gamma = np.log(gamma_at)
    np.testing.assert_allclose(
        e[between], np.maximum(log_gamma[between], jump - log_gamma[between]), atol=1e-12
    )
    assert np.all(e[(x < 0.975 - 1e-9) | (x > 1.025 + 1e-9)] == 0.0)


def test_walls_near_s_are_mirrored_only_when_the_images_treat_them_exactly():
    """A start by one wall or in a corner of the room: "mirrored" (the error estimate is the
    correction's accuracy); in a corridor as wide as S (a second wall in the same
    axis) or by the end of a wall: "other" (the error is the correction's size or the
    envelope of :func:`other_wall_error`, the larger); in open space: "none" (no correction,
    no error)."""
    from hpfcan.planning.start_circle import (
        _look_window,
        other_wall_error,
        wall_accuracy,
        wall_corrected_speed,
    )

    h = 0.05
    free = np.ones((60, 80), dtype=bool)
    corridor = free.copy()
    corridor[34:, :] = False  # the room is 1.7 m high: a corridor 0.1 m above y = 1.6 m
    corridor[:30, :] = False
    stub = free.copy()
    stub[:, 40:] = False
    stub[45:, 40:] = True  # the wall x = 2 m ends at y = 2.25 m
    cases = [
        (free, (0.05, 1.5), (3.5, 0.5), "mirrored"),
        (free, (0.06, 0.08), (3.5, 0.5), "mirrored"),
        (corridor, (2.0, 1.6), (3.5, 1.6), "other"),
        (stub, (1.96, 2.2), (3.5, 2.8), "other"),
        (free, (2.0, 1.5), (3.5, 0.5), "none"),
    ]
    for in_region, start, goal, expected in cases:
        op = build_operator(np.ones(in_region.shape), in_region, h, "blind")
        field = op.solve(start, goal)
        circle = sample_start_circle(field, start, RADIUS_M, DIRECTIONS)
        pts = circle.points_m
        plain = np.hypot(*near_field_gradient(field, pts).T)
        speed, walls = wall_corrected_speed(field, pts, RADIUS_M, plain)
        assert walls == expected, (start, walls)
        free_samples = np.isfinite(circle.rho)
        error = circle.uncertainty * np.ptp(circle.rho[free_samples])  # rho units
        if expected == "mirrored":
            np.testing.assert_allclose(
                error[free_samples], wall_accuracy(h, RADIUS_M) * circle.rho[free_samples]
            )
        elif expected == "other":
            window = _look_window(field, pts, RADIUS_M)
            envelope = np.nanmean(circle.rho) * other_wall_error(field, pts, window)
            correction = circle.rho * np.abs(speed - plain) / speed
            np.testing.assert_allclose(
                error[free_samples], np.maximum(correction, envelope)[free_samples]
            )
        else:
            assert np.all(error[free_samples] == 0.0) and speed is plain


def _room_with_a_block(h: float) -> np.ndarray:
    """A 3 m x 2 m room with a block over x >= 1.5 m, y >= 1 m: a convex corner at (1.5, 1)."""
    in_region = np.ones((round(2 / h), round(3 / h)), dtype=bool)
    in_region[round(1.0 / h) :, round(1.5 / h) :] = False
    return in_region


def test_rho_by_a_convex_corner_changes_with_the_grid_within_its_error():
    """Next to an obstacle's convex corner no image applies ("other") and the lattice field is
    singular there, so rho on S changes with the grid by far more than away from walls. The
    error each sample carries must hold that change against a grid four times finer: for
    every sample, the change of its rho difference to the best sample (rho / mean) is within
    the two samples' errors (what the near-best arc compares), and the finer grid's start
    lies in the coarser grid's arc. The size of the wall correction alone, the error these
    starts had before, holds none of them."""
    from hpfcan.planning.start_circle import wall_corrected_speed

    goal = (0.3, 1.7)
    largest = 0.0
    for start in [(1.45, 0.95), (1.45, 0.88), (1.42, 0.93)]:
        fields = {}
        for h in (0.05, 0.0125):
            in_region = _room_with_a_block(h)
            op = build_operator(np.ones(in_region.shape), in_region, h, "blind")
            fields[h] = op.solve(start, goal)
        coarse, fine = (
            sample_start_circle(fields[h], start, RADIUS_M, DIRECTIONS) for h in (0.05, 0.0125)
        )
        field, pts = fields[0.05], coarse.points_m
        plain = np.hypot(*near_field_gradient(field, pts).T)
        speed, walls = wall_corrected_speed(field, pts, RADIUS_M, plain)
        assert walls == "other"
        free = np.isfinite(coarse.rho) & np.isfinite(fine.rho)
        mean = np.nanmean(coarse.rho[free])
        a, b = coarse.rho / mean, fine.rho / np.nanmean(fine.rho[free])
        best = coarse.best
        change = np.abs((a - a[best]) - (b - b[best]))[free]
        error = coarse.uncertainty * np.ptp(coarse.rho[np.isfinite(coarse.rho)]) / mean
        assert np.all(change <= (error + error[best])[free]), start
        correction = coarse.rho * np.abs(speed - plain) / speed / mean
        assert not np.all(change <= (correction + correction[best])[free]), start
        lo, hi = coarse.arc_deg
        assert (fine.angles_deg[fine.best] - lo) % 360 <= hi - lo, start
        largest = max(largest, change.max())
    assert largest > 0.2  # the grid does move rho here: the check is not vacuous
