"""One WINNER II A1 *drop*: large-scale parameters, clusters, rays and the narrowband coefficient.

A drop is one BS-MS link with frozen parameters (D1.1.2 Steps 4-11, `docs/channel-models.md`).
Everything here is vectorised over a batch of B drops of one condition (LOS or NLOS).
Angles are bearings in degrees, measured from +y towards +x: ``u(phi) = (sin phi, cos phi)``.

Step 4, large-scale parameters (:func:`lsp_from_normals`). With xi ~ N(0, I) (or spatially
correlated unit fields), ``xi~ = A^(1/2) xi`` and
``DS = 10^(mu_DS + sigma_DS xi~_1) s``, ``ASD = 10^(...) deg``, ``ASA = 10^(...) deg``,
``SF = sigma_SF xi~_4 dB``, ``K = mu_K + sigma_K xi~_5 dB`` (LOS only).

Steps 5-10, small-scale parameters (:func:`draw_small_scale`), in this order of draws:

- delays ``tau'_n = -r_tau DS ln X_n``, ``tau_n = sort(tau' - min tau')``; in LOS the output
  delays are ``tau_n / D`` with ``D = 0.7705 - 0.0433 K + 0.0002 K^2 + 0.000017 K^3`` (K in dB),
- powers ``P'_n = exp(-tau_n (r_tau - 1) / (r_tau DS)) 10^(-Z_n / 10)``, ``Z_n ~ N(0, zeta^2)``,
  with the unscaled delays; ``P_n = P'_n / sum P'``,
- angles (AoD with ASD and theta_BS, AoA with ASA and theta_MS = theta_BS + 180):
  ``phi'_n = 2 (sigma / 1.4) sqrt(-ln(P^ang_n / max P^ang)) / C``, with
  ``P^ang = P`` (NLOS) or ``P / (K + 1) + delta(n - 1) K / (K + 1)`` (LOS) and, in LOS,
  ``C_LOS = C (1.1035 - 0.028 K - 0.002 K^2 + 0.0001 K^3)``; ``X_n`` uniform on {-1, +1},
  ``Y_n ~ N(0, (sigma / 7)^2)``; NLOS ``phi_n = X_n phi'_n + Y_n + phi_LOS``; LOS
  ``phi_n = X_n phi'_n + Y_n - (X_1 phi'_1 + Y_1 - phi_LOS)`` (cluster 1 on the LOS direction);
  rays ``phi_nm = phi_n + c alpha_m``, all wrapped to [-180, 180),
- random coupling: AoA ray m of cluster n takes the offset ``alpha_{pi_n(m)}`` of a uniform
  random permutation pi_n,
- phases ``Phi_nm ~ U[0, 2 pi)`` and, in LOS, ``Phi_LOS ~ U[-pi, pi)``.

Not modelled, on purpose: XPR (single vertical polarisation), the intra-cluster delay split of
the two strongest clusters (no effect at one frequency: every ray keeps amplitude
sqrt(P_n / M)) and the -25 dB cluster removal (not in any WINNER code, reference sec. 8).
K in dB enters the two polynomials D and C_LOS clipped to [-20, 30] dB, a numerical guard:
C_LOS turns negative below -20.5 dB (a 4.6-sigma draw), outside any fitted range.

Step 11, the narrowband coefficient of BS element s at displacement dr from the drop
(:func:`drop_channel`), for unit mean power (multiply by ``sqrt(10^(-PL/10) SF_lin)``):
``h_s(dr) = sqrt(1/(K+1)) sum_nm sqrt(P_n/M) exp(j [Phi_nm + k r_s.u(AoD_nm) + k dr.u(AoA_nm)])
+ sqrt(K/(K+1)) exp(j [Phi_LOS + k r_s.u(theta_BS) + k dr.u(theta_MS)])`` (K = 0 in NLOS).
The ULA response ``exp(j k r_s.u(phi))`` is :func:`hpfcan.radio.antenna.steering_vector`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from hpfcan.radio.antenna import element_offsets_m, steering_vector, wavelength_m
from hpfcan.radio.models.winner.tables import RAY_OFFSETS_DEG, A1Table

__all__ = [
    "LargeScale",
    "Drops",
    "lsp_from_normals",
    "draw_small_scale",
    "wrap_deg",
    "bearing_deg",
    "unit_vector",
    "scatter_weights",
    "scatter_at_origin",
    "scatter_sum",
    "blended_scatter_sum",
    "drop_channel",
    "K_POLYNOMIAL_RANGE_DB",
]

#: K [dB] range over which the D and C_LOS polynomials are evaluated (numerical guard).
K_POLYNOMIAL_RANGE_DB = (-20.0, 30.0)


def wrap_deg(angle_deg: np.ndarray) -> np.ndarray:
    """Wrap angles to [-180, 180) deg."""
    return np.mod(np.asarray(angle_deg) + 180.0, 360.0) - 180.0


def bearing_deg(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Bearing of the vector (dx, dy): ``90 - atan2(dy, dx)`` [deg], wrapped to [-180, 180)."""
    return wrap_deg(90.0 - np.degrees(np.arctan2(dy, dx)))


