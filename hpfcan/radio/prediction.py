"""Channel prediction from sparse measurements (Malmirchegini and Mostofi, IEEE TWC 2012).

What the predictor may know (:class:`SiteKnowledge`): the BS position, the room (its grid and
the planning region) and, with ``csi.trend: walls`` (the default), the *shapes* of the
obstacles, hence the number of obstacles the straight BS ray to any point crosses (with
``distance``: not even those). What it may not know: the channel model, its parameters,
the obstacles' ``loss_db`` (stripped from the shapes it is given) and the true map. It reads the
channel only through a :class:`Measurements` object, SNR samples at points (taken by
:func:`hpfcan.radio.measurement.measure`, the one place that reads the true map for it); this
module never imports :mod:`hpfcan.radio.channel`.

Model of the SNR [dB] at a point q (path loss + shadowing + multipath, the paper's eq. 1):

    Z(q) = h(q)^T theta + nu(q) + omega(q),       y_i = Z(x_i) + epsilon_i

- path loss: ``h(q) = [1, -10 log10 max(d, 1 m), walls(q)]``, d the BS distance, walls(q) the
  obstacles the BS ray crosses, so ``theta = [K_dB, n_PL, -L_wall]`` (a column that is constant
  over the measurements is dropped: its effect cannot be estimated);
- shadowing nu: zero-mean Gaussian, ``E[nu(q) nu(q')] = xi^2 exp(-|q - q'| / beta)``;
- multipath omega: spatially white, variance ``sigma_mp^2`` (the nugget);
- measurement noise epsilon: white, the known variance ``noise_db^2``.

Fitting. theta by ordinary least squares; then ``(nugget, xi^2, beta)`` by weighted least
squares of the exponential variogram ``g(r) = nugget + xi^2 (1 - exp(-r / beta))`` against
the empirical semivariogram of the residuals (:data:`VARIOGRAM_BINS` distance bins up to half
the largest pair distance, weights = pairs per bin; beta on a log grid, ``(nugget, xi^2) >= 0``
by NNLS for each beta; the paper fits the correlation function the same way), and
``sigma_mp^2 = max(nugget - noise_db^2, 0)``.

Prediction (universal kriging: the GLS trend plus simple kriging of the residual, the best
linear unbiased predictor of Z):

    mean(q) = h_q^T theta_g + k_q^T C^-1 (y - H theta_g),   theta_g = (H^T C^-1 H)^-1 H^T C^-1 y
    var(q)  = xi^2 + sigma_mp^2 - k_q^T C^-1 k_q + u^T (H^T C^-1 H)^-1 u,  u = h_q - H^T C^-1 k_q

with ``C = xi^2 R + (sigma_mp^2 + noise_db^2) I`` and ``k_q = xi^2 exp(-|q - x_i| / beta) +
sigma_mp^2 [q = x_i]``. At a noise-free measurement point mean = y_i and var = 0: the algebra
gives it up to round-off, and the grid values there are set to it exactly. Measurements at the
same point (closer than 1 nm) are kept once (the first). On the grid the sum ``k_q^T w`` over
many measurements at cell centres is one FFT convolution (over few, and over points off the
cell centres, a direct sum); the variance costs ``N^2`` flops a cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as sla
from scipy.spatial.distance import cdist, pdist

from hpfcan.scenario.config import ScenarioConfig
from hpfcan.scenario.geometry import crossed_by_rays
from hpfcan.scenario.raster import RasterObstacles
from hpfcan.scenario.workspace import Workspace

__all__ = [
    "ChannelPrediction",
    "ChannelPredictor",
    "Measurements",
    "SiteKnowledge",
    "VARIOGRAM_BINS",
    "fit_predictor",
]

#: Distance bins of the empirical semivariogram.
VARIOGRAM_BINS = 20
#: Candidate correlation distances beta of the variogram fit, per decade.
_BETA_PER_DECADE = 24
#: Distances below this are clipped in the path-loss regressor [m].
_MIN_DISTANCE_M = 1.0
#: Points closer than this are the same point [m].
_SAME_POINT_M = 1e-9
#: Measurements on cell centres up to which a direct kernel sum beats the FFT convolution
#: on the grid (measured on the default 200 x 200 grid: ~0.25 ms a point against ~13 ms).
_FFT_MIN_POINTS = 40
#: Cells per block of the variance computation.
_BLOCK = 2048
_REGRESSORS = ("intercept_db", "minus_10log10_d", "walls")


@dataclass(frozen=True, eq=False)
class Measurements:
    """SNR samples [dB] at points [m] with a known noise std [dB]: all the predictor sees."""

    xy_m: np.ndarray
    snr_db: np.ndarray
    noise_db: float

    def __post_init__(self):
        xy = np.array(self.xy_m, dtype=float).reshape(-1, 2)
        snr = np.array(self.snr_db, dtype=float).reshape(-1)
        if len(xy) != len(snr):
            raise ValueError(f"{len(xy)} measurement points but {len(snr)} SNR values")
        if not (np.all(np.isfinite(xy)) and np.all(np.isfinite(snr))):
            raise ValueError("measurements must be finite")
        if not self.noise_db >= 0:
            raise ValueError(f"noise_db must be >= 0, got {self.noise_db}")
        xy.flags.writeable = False
        snr.flags.writeable = False
        object.__setattr__(self, "xy_m", xy)
        object.__setattr__(self, "snr_db", snr)
        object.__setattr__(self, "noise_db", float(self.noise_db))

    def __len__(self) -> int:
        return len(self.snr_db)

    def extended(self, xy_m: np.ndarray, snr_db: np.ndarray) -> Measurements:
        """These measurements plus more of the same noise."""
        return Measurements(
            np.vstack([self.xy_m, np.reshape(xy_m, (-1, 2))]),
            np.concatenate([self.snr_db, np.ravel(snr_db)]),
            self.noise_db,
        )


@dataclass(frozen=True, eq=False)
class SiteKnowledge:
    """What the predictor may know about the site (see the module docstring)."""

    bs_m: tuple[float, float]
    obstacles: tuple
    x_m: np.ndarray
    y_m: np.ndarray
    resolution_m: float
    in_region: np.ndarray
    raster: RasterObstacles | None = None

    @classmethod
    def of(
        cls, cfg: ScenarioConfig, ws: Workspace, in_region: np.ndarray, trend: str = "walls"
    ) -> SiteKnowledge:
        """The BS position, the grid, the region and, with `trend` ``walls``, the obstacle
        shapes (losses set to 0) and the map's occupied cells (losses set to 0); with
        ``distance`` no obstacles (the walls column is then 0 everywhere and dropped)."""
        shapes = (
            tuple(o.model_copy(update={"loss_db": 0.0}) for o in cfg.workspace.obstacles)
            if trend == "walls"
            else ()
        )
        raster = ws.raster if trend == "walls" else None
        if raster is not None:
            raster = replace(raster, loss_db=np.zeros_like(raster.loss_db))
        return cls(
            tuple(cfg.base_station.position_m),
            shapes,
            ws.x_m,
            ws.y_m,
            ws.resolution_m,
            np.asarray(in_region, dtype=bool),
            raster,
        )

    def regressors(self, xy_m: np.ndarray) -> np.ndarray:
        """``[1, -10 log10 max(d, 1 m), walls]`` (..., 3) at points (..., 2) [m]."""
        xy = np.asarray(xy_m, dtype=float)
        x, y = xy[..., 0], xy[..., 1]
        distance = np.maximum(np.hypot(x - self.bs_m[0], y - self.bs_m[1]), _MIN_DISTANCE_M)
        walls = np.zeros(np.shape(x))
        for shape in self.obstacles:
            walls += crossed_by_rays(shape, self.bs_m, x, y)
        if self.raster is not None:
            walls += self.raster.wall_crossings(self.bs_m, x, y)[0]
        return np.stack([np.ones(np.shape(x)), -10 * np.log10(distance), walls], axis=-1)

    @cached_property
    def region_centres_m(self) -> np.ndarray:
        """Centres (K, 2) [m] of the region's cells, in row-major order."""
        xx, yy = np.meshgrid(self.x_m, self.y_m)
        return np.column_stack([xx[self.in_region], yy[self.in_region]])

    @cached_property
    def grid_regressors(self) -> np.ndarray:
        """:meth:`regressors` at every cell centre (ny, nx, 3)."""
        xx, yy = np.meshgrid(self.x_m, self.y_m)
        return self.regressors(np.stack([xx, yy], axis=-1))


