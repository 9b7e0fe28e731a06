"""One WINNER II A1 drop against the WINNER II A1 procedure (`docs/channel-models.md`).

Statistical checks use seeded draws; every tolerance is a named constant with its reason.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import stats

from hpfcan.radio.antenna import steering_vector, wavelength_m
from hpfcan.radio.models.winner.calibration import draw_calibration
from hpfcan.radio.models.winner.drop import (
    LargeScale,
    draw_small_scale,
    drop_channel,
    lsp_from_normals,
    unit_vector,
    wrap_deg,
)
from hpfcan.radio.models.winner.tables import (
    A1_LOS_TABLE,
    A1_NLOS_TABLE,
    A1_TABLES,
    RAY_OFFSETS_DEG,
    los_probability,
)

FREQ_HZ = 2.5e9
LAMBDA_M = wavelength_m(FREQ_HZ)
K_WAVE = 2 * np.pi / LAMBDA_M
N_T = 4

#: The reference quotes its matrices and probabilities to 3-4 decimals.
TABLE_ROUNDING = 1e-3
SQRTM_ROUNDING = 1e-4
#: Exact identities (sums of powers, LOS geometry) hold to rounding of O(1) sums.
EXACT = 1e-9
#: Sample size of the LSP checks; the std of a sample mean of a unit normal is then 0.0045.
LSP_SAMPLES = 50_000
#: 4 standard errors of a mean/std of a unit normal at LSP_SAMPLES (a false alarm < 1e-4).
LSP_MOMENT_TOL = 4 / np.sqrt(LSP_SAMPLES)
#: 4 standard errors of a sample correlation (at most (1 - rho^2)/sqrt(n) = 0.0045).
LSP_CORRELATION_TOL = 0.018
#: Phase realisations per drop for the K, Rayleigh, correlation and covariance checks.
PHASE_DRAWS = 4000
#: Moment estimate of K from PHASE_DRAWS Rician samples at K = 7 dB: its std is about 0.15 dB.
K_RECOVERY_TOL_DB = 0.6
#: KS distance to Rayleigh: 1.63/sqrt(n) is the 1 % critical value for n = PHASE_DRAWS
#: (0.026); 320 finite rays add a little, hence 0.03.
RAYLEIGH_KS_MAX = 0.03
#: Sample correlation or covariance over PHASE_DRAWS draws: std about 1/sqrt(n) = 0.016.
PHASE_AVERAGE_TOL = 0.06
#: Drop-level outputs ([SIM] of sec. 7.6 is quoted to 2 decimals; sampling std of a mean
#: over the drops here is about 0.006, of a std about 0.004).
SPREAD_MEAN_TOL = 0.025
SPREAD_STD_TOL = 0.025
NLOS_MIN_INPUT_OUTPUT_CORR = 0.85


def _drops(table, count, seed, k_db=None, arrival=True):
    rng = np.random.default_rng(seed)
    lsp = lsp_from_normals(table, rng.standard_normal((count, 5)))
    if k_db is not None:
        lsp = dataclasses.replace(lsp, k_db=np.full(count, float(k_db)))
    return draw_small_scale(table, lsp, rng.uniform(-180, 180, count), rng, arrival=arrival)


def _with_fresh_phases(drop, draws, seed):
    """`draws` copies of one drop (index 0) that differ only in their random phases."""
    rng = np.random.default_rng(seed)

    def repeat(a):
        return None if a is None else np.repeat(a[:1], draws, axis=0)

    lsp = LargeScale(*(repeat(getattr(drop.lsp, f.name)) for f in dataclasses.fields(LargeScale)))
    return dataclasses.replace(
        drop,
        lsp=lsp,
        delay_s=repeat(drop.delay_s),
        power=repeat(drop.power),
        aod_deg=repeat(drop.aod_deg),
        aoa_deg=repeat(drop.aoa_deg),
        phase_rad=rng.uniform(0, 2 * np.pi, (draws, *drop.phase_rad.shape[1:])),
        los_phase_rad=rng.uniform(-np.pi, np.pi, draws),
        los_aod_deg=repeat(drop.los_aod_deg),
        los_aoa_deg=repeat(drop.los_aoa_deg),
    )


# --- tables ---------------------------------------------------------------------------------


def test_correlation_matrices_are_positive_definite_with_published_eigenvalues():
    los = np.linalg.eigvalsh(A1_LOS_TABLE.correlation)
    nlos = np.linalg.eigvalsh(A1_NLOS_TABLE.correlation)
    np.testing.assert_allclose(los, [0.175, 0.389, 0.438, 0.619, 3.380], atol=TABLE_ROUNDING)
    np.testing.assert_allclose(nlos, [0.438, 0.632, 1.0, 1.068, 1.862], atol=TABLE_ROUNDING)


def test_sqrtm_matches_the_reference_matrices():
    los = [
        [0.8025, 0.3024, 0.3815, -0.2552, -0.2323],
        [0.3024, 0.8693, 0.2257, -0.1939, -0.2537],
        [0.3815, 0.2257, 0.8416, -0.1848, -0.2470],
        [-0.2552, -0.1939, -0.1848, 0.9191, 0.1355],
        [-0.2323, -0.2537, -0.2470, 0.1355, 0.8957],
    ]
    nlos = [
        [0.9589, -0.0441, 0.1275, -0.2496, 0],
        [-0.0441, 0.9870, -0.1533, -0.0211, 0],
        [0.1275, -0.1533, 0.9604, -0.1946, 0],
        [-0.2496, -0.0211, -0.1946, 0.9484, 0],
        [0, 0, 0, 0, 1],
    ]
    np.testing.assert_allclose(A1_LOS_TABLE.correlation_sqrt, los, atol=SQRTM_ROUNDING)
    np.testing.assert_allclose(A1_NLOS_TABLE.correlation_sqrt, nlos, atol=SQRTM_ROUNDING)


def test_ray_offsets_have_unit_rms_and_come_in_pairs():
    assert np.sqrt(np.mean(RAY_OFFSETS_DEG**2)) == pytest.approx(1.0, abs=SQRTM_ROUNDING)
    np.testing.assert_array_equal(RAY_OFFSETS_DEG[0::2], -RAY_OFFSETS_DEG[1::2])


def test_los_probability_reference_values():
    d = np.array([2.0, 2.5, 2.5 + 1e-9, 3.0, 5.0, 10.0, 14.1])
    expected = [1.0, 1.0, 0.818, 0.527, 0.305, 0.182, 0.149]
    np.testing.assert_allclose(los_probability(d), expected, atol=TABLE_ROUNDING)


# --- Step 4: large-scale parameters (check 3) -----------------------------------------------


@pytest.mark.parametrize("condition", ["los", "nlos"])
def test_lsp_marginals_and_cross_correlations(condition):
    table = A1_TABLES[condition]
    xi = np.random.default_rng(11).standard_normal((LSP_SAMPLES, 5))
    lsp = lsp_from_normals(table, xi)
    columns = [np.log10(lsp.ds_s), np.log10(lsp.asd_deg), np.log10(lsp.asa_deg), lsp.sf_db]
    if table.is_los:
        columns.append(lsp.k_db)
    normalised = []
    for index, values in enumerate(columns):
        mu, sigma = table.lsp_mu[index], table.lsp_sigma[index]
        z = (values - mu) / sigma
        assert abs(z.mean()) < LSP_MOMENT_TOL, (condition, index)
        assert abs(z.std() - 1) < LSP_MOMENT_TOL, (condition, index)
        normalised.append(z)
    measured = np.corrcoef(normalised)
    size = len(normalised)
    np.testing.assert_allclose(measured, table.correlation[:size, :size], atol=LSP_CORRELATION_TOL)
    if not table.is_los:
        assert np.all(lsp.k_linear == 0)


# --- Steps 5-8: normalisation and cluster geometry (checks 4, 5) ----------------------------


@pytest.mark.parametrize("condition", ["los", "nlos"])
def test_powers_are_normalised(condition):
    drops = _drops(A1_TABLES[condition], 300, seed=3)
    np.testing.assert_allclose(drops.power.sum(axis=1), 1.0, atol=EXACT)
    total = drops.ray_power.sum(axis=(1, 2)) + drops.los_power
    np.testing.assert_allclose(total, 1.0, atol=EXACT)
    assert np.all(drops.delay_s[:, 0] == 0) and np.all(np.diff(drops.delay_s, axis=1) >= 0)


def test_k_weighted_first_cluster_dominates_for_large_k():
    drops = _drops(A1_LOS_TABLE, 200, seed=4, k_db=12.0)
    k = drops.k_linear[:, None]
    weighted = drops.power / (k + 1)
    weighted[:, 0] += k[:, 0] / (k[:, 0] + 1)
    assert np.all(np.argmax(weighted, axis=1) == 0)


def _centred_offsets(angles):
    """Ray bearings minus their cluster's mean bearing (robust to the +/-180 wrap)."""
    relative = wrap_deg(angles - angles[..., :1])
    return relative - relative.mean(axis=-1, keepdims=True)