def unit_vector(bearing: np.ndarray) -> np.ndarray:
    """``u(phi) = (sin phi, cos phi)`` (..., 2) for bearings in degrees."""
    rad = np.radians(bearing)
    return np.stack([np.sin(rad), np.cos(rad)], axis=-1)


@dataclass(frozen=True, eq=False)
class LargeScale:
    """Large-scale parameters of B drops (arrays of shape (B,)); K is -inf dB in NLOS."""

    ds_s: np.ndarray
    asd_deg: np.ndarray
    asa_deg: np.ndarray
    sf_db: np.ndarray
    k_db: np.ndarray

    @property
    def k_linear(self) -> np.ndarray:
        """K_R = 10^(K/10) (0 in NLOS)."""
        return 10.0 ** (self.k_db / 10.0)

    def select(self, index) -> LargeScale:
        """The drops picked by `index` (an integer, slice or mask), as a batch."""
        return LargeScale(*(np.atleast_1d(getattr(self, f.name)[index]) for f in fields(self)))


def lsp_from_normals(table: A1Table, xi: np.ndarray) -> LargeScale:
    """Step 4: large-scale parameters from unit normals `xi` (B, 5) [DS, ASD, ASA, SF, K].

    ``xi~ = A^(1/2) xi`` gives the table's cross-correlations; the K column is ignored in NLOS.
    """
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    mixed = xi @ table.correlation_sqrt.T
    value = table.lsp_mu + table.lsp_sigma * mixed
    k_db = value[:, 4] if table.is_los else np.full(len(xi), -np.inf)
    return LargeScale(
        ds_s=10.0 ** value[:, 0],
        asd_deg=10.0 ** value[:, 1],
        asa_deg=10.0 ** value[:, 2],
        sf_db=table.lsp_sigma[3] * mixed[:, 3],
        k_db=k_db,
    )


