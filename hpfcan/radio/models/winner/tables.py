"""WINNER II scenario A1 (indoor office) parameter tables, LOS and NLOS.

Numbers from IST-WINNER II D1.1.2 V1.2 Table 4-5 (large-scale parameters, cluster numbers,
cross-correlations, decorrelation distances), Table 4-1 (ray offsets) and Table 4-2 (the
angle-scaling constant C), listed in `docs/channel-models.md` (the MathWorks WINNER II port,
QuaDRiGa and a Python transcription of the tables agree on every value used here).

Conventions: DS, ASD and ASA are log-normal, ``log10(DS / 1 s) ~ N(mu, sigma^2)`` and likewise
for ``log10(AS / 1 deg)``; SF and K are Gaussian in dB. The large-scale parameters are kept in
the order of the WINNER code, ``[DS, ASD, ASA, SF, K]`` (:data:`LSP_NAMES`), and the published
cross-correlation matrix is used as is (both 5 x 5 matrices are positive definite).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

__all__ = [
    "LSP_NAMES",
    "A1Table",
    "A1_LOS_TABLE",
    "A1_NLOS_TABLE",
    "A1_TABLES",
    "RAY_OFFSETS_DEG",
    "ANGLE_SCALING_C",
    "los_probability",
]

#: Order of the large-scale parameters in every vector and matrix below.
LSP_NAMES = ("ds", "asd", "asa", "sf", "k")

#: Table 4-1: the 20 ray offset angles of a cluster with unit rms angle spread [deg]. Rays
#: 2i-1 and 2i take +/- the i-th tabulated value; their rms is 1.0000 deg.
RAY_OFFSETS_DEG = np.repeat(
    [0.0447, 0.1413, 0.2492, 0.3715, 0.5129, 0.6797, 0.8844, 1.1481, 1.5195, 2.1551], 2
) * np.tile([1.0, -1.0], 10)

#: Table 4-2: scaling constant C of the angle spread for N clusters.
ANGLE_SCALING_C = {
    4: 0.779,
    5: 0.860,
    8: 1.018,
    10: 1.090,
    11: 1.123,
    12: 1.146,
    14: 1.190,
    15: 1.211,
    16: 1.226,
    20: 1.289,
}


def _cross_correlation(a, b, c, d, e, f, g, h, k, l) -> np.ndarray:  # noqa: E741
    """The 5 x 5 matrix of the WINNER code (`LScorrelation.m`) in the order [DS, ASD, ASA, SF, K].

    a = ASD-DS, b = ASA-DS, c = ASA-SF, d = ASD-SF, e = DS-SF, f = ASD-ASA, g = ASD-K,
    h = ASA-K, k = DS-K, l = SF-K.
    """
    return np.array(
        [
            [1.0, a, b, e, k],
            [a, 1.0, f, d, g],
            [b, f, 1.0, c, h],
            [e, d, c, 1.0, l],
            [k, g, h, l, 1.0],
        ]
    )


@dataclass(frozen=True, eq=False)
class A1Table:
    """One column of Table 4-5 (A1 LOS or A1 NLOS).

    Attributes
    ----------
    condition : str
        ``"los"`` or ``"nlos"``.
    lsp_mu, lsp_sigma : (5,) ndarray
        Mean and std of ``[log10 DS/s, log10 ASD/deg, log10 ASA/deg, SF dB, K dB]``; SF has
        mean 0. In NLOS the K entries are unused (no LOS ray).
    decorrelation_m : (5,) ndarray
        Distance [m] at which the auto-correlation of each parameter falls to 1/e (NaN: n/a).
    correlation : (5, 5) ndarray
        Cross-correlation matrix A of the normalised parameters.
    delay_scaling : float
        r_tau.
    clusters, rays : int
        N and M (rays per cluster).
    cluster_asd_deg, cluster_asa_deg : float
        c_ASD and c_ASA: rms angle spread of the rays inside a cluster [deg].
    cluster_shadowing_db : float
        zeta: std of the per-cluster shadowing [dB].
    """

    condition: str
    lsp_mu: np.ndarray
    lsp_sigma: np.ndarray
    decorrelation_m: np.ndarray
    correlation: np.ndarray
    delay_scaling: float
    clusters: int
    rays: int
    cluster_asd_deg: float
    cluster_asa_deg: float
    cluster_shadowing_db: float

    @property
    def is_los(self) -> bool:
        """True for the LOS table (it has a K-factor and a LOS ray)."""
        return self.condition == "los"

    @property
    def layers(self) -> tuple[int, ...]:
        """Indices of the parameters that exist in this condition (K only in LOS)."""
        return (0, 1, 2, 3, 4) if self.is_los else (0, 1, 2, 3)

    @property
    def angle_scaling(self) -> float:
        """C of Table 4-2 for this number of clusters."""
        return ANGLE_SCALING_C[self.clusters]

    @cached_property
    def correlation_sqrt(self) -> np.ndarray:
        """Symmetric square root A^(1/2) (sqrtm, as in the WINNER code): xi~ = A^(1/2) xi."""
        root = scipy.linalg.sqrtm(self.correlation)
        return np.real(root)


A1_LOS_TABLE = A1Table(
    condition="los",
    lsp_mu=np.array([-7.42, 1.64, 1.65, 0.0, 7.0]),
    lsp_sigma=np.array([0.27, 0.31, 0.26, 3.0, 6.0]),
    decorrelation_m=np.array([7.0, 6.0, 2.0, 6.0, 6.0]),
    correlation=_cross_correlation(
        a=0.7, b=0.8, c=-0.5, d=-0.5, e=-0.6, f=0.6, g=-0.6, h=-0.6, k=-0.6, l=0.4
    ),
    delay_scaling=3.0,
    clusters=12,
    rays=20,
    cluster_asd_deg=5.0,
    cluster_asa_deg=5.0,
    cluster_shadowing_db=6.0,
)

A1_NLOS_TABLE = A1Table(
    condition="nlos",
    lsp_mu=np.array([-7.60, 1.73, 1.69, 0.0, np.nan]),
    lsp_sigma=np.array([0.19, 0.23, 0.14, 4.0, np.nan]),
    decorrelation_m=np.array([4.0, 5.0, 3.0, 4.0, np.nan]),
    correlation=_cross_correlation(
        a=-0.1, b=0.3, c=-0.4, d=0.0, e=-0.5, f=-0.3, g=0.0, h=0.0, k=0.0, l=0.0
    ),
    delay_scaling=2.4,
    clusters=16,
    rays=20,
    cluster_asd_deg=5.0,
    cluster_asa_deg=5.0,
    cluster_shadowing_db=3.0,
)

#: Condition name -> table.
A1_TABLES = {"los": A1_LOS_TABLE, "nlos": A1_NLOS_TABLE}


def los_probability(distance_m: np.ndarray) -> np.ndarray:
    """A1 LOS probability (D1.1.1 Table 4-7, reference sec. 1).

    ``P_LOS = 1`` for d <= 2.5 m, else ``1 - 0.9 (1 - (1.24 - 0.61 log10 d)^3)^(1/3)``.
    """
    d = np.asarray(distance_m, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = 1.0 - (1.24 - 0.61 * np.log10(np.maximum(d, 2.5))) ** 3
        far = 1.0 - 0.9 * np.cbrt(inner)
    return np.where(d <= 2.5, 1.0, far)
