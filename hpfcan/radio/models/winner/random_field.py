"""Stationary Gaussian random fields with the Euclidean exponential correlation exp(-|dp| / lambda).

WINNER II correlates each large-scale parameter in space with the auto-correlation
``rho(dp) = exp(-|dp| / lambda)``, lambda being the decorrelation distance where it falls to
1/e (D1.1.2; `docs/channel-models.md`). The WINNER MATLAB code approximates this
with a separable FIR filter that gives Manhattan-distance correlation and, normalised by
``sum(h)``, shrinks the field's std to ``tanh(1 / (2 lambda))``. Here the field is drawn
exactly instead:

1. **Lattice.** Values on a square lattice of spacing ``Delta = lambda / POINTS_PER_DECORRELATION``
   covering the region plus one node on every side are drawn with the exact joint law by
   *circulant embedding* (Dietrich & Newsam 1997; Wood & Chan 1994): the covariance is
   wrapped on a torus of ``m1 x m2`` nodes whose DFT gives its eigenvalues; the torus is
   enlarged by 25 % steps until no eigenvalue is negative (the exponential covariance in 2-D
   needs a torus of about 10 lambda). Then ``Re FFT2(sqrt(eig / (m1 m2)) (e1 + j e2))`` with
   i.i.d. N(0, 1) e1, e2 has exactly the lattice covariance.
2. **Any point.** Between nodes the field is the bilinear interpolation of the four nodes
   around the point divided by its own std ``sqrt(w^T C w)``, so every point has unit
   variance exactly and the correlation between nodes is exact; between nodes it departs
   from exp(-d/lambda) only at separations below Delta.

The field is a function of position, independent of the grid it is later sampled on: the
same seed gives the same value at a point for any grid resolution or evaluation order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hpfcan.errors import SolverError

__all__ = ["LatticeField", "draw_exponential_field", "POINTS_PER_DECORRELATION"]

#: Lattice nodes per decorrelation distance. At 8 the edge correlation is exp(-1/8) = 0.88,
#: so the interpolation changes the correlation only at separations below lambda/8.
POINTS_PER_DECORRELATION = 8

#: Relative size (to the largest) of a negative embedding eigenvalue still treated as zero:
#: rounding noise of the FFT of an O(1) covariance.
_EIGENVALUE_TOL = 1e-10
#: The torus grows by this factor until the embedding is non-negative definite.
_TORUS_GROWTH = 1.25
#: Give up (a bug, not a user error) if the torus exceeds this many decorrelation lengths.
_MAX_TORUS_DECORRELATIONS = 64


@dataclass(frozen=True, eq=False)
class LatticeField:
    """A unit-variance field with correlation exp(-d / decorrelation_m), known on a lattice.

    Attributes
    ----------
    origin_m : (float, float)
        Position (x, y) [m] of node ``values[0, 0]``.
    spacing_m : float
        Lattice spacing Delta [m].
    decorrelation_m : float
        lambda [m].
    values : (ny_l, nx_l) ndarray
        Field at the nodes, indexed ``[iy, ix]``.
    """

    origin_m: tuple[float, float]
    spacing_m: float
    decorrelation_m: float
    values: np.ndarray

    def at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Field at the points (x_m, y_m) (any equal shapes): normalised bilinear interpolation."""
        ny, nx = self.values.shape
        fx = np.clip((np.asarray(x_m, dtype=float) - self.origin_m[0]) / self.spacing_m, 0, nx - 1)
        fy = np.clip((np.asarray(y_m, dtype=float) - self.origin_m[1]) / self.spacing_m, 0, ny - 1)
        ix = np.minimum(fx.astype(int), nx - 2)
        iy = np.minimum(fy.astype(int), ny - 2)
        tx, ty = fx - ix, fy - iy
        w = (
            (1 - tx) * (1 - ty),  # node (iy, ix)
            tx * (1 - ty),  # (iy, ix + 1)
            (1 - tx) * ty,  # (iy + 1, ix)
            tx * ty,  # (iy + 1, ix + 1)
        )
        v = self.values
        mixed = (
            w[0] * v[iy, ix]
            + w[1] * v[iy, ix + 1]
            + w[2] * v[iy + 1, ix]
            + w[3] * v[iy + 1, ix + 1]
        )
        edge = np.exp(-self.spacing_m / self.decorrelation_m)
        diagonal = np.exp(-np.sqrt(2.0) * self.spacing_m / self.decorrelation_m)
        variance = (
            w[0] ** 2
            + w[1] ** 2
            + w[2] ** 2
            + w[3] ** 2
            + 2 * edge * (w[0] * w[1] + w[0] * w[2] + w[1] * w[3] + w[2] * w[3])
            + 2 * diagonal * (w[0] * w[3] + w[1] * w[2])
        )
        return mixed / np.sqrt(variance)


@lru_cache(maxsize=32)
def _embedding_eigenvalues(m1: int, m2: int, lag_cells: float) -> np.ndarray:
    """DFT of exp(-r / lag_cells) wrapped on an m1 x m2 torus (r in lattice cells); read-only."""
    i = np.arange(m1)
    j = np.arange(m2)
    ri = np.minimum(i, m1 - i)[:, None]
    rj = np.minimum(j, m2 - j)[None, :]
    eigenvalues = np.fft.fft2(np.exp(-np.hypot(ri, rj) / lag_cells)).real
    eigenvalues.flags.writeable = False
    return eigenvalues


def draw_exponential_field(
    bounds_m: tuple[float, float, float, float],
    decorrelation_m: float,
    rng: np.random.Generator,
    points_per_decorrelation: int = POINTS_PER_DECORRELATION,
) -> LatticeField:
    """Draw a unit-variance Gaussian field with correlation exp(-d/lambda) over a rectangle.

    Parameters
    ----------
    bounds_m : (x0, y0, x1, y1)
        Rectangle [m] the field must cover; the lattice adds one node beyond every side.
    decorrelation_m : float
        lambda [m].
    rng : numpy.random.Generator
        Source of the randomness (one call to ``standard_normal`` of the torus size, twice).
    points_per_decorrelation : int
        Lattice nodes per lambda.

    Returns
    -------
    LatticeField
    """
    x0, y0, x1, y1 = bounds_m
    spacing = decorrelation_m / points_per_decorrelation
    nx = int(np.ceil((x1 - x0) / spacing)) + 3
    ny = int(np.ceil((y1 - y0) / spacing)) + 3
    origin = (x0 - spacing, y0 - spacing)
    m1, m2 = max(2 * (ny - 1), 2), max(2 * (nx - 1), 2)
    limit = _MAX_TORUS_DECORRELATIONS * points_per_decorrelation + 2 * max(nx, ny)
    while True:
        eigenvalues = _embedding_eigenvalues(m1, m2, points_per_decorrelation)
        if eigenvalues.min() >= -_EIGENVALUE_TOL * eigenvalues.max():
            break
        m1, m2 = int(np.ceil(m1 * _TORUS_GROWTH)), int(np.ceil(m2 * _TORUS_GROWTH))
        if max(m1, m2) > limit:
            raise SolverError(
                f"circulant embedding of a {nx} x {ny} lattice found no non-negative torus "
                f"below {limit} nodes; this is a bug, please report it"
            )
    scale = np.sqrt(np.maximum(eigenvalues, 0.0) / (m1 * m2))
    noise = rng.standard_normal((m1, m2)) + 1j * rng.standard_normal((m1, m2))
    values = np.fft.fft2(scale * noise).real[:ny, :nx]
    return LatticeField(origin, spacing, float(decorrelation_m), values)