def _cluster_centres(angles):
    relative = wrap_deg(angles - angles[..., :1])
    return wrap_deg(angles[..., 0] + relative.mean(axis=-1))


@pytest.mark.parametrize("condition", ["los", "nlos"])
def test_cluster_geometry(condition):
    table = A1_TABLES[condition]
    drops = _drops(table, 200, seed=5)
    for angles, c in (
        (drops.aod_deg, table.cluster_asd_deg),
        (drops.aoa_deg, table.cluster_asa_deg),
    ):
        rms = np.sqrt(np.mean(_centred_offsets(angles) ** 2, axis=-1))
        np.testing.assert_allclose(rms, c, rtol=SQRTM_ROUNDING)
    # Step 8: within each cluster the AoA offsets are a permutation of the alpha_m,
    # and the AoD offsets are the alpha_m in order
    np.testing.assert_allclose(
        np.sort(_centred_offsets(drops.aoa_deg) / table.cluster_asa_deg, axis=-1),
        np.broadcast_to(np.sort(RAY_OFFSETS_DEG), drops.aoa_deg.shape),
        atol=EXACT,
    )
    np.testing.assert_allclose(
        _centred_offsets(drops.aod_deg) / table.cluster_asd_deg,
        np.broadcast_to(RAY_OFFSETS_DEG, drops.aod_deg.shape),
        atol=EXACT,
    )
    if table.is_los:  # cluster 1 is centred on the LOS directions
        for angles, los in ((drops.aod_deg, drops.los_aod_deg), (drops.aoa_deg, drops.los_aoa_deg)):
            centre = _cluster_centres(angles)[:, 0]
            np.testing.assert_allclose(wrap_deg(centre - los), 0.0, atol=EXACT)


