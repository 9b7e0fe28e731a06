"""aware_online as it was before its cost was cut: the reference the faster code must match.

Every re-plan re-fits the predictor, computes the mean map with the original kernel sum (one
FFT convolution over the measurements on cell centres, direct sums over all 40,000 cells for
the others, whatever their number) and factors the new map (SuperLU, its own ordering and
grounded node, the exact ``max(A^-1 d)`` of the accuracy check): no conjugate gradients, no
shortcut. The loop (measure, follow, re-plan, stop) is the method's, written out again here
so that a change to it shows as a difference.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve
from scipy.spatial.distance import cdist

from hpfcan.methods.csi import csi_state, planning_kind, predicted_operator
from hpfcan.methods.csi_online import _follow, _heading, _replan, online_seed
from hpfcan.pipeline import method_result, plan_path
from hpfcan.planning.trajectory import point_at_arc_length
from hpfcan.radio.measurement import measure
from hpfcan.radio.prediction import ChannelPredictor, fit_predictor


def _kernel(distance, sill, range_m):
    return sill * np.exp(-distance / range_m)


def reference_mean(predictor: ChannelPredictor) -> np.ndarray:
    """The predicted mean map (ny, nx), NaN outside the region, by the original algebra."""
    site = predictor.site
    ny, nx = site.in_region.shape
    weights = predictor._weights
    iy, ix, index = predictor._measured_cells()
    image = np.zeros((ny, nx))
    np.add.at(image, (iy, ix), weights[index])
    dy, dx = np.meshgrid(np.arange(-(ny - 1), ny), np.arange(-(nx - 1), nx), indexing="ij")
    kernel = _kernel(site.resolution_m * np.hypot(dx, dy), predictor.sill_db2, predictor.range_m)
    total = fftconvolve(image, kernel, mode="same") if len(index) else image
    total += predictor.multipath_db2 * image
    off = np.setdiff1d(np.arange(len(weights)), index)
    if len(off):
        xx, yy = np.meshgrid(site.x_m, site.y_m)
        centres = np.column_stack([xx.ravel(), yy.ravel()])
        distance = cdist(centres, predictor.xy_m[off])
        total += (_kernel(distance, predictor.sill_db2, predictor.range_m) @ weights[off]).reshape(
            ny, nx
        )
    mean = site.grid_regressors[..., predictor.columns] @ predictor.theta + total
    if predictor.measurements.noise_db == 0:
        mean[iy, ix] = predictor.snr_db[index]
    mean[~site.in_region] = np.nan
    return mean


def reference_online(ctx, start_m, goal_m):
    """(MethodResult, travelled path, re-plan points) of aware_online by the reference."""
    csi = ctx.cfg.csi
    state = csi_state(ctx)
    kind = planning_kind(ctx)
    rng = np.random.default_rng(online_seed(ctx.cfg.seed, start_m, goal_m))
    measurements = state.prior
    position = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    pieces, replans = [position[None, :]], []
    travelled, next_measure = 0.0, csi.measure_every_m
    prior = predicted_operator(
        ctx, reference_mean(fit_predictor(state.site, measurements)), "reference"
    )
    first = plan_path(ctx, prior, "aware_online", position, goal).trajectory
    path = first
    while True:
        if path.status == "start_blocked":
            status = path.status
            break
        piece, finished = _follow(path.xy_m, csi.replan_every_m)
        length = float(np.sum(np.hypot(*np.diff(piece, axis=0).T)))
        arcs = np.arange(next_measure, travelled + length + 1e-12, csi.measure_every_m)
        if len(arcs):
            points = point_at_arc_length(piece, arcs - travelled)
            measurements = measurements.extended(
                points, measure(ctx.channel, points, kind, csi.noise_db, rng).snr_db
            )
            next_measure = arcs[-1] + csi.measure_every_m
        pieces.append(piece[1:])
        travelled += length
        position = piece[-1]
        if finished:
            status = path.status
            break
        if travelled >= ctx.max_length_m:
            status = "max_steps"
            break
        if np.array_equal(ctx.workspace.cell_of(position), ctx.workspace.cell_of(goal)):
            status = "reached"
            break
        replans.append(position)
        mean = reference_mean(fit_predictor(state.site, measurements))
        field = predicted_operator(ctx, mean, "reference").solve(position, goal)
        path = _replan(ctx, field, position, goal, _heading(piece))
    xy = np.vstack(pieces)
    result = method_result(
        ctx,
        "aware_online",
        "aware_online",
        "reference",
        status,
        xy,
        first.rho_start,
        first.start_angle_deg,
    )
    return result, xy, np.array(replans).reshape(-1, 2)