@dataclass(frozen=True, eq=False)
class ChannelPrediction:
    """Predicted SNR mean and std [dB] on the grid (NaN outside the region) and its inputs."""

    x_m: np.ndarray
    y_m: np.ndarray
    mean_snr_db: np.ndarray
    std_snr_db: np.ndarray
    measurements: Measurements
    parameters: dict[str, float] = field(default_factory=dict)

    def lower_bound_db(self, caution: float) -> np.ndarray:
        """``mean - caution x std`` [dB] (ny, nx)."""
        return self.mean_snr_db - caution * self.std_snr_db

    def save(self, path) -> None:
        """``prediction.npz``: ``x_m, y_m, mean_snr_db, std_snr_db, measured_xy_m,
        measured_snr_db`` and ``noise_db`` plus every fitted parameter as scalars."""
        np.savez_compressed(
            path,
            x_m=self.x_m,
            y_m=self.y_m,
            mean_snr_db=self.mean_snr_db,
            std_snr_db=self.std_snr_db,
            measured_xy_m=self.measurements.xy_m,
            measured_snr_db=self.measurements.snr_db,
            noise_db=self.measurements.noise_db,
            **{name: np.float64(value) for name, value in self.parameters.items()},
        )


def _exp_kernel(distance: np.ndarray, sill: float, range_m: float) -> np.ndarray:
    return sill * np.exp(-distance / range_m)