# --- Step 11: the coefficient (checks 4, 7, 8, 9) -------------------------------------------


def _phase_ensemble(condition, k_db, seed):
    drop = _drops(A1_TABLES[condition], 1, seed=seed, k_db=k_db)
    ensemble = _with_fresh_phases(drop, PHASE_DRAWS, seed + 1)
    return drop, ensemble


def test_mean_power_of_every_element_is_one():
    _, ensemble = _phase_ensemble("los", 3.0, seed=21)
    h = drop_channel(ensemble, np.zeros((1, 2)), N_T, 0.5, FREQ_HZ)[:, 0, :]
    np.testing.assert_allclose(np.mean(np.abs(h) ** 2, axis=0), 1.0, atol=PHASE_AVERAGE_TOL)


def test_k_factor_is_recovered_by_the_moment_method():
    k_db = 7.0
    _, ensemble = _phase_ensemble("los", k_db, seed=22)
    power = np.abs(drop_channel(ensemble, np.zeros((1, 2)), N_T, 0.5, FREQ_HZ)[:, 0, 0]) ** 2
    g = power.var() / power.mean() ** 2
    root = np.sqrt(1 - g)
    assert 10 * np.log10(root / (1 - root)) == pytest.approx(k_db, abs=K_RECOVERY_TOL_DB)


