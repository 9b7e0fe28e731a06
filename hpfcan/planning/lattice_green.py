"""The lattice Green's function of the 5-point Laplacian (free space, unit cells).

The 5-point operator ``(Delta_h G)(m, n) = G(m+1, n) + G(m-1, n) + G(m, n+1) + G(m, n-1)
- 4 G(m, n) = -delta(m, n)`` has the potential kernel

    a(m, n) = G(0, 0) - G(m, n)
            = 1/(4 pi^2) iint (1 - cos(m xi + n eta)) / (4 - 2 cos xi - 2 cos eta) d xi d eta

over [-pi, pi]^2. The eta integral is closed form (``int cos(n eta)/(c - 2 cos eta) d eta =
2 pi t^|n| / sqrt(c^2 - 4)``, ``t = (c - sqrt(c^2 - 4))/2``, ``c = 4 - 2 cos xi``), leaving

    a(m, n) = (1/pi) int_0^pi (1 - cos(m xi) t^|n|) / sqrt(c^2 - 4) d xi,

whose integrand is analytic on [0, pi] (``sqrt(c^2 - 4) = 2 sin(xi/2) sqrt(6 - 2 cos xi)``), so
Gauss-Legendre quadrature converges exponentially. Exact values: a(1, 0) = 1/4, a(1, 1) =
1/pi, a(2, 0) = 1 - 2/pi. Far away ``a = (ln r + gamma_E + 1.5 ln 2)/(2 pi) - cos(4 theta)/(24
pi r^2) + O(r^-4)`` (Martinsson and Rodin, Proc. R. Soc. A 458, 2002): the cos(4 theta) term is
the lattice anisotropy a continuum point source does not have.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["potential_kernel"]


@lru_cache(maxsize=8)
def _kernel(size: int) -> np.ndarray:
    m = np.arange(size + 1)
    nodes, weights = np.polynomial.legendre.leggauss(max(256, 6 * size))
    xi = 0.5 * np.pi * (nodes + 1)
    weights = 0.5 * np.pi * weights
    c = 4 - 2 * np.cos(xi)
    root = 2 * np.sin(xi / 2) * np.sqrt(6 - 2 * np.cos(xi))
    t = (c - root) / 2
    cos_m = np.cos(m[:, None] * xi[None, :])
    t_n = t[None, :] ** m[:, None]
    table = np.empty((size + 1, size + 1))
    for row in range(size + 1):  # a[row, :] = a(m = row, n = 0..size)
        table[row] = ((1 - cos_m[row][None, :] * t_n) / root) @ weights / np.pi
    table.setflags(write=False)
    return table


def potential_kernel(size: int) -> np.ndarray:
    """a(|m|, |n|) for 0 <= |m|, |n| <= size (a read-only table, index [m, n]).

    Tables are computed in sizes of powers of two (at least 64) and kept.
    """
    return _kernel(max(64, 1 << int(np.ceil(np.log2(max(size, 1))))))
