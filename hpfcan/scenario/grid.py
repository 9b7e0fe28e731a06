"""Interpolation on the cell-centred grid (private helper shared by channel and trajectory)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bilinear", "cell_index"]


@njit(cache=True)
def _bilinear_2d(field, resolution_m, points):
    """:func:`bilinear` for a 2-D field at points (K, 2): the same operations in the same order."""
    ny, nx = field.shape
    out = np.empty(points.shape[0])
    for k in range(points.shape[0]):
        fx = min(max(points[k, 0] / resolution_m - 0.5, 0.0), nx - 1.0)
        fy = min(max(points[k, 1] / resolution_m - 0.5, 0.0), ny - 1.0)
        ix = min(int(fx), max(nx - 2, 0))
        iy = min(int(fy), max(ny - 2, 0))
        tx = fx - ix
        ty = fy - iy
        ix1 = min(ix + 1, nx - 1)
        iy1 = min(iy + 1, ny - 1)
        out[k] = (
            field[iy, ix] * (1 - tx) * (1 - ty)
            + field[iy, ix1] * tx * (1 - ty)
            + field[iy1, ix] * (1 - tx) * ty
            + field[iy1, ix1] * tx * ty
        )
    return out


def bilinear(field: np.ndarray, resolution_m: float, xy_m: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a cell-centred `field` (ny, nx, ...) at points `xy_m` (..., 2).

    Values at cell centres ``((ix + 0.5) h, (iy + 0.5) h)`` are reproduced exactly; points
    closer to the border than half a cell take the value of the nearest centre line.
    """
    xy = np.asarray(xy_m, dtype=float)
    if field.ndim == 2 and xy.ndim == 2 and field.dtype == np.float64:
        return _bilinear_2d(field, float(resolution_m), np.ascontiguousarray(xy))
    ny, nx = field.shape[:2]
    fx = np.clip(xy[..., 0] / resolution_m - 0.5, 0.0, nx - 1.0)
    fy = np.clip(xy[..., 1] / resolution_m - 0.5, 0.0, ny - 1.0)
    ix = np.minimum(fx.astype(int), max(nx - 2, 0))
    iy = np.minimum(fy.astype(int), max(ny - 2, 0))
    tx = fx - ix
    ty = fy - iy
    ix1 = np.minimum(ix + 1, nx - 1)
    iy1 = np.minimum(iy + 1, ny - 1)
    extra = (slice(None),) + (None,) * (field.ndim - 2)
    tx = tx[extra] if field.ndim > 2 else tx
    ty = ty[extra] if field.ndim > 2 else ty
    return (
        field[iy, ix] * (1 - tx) * (1 - ty)
        + field[iy, ix1] * tx * (1 - ty)
        + field[iy1, ix] * (1 - tx) * ty
        + field[iy1, ix1] * tx * ty
    )


def cell_index(xy_m, resolution_m: float, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Indices (iy, ix) of the cells holding points (..., 2), clipped to the grid (ny, nx).

    ``floor(x / h)``, as the compiled kernels do (``x // h`` differs at cell borders: 1.0 // 0.1
    is 9 in floating point, while floor(1.0 / 0.1) is 10).
    """
    xy = np.asarray(xy_m, dtype=float)
    ny, nx = shape
    ix = np.clip(np.floor(xy[..., 0] / resolution_m).astype(int), 0, nx - 1)
    iy = np.clip(np.floor(xy[..., 1] / resolution_m).astype(int), 0, ny - 1)
    return iy, ix