def test_nlos_envelope_is_rayleigh():
    _, ensemble = _phase_ensemble("nlos", None, seed=23)
    envelope = np.abs(drop_channel(ensemble, np.zeros((1, 2)), N_T, 0.5, FREQ_HZ)[:, 0, 0])
    statistic = stats.kstest(envelope, stats.rayleigh(scale=np.sqrt(0.5)).cdf).statistic
    assert statistic < RAYLEIGH_KS_MAX


def test_array_covariance_matches_the_closed_form():
    drop, ensemble = _phase_ensemble("los", 5.0, seed=24)
    h = drop_channel(ensemble, np.zeros((1, 2)), N_T, 0.5, FREQ_HZ)[:, 0, :]
    sample = h.T @ h.conj() / len(h)
    a_rays = steering_vector(np.sin(np.radians(drop.aod_deg[0].ravel())), N_T, 0.5, FREQ_HZ)
    p_rays = drop.ray_power[0].ravel()
    a_los = steering_vector(np.sin(np.radians(drop.los_aod_deg[0])), N_T, 0.5, FREQ_HZ)
    expected = (a_rays.T * p_rays) @ a_rays.conj() + drop.los_power[0] * np.outer(
        a_los, a_los.conj()
    )
    assert np.linalg.norm(sample - expected) / np.linalg.norm(expected) < PHASE_AVERAGE_TOL


def test_large_k_concentrates_power_on_the_los_beam():
    drop, ensemble = _phase_ensemble("los", 25.0, seed=25)
    h = drop_channel(ensemble, np.zeros((1, 2)), N_T, 0.5, FREQ_HZ)[:, 0, :]
    a_los = steering_vector(np.sin(np.radians(drop.los_aod_deg[0])), N_T, 0.5, FREQ_HZ)
    share = np.abs(h @ a_los.conj()) ** 2 / (N_T * np.sum(np.abs(h) ** 2, axis=1))
    assert share.mean() > 0.97  # 1 - 1/(K+1) = 0.997 of the power is in the LOS ray at 25 dB


def _closed_form_rho(drop, dr):
    u = unit_vector(drop.aoa_deg[0]).reshape(-1, 2)
    rays = np.sum(drop.ray_power[0].ravel() * np.exp(1j * K_WAVE * u @ dr))
    los = drop.los_power[0] * np.exp(1j * K_WAVE * unit_vector(drop.los_aoa_deg[0]) @ dr)
    return rays + los


@pytest.mark.parametrize("condition", ["los", "nlos"])
def test_spatial_correlation_of_one_drop_matches_the_closed_form(condition):
    drop, ensemble = _phase_ensemble(condition, 4.0 if condition == "los" else None, seed=26)
    dr = np.array([[0.0, 0.0], [LAMBDA_M / 2, 0.0], [0.0, LAMBDA_M / 4], [0.03, -0.02]])
    h = drop_channel(ensemble, dr, N_T, 0.5, FREQ_HZ)[:, :, 0]
    for index in range(1, len(dr)):
        sample = np.mean(h[:, index] * h[:, 0].conj()) / np.mean(np.abs(h[:, 0]) ** 2)
        assert abs(sample - _closed_form_rho(drop, dr[index])) < PHASE_AVERAGE_TOL


def test_nlos_correlation_at_half_a_wavelength_matches_the_reference_spread():
    drops = _drops(A1_NLOS_TABLE, 1500, seed=27)
    dr = np.array([LAMBDA_M / 2, 0.0])
    u = unit_vector(drops.aoa_deg).reshape(len(drops.power), -1, 2)
    rho = np.abs(
        np.sum(drops.ray_power.reshape(len(drops.power), -1) * np.exp(1j * K_WAVE * u @ dr), axis=1)
    )
    # [SIM], sec. 7.8: median about 0.46, 90th percentile 0.75 (two decimals; the sampling
    # std of the median over 1500 drops is about 0.01)
    assert np.median(rho) == pytest.approx(0.46, abs=0.04)
    assert np.quantile(rho, 0.9) == pytest.approx(0.75, abs=0.04)