def _distinct(measurements: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """The measurements with repeated points (closer than 1 nm) kept once, the first."""
    xy, snr = measurements.xy_m, measurements.snr_db
    _, first = np.unique(np.rint(xy / _SAME_POINT_M), axis=0, return_index=True)
    keep = np.sort(first)
    return xy[keep], snr[keep]


def _fit_variogram(xy: np.ndarray, residual: np.ndarray) -> tuple[float, float, float]:
    """(nugget, sill xi^2, beta) of the exponential variogram fitted to the residuals."""
    from scipy.optimize import nnls  # here, not at the top: scipy.optimize is slow to import

    distance = pdist(xy)
    half_sq = 0.5 * pdist(residual[:, None], "sqeuclidean")
    r_max = 0.5 * distance.max()
    edges = np.linspace(0.0, r_max, VARIOGRAM_BINS + 1)
    which = np.digitize(distance, edges[1:-1])
    inside = distance <= r_max
    counts = np.bincount(which[inside], minlength=VARIOGRAM_BINS).astype(float)
    sums = np.bincount(which[inside], weights=half_sq[inside], minlength=VARIOGRAM_BINS)
    mean_r = np.bincount(which[inside], weights=distance[inside], minlength=VARIOGRAM_BINS)
    used = counts > 0
    r = mean_r[used] / counts[used]
    gamma = sums[used] / counts[used]
    weight = np.sqrt(counts[used])
    r_min = max(distance.min(), 1e-3)
    decades = math.log10(4 * r_max / r_min)
    count = 1 + round(decades * _BETA_PER_DECADE)
    betas = np.logspace(math.log10(r_min), math.log10(4 * r_max), count)
    best = (math.inf, 0.0, float(np.var(residual)), float(betas[-1]))
    for beta in betas:
        design = np.column_stack([np.ones_like(r), 1 - np.exp(-r / beta)]) * weight[:, None]
        coef, norm = nnls(design, gamma * weight)
        if norm < best[0]:
            best = (norm, float(coef[0]), float(coef[1]), float(beta))
    return best[1], best[2], best[3]


@dataclass(frozen=True, eq=False)
class ChannelPredictor:
    """A fitted predictor: the trend, the variogram and the factored kriging system."""

    site: SiteKnowledge
    measurements: Measurements
    xy_m: np.ndarray
    snr_db: np.ndarray
    columns: np.ndarray
    theta: np.ndarray
    sill_db2: float
    range_m: float
    multipath_db2: float
    _chol: tuple = field(repr=False)
    _weights: np.ndarray = field(repr=False)
    _trend_chol: tuple = field(repr=False)
    _cinv_h: np.ndarray = field(repr=False)

    @property
    def parameters(self) -> dict[str, float]:
        """Fitted values: trend coefficients (0 when dropped), xi [dB], beta [m], sigma_mp [dB]."""
        theta = dict.fromkeys(_REGRESSORS, 0.0)
        for name, value in zip(np.array(_REGRESSORS)[self.columns], self.theta, strict=True):
            theta[name] = float(value)
        return {
            "path_loss_exponent": theta["minus_10log10_d"],
            "intercept_db": theta["intercept_db"],
            "wall_gain_db": theta["walls"],
            "shadowing_std_db": math.sqrt(self.sill_db2),
            "correlation_distance_m": self.range_m,
            "multipath_std_db": math.sqrt(self.multipath_db2),
            "measurements_used": float(len(self.snr_db)),
        }

    def _cross(self, points: np.ndarray) -> np.ndarray:
        distance = cdist(points, self.xy_m)
        k = _exp_kernel(distance, self.sill_db2, self.range_m)
        return k + self.multipath_db2 * (distance < _SAME_POINT_M)

    def predict_at(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std [dB] of Z at points (K, 2) [m] (the kriging algebra, no snapping)."""
        points = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        h = self.site.regressors(points)[:, self.columns]
        k = self._cross(points)
        mean = h @ self.theta + k @ self._weights
        return mean, np.sqrt(self._variance(h, k))

    def _variance(self, h: np.ndarray, k: np.ndarray) -> np.ndarray:
        v = sla.solve_triangular(self._chol[0], k.T, lower=True, check_finite=False)
        u = h - k @ self._cinv_h
        trend = np.sum(u * sla.cho_solve(self._trend_chol, u.T, check_finite=False).T, axis=1)
        var = self.sill_db2 + self.multipath_db2 - np.sum(v * v, axis=0) + trend
        return np.maximum(var, 0.0)

    def predict_grid(self, with_std: bool = True) -> ChannelPrediction:
        """Mean (and std) on every cell of the region; NaN elsewhere."""
        site = self.site
        h_grid = site.grid_regressors[..., self.columns]
        mean = h_grid @ self.theta + self._kernel_sum_on_grid(self._weights)
        measured = self._measured_cells()
        std = np.full(site.in_region.shape, np.nan)
        if with_std:
            cells = np.flatnonzero(site.in_region.ravel())
            xx, yy = np.meshgrid(site.x_m, site.y_m)
            centres = np.column_stack([xx.ravel(), yy.ravel()])
            h_flat = h_grid.reshape(-1, len(self.columns))
            flat = std.reshape(-1)
            for start in range(0, len(cells), _BLOCK):
                block = cells[start : start + _BLOCK]
                flat[block] = np.sqrt(self._variance(h_flat[block], self._cross(centres[block])))
        if self.measurements.noise_db == 0:
            iy, ix, index = measured
            mean[iy, ix] = self.snr_db[index]
            std[iy, ix] = 0.0 if with_std else np.nan
        outside = ~site.in_region
        mean[outside] = np.nan
        std[outside] = np.nan
        return ChannelPrediction(site.x_m, site.y_m, mean, std, self.measurements, self.parameters)

    def _measured_cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iy, ix, measurement index) of the measurements that sit on a cell centre."""
        h = self.site.resolution_m
        fx = self.xy_m[:, 0] / h - 0.5
        fy = self.xy_m[:, 1] / h - 0.5
        ix, iy = np.rint(fx).astype(int), np.rint(fy).astype(int)
        ny, nx = self.site.in_region.shape
        on = (
            (np.abs(self.site.x_m[np.clip(ix, 0, nx - 1)] - self.xy_m[:, 0]) < _SAME_POINT_M)
            & (np.abs(self.site.y_m[np.clip(iy, 0, ny - 1)] - self.xy_m[:, 1]) < _SAME_POINT_M)
            & (ix >= 0)
            & (ix < nx)
            & (iy >= 0)
            & (iy < ny)
        )
        index = np.flatnonzero(on)
        return iy[index], ix[index], index

    def _kernel_sum_on_grid(self, weights: np.ndarray) -> np.ndarray:
        """``sum_i k(q, x_i) w_i`` at every cell centre q of the region (ny, nx; outside it
        only the convolution's part, which the caller discards).

        More than :data:`_FFT_MIN_POINTS` measurements on cell centres: one FFT convolution of
        their weights with the kernel image (plus the nugget at their own cell); the others,
        and all of them when they are fewer (a direct sum is then cheaper than the three
        transforms): direct sums over the region's cells.
        """
        site = self.site
        ny, nx = site.in_region.shape
        iy, ix, index = self._measured_cells()
        image = np.zeros((ny, nx))
        np.add.at(image, (iy, ix), weights[index])
        if len(index) > _FFT_MIN_POINTS:
            from scipy.signal import fftconvolve  # here, not at the top: slow to import

            total = fftconvolve(image, self._kernel_image(), mode="same")
            direct = np.setdiff1d(np.arange(len(weights)), index)
        else:
            total = np.zeros((ny, nx))
            direct = np.arange(len(weights))
        total += self.multipath_db2 * image
        if len(direct):
            distance = cdist(site.region_centres_m, self.xy_m[direct])
            kernel = _exp_kernel(distance, self.sill_db2, self.range_m)
            total[site.in_region] += kernel @ weights[direct]
        return total

    def _kernel_image(self) -> np.ndarray:
        """The kernel at every cell offset (2 ny - 1, 2 nx - 1), for the convolution."""
        site = self.site
        ny, nx = site.in_region.shape
        dy, dx = np.meshgrid(np.arange(-(ny - 1), ny), np.arange(-(nx - 1), nx), indexing="ij")
        return _exp_kernel(site.resolution_m * np.hypot(dx, dy), self.sill_db2, self.range_m)


def fit_predictor(site: SiteKnowledge, measurements: Measurements) -> ChannelPredictor:
    """Fit the trend and the variogram to `measurements` and factor the kriging system."""
    if not isinstance(site, SiteKnowledge):
        raise TypeError(f"site must be a SiteKnowledge, got {type(site).__name__}")
    if not isinstance(measurements, Measurements):
        raise TypeError(
            f"the predictor reads the channel only through Measurements, "
            f"got {type(measurements).__name__}"
        )
    xy, y = _distinct(measurements)
    if len(y) < len(_REGRESSORS) + 2:
        raise ValueError(f"at least {len(_REGRESSORS) + 2} distinct measurement points needed")
    h_all = site.regressors(xy)
    columns = np.array([0, 1, 2])
    columns = columns[[True, np.ptp(h_all[:, 1]) > 0, np.ptp(h_all[:, 2]) > 0]]
    h = h_all[:, columns]
    theta_ols, *_ = np.linalg.lstsq(h, y, rcond=None)
    nugget, sill, range_m = _fit_variogram(xy, y - h @ theta_ols)
    noise2 = measurements.noise_db**2
    sill = max(sill, 1e-6)
    multipath = max(nugget - noise2, 0.0)
    distance = cdist(xy, xy)
    c = _exp_kernel(distance, sill, range_m)
    c[np.diag_indices_from(c)] += multipath + noise2 + 1e-10 * sill
    chol = sla.cho_factor(c, lower=True, check_finite=False)
    cinv_h = sla.cho_solve(chol, h, check_finite=False)
    trend_chol = sla.cho_factor(h.T @ cinv_h, lower=True, check_finite=False)
    theta = sla.cho_solve(trend_chol, cinv_h.T @ y, check_finite=False)
    weights = sla.cho_solve(chol, y - h @ theta, check_finite=False)
    return ChannelPredictor(
        site,
        measurements,
        xy,
        y,
        columns,
        theta,
        sill,
        range_m,
        multipath,
        chol,
        weights,
        trend_chol,
        cinv_h,
    )