@dataclass(frozen=True, eq=False)
class Drops:
    """Small-scale parameters of B drops of one condition.

    Attributes
    ----------
    table : A1Table
        The condition's table.
    lsp : LargeScale
        The inputs, (B,) each.
    delay_s : (B, N) ndarray
        Output cluster delays [s] (LOS: scaled by 1/D), sorted, the first is 0.
    power : (B, N) ndarray
        Cluster powers without the K split; each row sums to 1.
    aod_deg, aoa_deg : (B, N, M) ndarray
        Ray departure and arrival bearings [deg]; `aoa_deg` is None when drawn without arrival.
    phase_rad : (B, N, M) ndarray
        Initial ray phases Phi_nm.
    los_phase_rad : (B,) ndarray
        Phi_LOS (drawn in NLOS too, unused there).
    los_aod_deg, los_aoa_deg : (B,) ndarray
        theta_BS and theta_MS = theta_BS + 180 [deg].
    """

    table: A1Table
    lsp: LargeScale
    delay_s: np.ndarray
    power: np.ndarray
    aod_deg: np.ndarray
    aoa_deg: np.ndarray | None
    phase_rad: np.ndarray
    los_phase_rad: np.ndarray
    los_aod_deg: np.ndarray
    los_aoa_deg: np.ndarray

    @property
    def k_linear(self) -> np.ndarray:
        """K_R (B,), 0 in NLOS."""
        return self.lsp.k_linear if self.table.is_los else np.zeros(len(self.power))

    @property
    def ray_power(self) -> np.ndarray:
        """Power (B, N, M) of each scattered ray, ``P_n / (M (K + 1))`` (sum 1 with the LOS ray)."""
        m = self.table.rays
        return (self.power / (m * (1.0 + self.k_linear)[:, None]))[..., None] * np.ones(m)

    @property
    def los_power(self) -> np.ndarray:
        """Power of the LOS ray (B,): ``K / (K + 1)``."""
        k = self.k_linear
        return k / (k + 1.0)