def test_displacement_bound_and_continuity():
    drop = _drops(A1_NLOS_TABLE, 1, seed=28)
    steps = np.array([[0, 0], [1e-4, 0], [0, 1e-3], [2e-3, 2e-3], [0.02, -0.01]], dtype=float)
    h = drop_channel(drop, steps, N_T, 0.5, FREQ_HZ)[0]
    amplitude_sum = np.sum(np.sqrt(drop.ray_power))
    for index in range(1, len(steps)):
        bound = K_WAVE * np.linalg.norm(steps[index]) * amplitude_sum
        assert np.all(np.abs(h[index] - h[0]) <= bound * (1 + EXACT))


# --- drop-level spreads (check 6) -----------------------------------------------------------


def test_nlos_drop_spreads_reproduce_the_inputs():
    frame = draw_calibration("nlos", 1500, seed=31)
    expected = {"ds_s": (-7.62, 0.21), "asd_deg": (1.71, 0.19), "asa_deg": (1.70, 0.14)}
    for column, (mean, std) in expected.items():
        out = np.log10(frame[column])
        assert out.mean() == pytest.approx(mean, abs=SPREAD_MEAN_TOL), column
        assert out.std() == pytest.approx(std, abs=SPREAD_STD_TOL), column
        corr = np.corrcoef(np.log10(frame[f"{column}_input"]), out)[0, 1]
        assert corr > NLOS_MIN_INPUT_OUTPUT_CORR, column


def test_los_drop_spreads():
    frame = draw_calibration("los", 1000, seed=32)
    ds = np.log10(frame["ds_s"])
    assert ds.mean() == pytest.approx(-7.42, abs=SPREAD_MEAN_TOL)
    assert ds.std() == pytest.approx(0.32, abs=SPREAD_STD_TOL)
    # the LOS ray carries most of the power: composite spreads come out below the inputs
    for column in ("asd_deg", "asa_deg"):
        shortfall = np.log10(frame[f"{column}_input"]).mean() - np.log10(frame[column]).mean()
        assert 0.08 < shortfall < 0.3, column
    k = frame["k_db"] - frame["k_db_input"]
    assert abs(np.median(k)) < 0.1  # moment K equals the input K when the LOS ray dominates


def test_los_spreads_match_the_reference_simulation_when_k_is_uncorrelated():
    """[SIM] (sec. 7.6) reports log10 ASD/ASA out means 1.42/1.44 and corr 0.4; those numbers
    come out of this implementation when K is drawn independently of the spreads (they are
    1.50/1.52, corr 0.7, with the table's -0.6 ASD-K and ASA-K correlations)."""
    from hpfcan.radio.models.winner.calibration import (
        circular_angle_spread_deg,
        ray_bearings_with_los,
        ray_powers_with_los,
    )

    rng = np.random.default_rng(33)
    count = 1500
    lsp = lsp_from_normals(A1_LOS_TABLE, rng.standard_normal((count, 5)))
    lsp = dataclasses.replace(lsp, k_db=7 + 6 * rng.standard_normal(count))
    drops = draw_small_scale(A1_LOS_TABLE, lsp, rng.uniform(-180, 180, count), rng)
    power = ray_powers_with_los(drops)
    for departure, mean, median in ((True, 1.42, 1.45), (False, 1.44, 1.48)):
        spread = np.log10(circular_angle_spread_deg(ray_bearings_with_los(drops, departure), power))
        assert spread.mean() == pytest.approx(mean, abs=0.03)
        assert np.median(spread) == pytest.approx(median, abs=0.03)
        source = lsp.asd_deg if departure else lsp.asa_deg
        assert np.corrcoef(np.log10(source), spread)[0, 1] == pytest.approx(0.4, abs=0.1)


def test_scatter_at_origin_equals_the_sum_of_the_ray_weights():
    from hpfcan.radio.models.winner.drop import scatter_at_origin, scatter_weights

    drops = _drops(A1_NLOS_TABLE, 20, seed=41, arrival=False)
    direct = scatter_weights(drops, N_T, 0.5, FREQ_HZ).sum(axis=1)
    np.testing.assert_allclose(scatter_at_origin(drops, N_T, 0.5, FREQ_HZ), direct, atol=1e-12)