def _angles(
    table: A1Table,
    spread_deg: np.ndarray,
    los_bearing_deg: np.ndarray,
    power_for_angles: np.ndarray,
    scaling_c: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Step 7 for one side (AoD or AoA): cluster bearings phi_n (B, N) [deg], before ray offsets."""
    b, n = power_for_angles.shape
    sigma = (spread_deg / 1.4)[:, None]
    ratio = power_for_angles / power_for_angles.max(axis=1, keepdims=True)
    primary = 2.0 * sigma * np.sqrt(-np.log(ratio)) / scaling_c[:, None]
    sign = 2.0 * rng.integers(0, 2, size=(b, n)) - 1.0
    jitter = rng.standard_normal((b, n)) * (spread_deg / 7.0)[:, None]
    phi = sign * primary + jitter
    if table.is_los:
        return phi - (phi[:, :1] - los_bearing_deg[:, None])
    return phi + los_bearing_deg[:, None]


def draw_small_scale(
    table: A1Table,
    lsp: LargeScale,
    los_aod_deg: np.ndarray,
    rng: np.random.Generator,
    arrival: bool = True,
) -> Drops:
    """Steps 5-10 for B drops with large-scale parameters `lsp` and LOS bearings `los_aod_deg` (B,).

    With ``arrival=False`` the AoA and the random coupling are not drawn (a drop evaluated only
    at its own position, dr = 0, does not depend on them); the other draws are unchanged.
    """
    los_aod = np.asarray(los_aod_deg, dtype=float).reshape(-1)
    b, n, m = len(los_aod), table.clusters, table.rays
    ds = lsp.ds_s[:, None]
    r_tau = table.delay_scaling
    # Step 5: delays
    raw = -r_tau * ds * np.log(1.0 - rng.random((b, n)))
    tau = np.sort(raw - raw.min(axis=1, keepdims=True), axis=1)
    # Step 6: powers (unscaled delays), then the K-weighted set used for the angles
    shadowing_db = rng.standard_normal((b, n)) * table.cluster_shadowing_db
    raw_power = np.exp(-tau * (r_tau - 1.0) / (r_tau * ds)) * 10.0 ** (-shadowing_db / 10.0)
    power = raw_power / raw_power.sum(axis=1, keepdims=True)
    scaling_c = np.full(b, table.angle_scaling)
    delay = tau
    power_for_angles = power
    if table.is_los:
        k_poly = np.clip(lsp.k_db, *K_POLYNOMIAL_RANGE_DB)
        d_scale = 0.7705 - 0.0433 * k_poly + 0.0002 * k_poly**2 + 0.000017 * k_poly**3
        delay = tau / d_scale[:, None]
        k_r = lsp.k_linear[:, None]
        power_for_angles = power / (k_r + 1.0)
        power_for_angles[:, 0] += k_r[:, 0] / (k_r[:, 0] + 1.0)
        scaling_c = scaling_c * (1.1035 - 0.028 * k_poly - 0.002 * k_poly**2 + 0.0001 * k_poly**3)
    # Step 7: angles, AoD then AoA
    los_aoa = wrap_deg(los_aod + 180.0)
    aod_cluster = _angles(table, lsp.asd_deg, los_aod, power_for_angles, scaling_c, rng)
    aod = wrap_deg(aod_cluster[..., None] + table.cluster_asd_deg * RAY_OFFSETS_DEG)
    aoa = None
    if arrival:
        aoa_cluster = _angles(table, lsp.asa_deg, los_aoa, power_for_angles, scaling_c, rng)
        # Step 8: random coupling of arrival offsets to departure rays
        permutation = np.argsort(rng.random((b, n, m)), axis=-1)
        aoa = wrap_deg(
            aoa_cluster[..., None] + table.cluster_asa_deg * RAY_OFFSETS_DEG[permutation]
        )
    # Step 10: phases
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(b, n, m))
    los_phase = rng.uniform(-np.pi, np.pi, size=b)
    return Drops(table, lsp, delay, power, aod, aoa, phase, los_phase, los_aod, los_aoa)


def scatter_weights(
    drops: Drops, antennas: int, spacing_wavelengths: float, frequency_hz: float
) -> np.ndarray:
    """Complex ray weights G (B, R, n_T) of the scattered part, R = N M rays, unit total power.

    ``G_{r,s} = sqrt(P_n / M) exp(j Phi_r) a_s(AoD_r)``; the scattered part at displacement dr
    is ``sum_r G_{r,s} exp(j k dr.u(AoA_r))`` (before the ``sqrt(1/(K+1))`` factor).
    """
    b = len(drops.power)
    amplitude = np.sqrt(drops.power / drops.table.rays)[..., None] * np.exp(1j * drops.phase_rad)
    ux = np.sin(np.radians(drops.aod_deg))
    a = steering_vector(ux, antennas, spacing_wavelengths, frequency_hz)
    return (amplitude[..., None] * a).reshape(b, -1, antennas)


def scatter_at_origin(
    drops: Drops, antennas: int, spacing_wavelengths: float, frequency_hz: float
) -> np.ndarray:
    """``sum_r G_rs`` (B, n_T): the scattered part at the drop's own position (dr = 0).

    Equal to ``scatter_weights(...).sum(axis=1)`` but without forming G: the ULA phases are a
    geometric series, ``a_s(phi) = a_0(phi) z^s`` with ``z = exp(j k d sin phi)``, so each ray
    costs two complex exponentials instead of n_T + 1.
    """
    b = len(drops.power)
    k = 2.0 * np.pi / wavelength_m(frequency_hz)
    offsets = element_offsets_m(antennas, spacing_wavelengths, frequency_hz)
    ux = np.sin(np.radians(drops.aod_deg)).reshape(b, -1)
    amplitude = np.repeat(np.sqrt(drops.power / drops.table.rays), drops.table.rays, axis=1)
    term = amplitude * np.exp(1j * (drops.phase_rad.reshape(b, -1) + k * offsets[0] * ux))
    step = np.exp(1j * k * (offsets[1] - offsets[0]) * ux) if antennas > 1 else None
    out = np.empty((b, antennas), dtype=complex)
    for s in range(antennas):
        out[:, s] = term.sum(axis=1)
        if s + 1 < antennas:
            term = term * step
    return out


@njit(cache=True)
def _blended_scatter_sum(points, anchor, amplitude, origins, weights, arrival_unit, wavenumber):
    count, corners = anchor.shape
    rays, antennas = weights.shape[1], weights.shape[2]
    out = np.zeros((count, antennas), dtype=np.complex128)
    for p in range(count):
        for c in range(corners):
            a = anchor[p, c]
            w = amplitude[p, c]
            if w == 0.0:
                continue
            dx = points[p, 0] - origins[a, 0]
            dy = points[p, 1] - origins[a, 1]
            for r in range(rays):
                phase = wavenumber * (dx * arrival_unit[a, r, 0] + dy * arrival_unit[a, r, 1])
                rotation = w * complex(np.cos(phase), np.sin(phase))
                for s in range(antennas):
                    out[p, s] += rotation * weights[a, r, s]
    return out


def blended_scatter_sum(
    points_m: np.ndarray,
    anchor: np.ndarray,
    amplitude: np.ndarray,
    origins_m: np.ndarray,
    weights: np.ndarray,
    arrival_unit: np.ndarray,
    wavenumber: float,
) -> np.ndarray:
    """``sum_c b_pc sum_r G_{a_pc,r,s} exp(j k (p - o_{a_pc}).u_{a_pc,r})`` (P, n_T).

    Points (P, 2) mix the drops ``anchor`` (P, C) with amplitudes (P, C); drop a has origin
    ``origins_m[a]``, ray weights ``weights[a]`` (R, n_T) and arrival unit vectors
    ``arrival_unit[a]`` (R, 2). Summed in a fixed order (a compiled loop, no BLAS), so a
    point's value does not depend on which other points share the call.
    """
    return _blended_scatter_sum(
        np.ascontiguousarray(points_m, dtype=float).reshape(-1, 2),
        np.ascontiguousarray(anchor, dtype=np.int64),
        np.ascontiguousarray(amplitude, dtype=float),
        np.ascontiguousarray(origins_m, dtype=float).reshape(-1, 2),
        np.ascontiguousarray(weights, dtype=np.complex128),
        np.ascontiguousarray(arrival_unit, dtype=float),
        float(wavenumber),
    )


def scatter_sum(
    weights: np.ndarray, arrival_unit: np.ndarray, dr_m: np.ndarray, wavenumber: float
) -> np.ndarray:
    """``sum_r G_rs exp(j k dr.u_r)`` of one drop: G (R, n_T), u (R, 2), dr (P, 2) -> (P, n_T)."""
    dr = np.asarray(dr_m, dtype=float).reshape(-1, 2)
    one = np.zeros((len(dr), 1), dtype=np.int64)
    return blended_scatter_sum(
        dr,
        one,
        np.ones((len(dr), 1)),
        np.zeros((1, 2)),
        weights[None],
        arrival_unit[None],
        wavenumber,
    )


def drop_channel(
    drops: Drops,
    dr_m: np.ndarray,
    antennas: int,
    spacing_wavelengths: float,
    frequency_hz: float,
) -> np.ndarray:
    """Step 11: h (B, P, n_T) of every drop at displacements `dr_m` (P, 2) [m], unit mean power.

    The LOS ray is the plane wave of the drop, ``exp(j [Phi_LOS + k dr.u(theta_MS)])`` times
    the array response at theta_BS, as in the WINNER code.
    """
    k = 2.0 * np.pi / wavelength_m(frequency_hz)
    dr = np.atleast_2d(np.asarray(dr_m, dtype=float))
    weights = scatter_weights(drops, antennas, spacing_wavelengths, frequency_hz)
    arrival = unit_vector(drops.aoa_deg).reshape(len(drops.power), -1, 2)
    k_r = drops.k_linear
    out = np.empty((len(drops.power), len(dr), antennas), dtype=complex)
    los_unit = unit_vector(drops.los_aoa_deg)
    los_array = steering_vector(
        np.sin(np.radians(drops.los_aod_deg)), antennas, spacing_wavelengths, frequency_hz
    )
    for i in range(len(drops.power)):
        scattered = scatter_sum(weights[i], arrival[i], dr, k)
        los = np.exp(1j * (drops.los_phase_rad[i] + k * dr @ los_unit[i]))[:, None] * los_array[i]
        out[i] = np.sqrt(1.0 / (1.0 + k_r[i])) * scattered + np.sqrt(k_r[i] / (1.0 + k_r[i])) * los
    return out
