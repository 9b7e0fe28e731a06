"""The `winner2_a1` channel map: statistics of the WINNER II A1 model (`docs/channel-models.md`)
at map level, the near-field and wall rules, both consistency modes, planning maps and warnings."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
import yaml

from hpfcan.errors import ConfigError
from hpfcan.pipeline import build_context
from hpfcan.radio.antenna import wavelength_m
from hpfcan.radio.channel import ChannelMap, compute_channel_map
from hpfcan.radio.models.winner.model import ChannelAliasingWarning, build_winner_field
from hpfcan.radio.models.winner.tables import A1_LOS_TABLE, los_probability
from hpfcan.radio.pathloss import winner_a1_path_loss_db
from hpfcan.scenario.config import load_config_text
from hpfcan.scenario.workspace import build_workspace

LAMBDA_M = wavelength_m(2.5e9)
#: exact identities (same formula, different evaluation order): rounding of O(1) sums
EXACT = 1e-10


def scenario(
    size=(10.0, 10.0), resolution=0.025, obstacles=(), seed=2016, bs=(5.0, 0.0), **channel
):
    data = {
        "name": "winner-test",
        "seed": seed,
        "workspace": {
            "size_m": list(size),
            "resolution_m": resolution,
            "obstacles": list(obstacles),
        },
        "base_station": {"position_m": list(bs), "antennas": 4},
        "channel": {"model": "winner2_a1", **channel},
        "agent": {"start_m": [0.5, size[1] - 0.5], "goal_m": [size[0] - 0.5, size[1] - 0.5]},
    }
    return load_config_text(yaml.safe_dump(data))


WALL = {"shape": "rectangle", "min_m": [3.0, 4.0], "max_m": [7.0, 4.4], "loss_db": 12}


def channel_map(cfg):
    return compute_channel_map(cfg, build_workspace(cfg.workspace))


@pytest.fixture(scope="module")
def walled_map():
    """10 m room with one 12 dB wall at 0.025 m (no aliasing)."""
    cfg = scenario(obstacles=[WALL], resolution=0.025)
    return cfg, channel_map(cfg)


# --- check 1: path loss, walls, near field --------------------------------------------------


def test_path_loss_slope_intercept_and_wall_term(walled_map):
    cfg, ch = walled_map
    xx, yy = np.meshgrid(ch.x_m, ch.y_m)
    d = np.hypot(xx - 5.0, yy)
    far = d > 3.0
    # one wall crossed: A1's X_w (n_w - 1) is 0, the NLOS fit alone (wall_rule: a1)
    for los, slope, intercept in ((True, 18.7, 40.779), (False, 36.8, 37.779)):
        sel = far & (ch.los == los) & (ch.walls == (0 if los else 1))
        fit = np.polyfit(np.log10(d[sel]), ch.path_loss_db[sel], 1)
        # exact regression of the deterministic part; the intercepts are quoted to 1e-3 dB
        assert fit == pytest.approx([slope, intercept], abs=2e-3)


def test_near_field_rule(walled_map):
    cfg, ch = walled_map
    xx, yy = np.meshgrid(ch.x_m, ch.y_m)
    d = np.hypot(xx - 5.0, yy)
    np.testing.assert_array_equal(ch.near_field, d < 3.0)
    close = d < cfg.channel.min_distance_m
    expected = winner_a1_path_loss_db(cfg.channel.min_distance_m, 2.5e9, True)
    np.testing.assert_allclose(ch.path_loss_db[close], expected, atol=EXACT)


@pytest.mark.parametrize(("rule", "wall_terms_db"), [("a1", [0, 7]), ("every_wall", [7, 19])])
def test_nlos_loss_never_below_los_and_walls_add_their_loss(rule, wall_terms_db):
    two_walls = [
        {"shape": "rectangle", "min_m": [4.0, 0.3], "max_m": [6.0, 0.5], "loss_db": 7},
        {"shape": "rectangle", "min_m": [4.0, 2.0], "max_m": [6.0, 2.2], "loss_db": 12},
    ]
    cfg = scenario(obstacles=two_walls, resolution=0.05)
    cfg = cfg.model_copy(update={"channel": cfg.channel.model_copy(update={"wall_rule": rule})})
    field = build_winner_field(cfg)
    ls = field.large_scale_at(np.array([[5.0, 0.6], [5.0, 4.0]]))
    assert list(ls.walls) == [1, 2]
    d = ls.distance_m
    pl_nlos = winner_a1_path_loss_db(np.maximum(d, 1.0), 2.5e9, False)
    pl_los = winner_a1_path_loss_db(np.maximum(d, 1.0), 2.5e9, True)
    np.testing.assert_allclose(
        ls.path_loss_db, np.maximum(pl_nlos, pl_los) + wall_terms_db, atol=EXACT
    )


def test_total_loss_regression_and_shadow_fading_spread():
    """PL - SF against log d over many independent LOS points: slope, intercept, sigma_SF."""
    d_all, loss_all = [], []
    rng = np.random.default_rng(0)
    for seed in range(12):
        cfg = scenario(
            size=(60.0, 60.0),
            resolution=0.5,
            bs=(30.0, 0.0),
            seed=seed,
            drop_spacing_m=30.0,
        )
        field = build_winner_field(cfg)
        angle = rng.uniform(0.1, np.pi - 0.1, 400)
        d = rng.uniform(3.0, 45.0, 400)
        points = np.stack([30 + d * np.cos(angle), d * np.sin(angle)], axis=-1)
        ls = field.large_scale_at(points)
        d_all.append(ls.distance_m)
        loss_all.append(ls.path_loss_db - ls.shadow_fading_db)
    d, loss = np.concatenate(d_all), np.concatenate(loss_all)
    slope, intercept = np.polyfit(np.log10(d), loss, 1)
    residual = loss - (slope * np.log10(d) + intercept)
    # 12 maps of a 60 m room hold roughly 12 x 100 independent SF patches (lambda = 6 m):
    # the fitted line is then good to about +/-0.5 in slope and +/-0.5 dB in intercept
    assert slope == pytest.approx(18.7, abs=1.5)
    assert intercept == pytest.approx(40.78, abs=1.5)
    assert residual.std() == pytest.approx(3.0, abs=0.3)


def test_shadow_fading_autocorrelation_at_the_decorrelation_distance():
    lag = A1_LOS_TABLE.decorrelation_m[3]
    root = A1_LOS_TABLE.correlation_sqrt
    # the implemented law: sum_l S_3l^2 exp(-d / lambda_l) (0.361 at 6 m; 1/e = 0.368)
    expected = np.sum(root[3] ** 2 * np.exp(-lag / A1_LOS_TABLE.decorrelation_m))
    assert expected == pytest.approx(np.exp(-1), abs=0.01)
    starts = np.stack(np.meshgrid([4.0, 20.0, 36.0], [4.0, 20.0, 36.0]), -1).reshape(-1, 2)
    a, b = [], []
    for seed in range(60):
        cfg = scenario(
            size=(48.0, 48.0),
            resolution=0.5,
            bs=(24.0, 0.0),
            seed=seed,
            drop_spacing_m=24.0,
        )
        field = build_winner_field(cfg)
        a.append(field.large_scale_at(starts).lsp["los"].sf_db)
        b.append(field.large_scale_at(starts + [lag, 0.0]).lsp["los"].sf_db)
    a, b = np.concatenate(a), np.concatenate(b)
    assert a.std() == pytest.approx(3.0, abs=0.35)  # 540 samples: std error 0.09 dB
    # 540 pairs 16 m apart: the std of the sample correlation is (1 - rho^2)/sqrt(n) = 0.037
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(expected, abs=0.12)


# --- check 2: LOS probability ---------------------------------------------------------------


@pytest.mark.parametrize("consistency", ["spatial", "independent"])
def test_los_fraction_follows_the_los_probability(consistency):
    bins = [(2.6, 4.0), (4.0, 7.0), (7.0, 14.0)]
    hits = {b: [] for b in bins}
    expected = {b: [] for b in bins}
    rng = np.random.default_rng(3)
    count = 3000 if consistency == "spatial" else 40000
    for seed in range(40 if consistency == "spatial" else 1):
        cfg = scenario(
            size=(30.0, 15.0),
            resolution=0.5,
            bs=(15.0, 0.0),
            seed=seed,
            los_mode="probability",
            consistency=consistency,
            drop_spacing_m=15.0,
        )
        points = np.stack([rng.uniform(1, 29, count), rng.uniform(0.5, 14.5, count)], -1)
        field = build_winner_field(cfg)
        uniform = None if consistency == "spatial" else rng.random(len(points))
        ls = field.large_scale.at(points[:, 0], points[:, 1], los_uniform=uniform)
        for lo, hi in bins:
            sel = (ls.distance_m >= lo) & (ls.distance_m < hi)
            hits[(lo, hi)].append(ls.los[sel])
            expected[(lo, hi)].append(los_probability(ls.distance_m[sel]))
    for b in bins:
        observed = np.concatenate(hits[b]).mean()
        target = np.concatenate(expected[b]).mean()
        # independent: > 1300 points per bin (std 0.014); spatial: 40 maps with a 10 m
        # LOS-state correlation leave about 40 x 5 independent draws per bin (std 0.03)
        assert observed == pytest.approx(target, abs=0.1 if consistency == "spatial" else 0.05)


# --- check 4 and 8: normalisation and spatial consistency of the map ------------------------


def test_mean_power_of_every_element_matches_the_large_scale_gain(walled_map):
    _, ch = walled_map
    gain = 10 ** ((-ch.path_loss_db + ch.shadow_fading_db) / 10)
    normalised = np.abs(ch.h) ** 2 / gain[..., None]
    for los in (True, False):
        # about 100 drops of many wavelengths each: the spatial mean is within ~10 % of 1
        np.testing.assert_allclose(normalised[ch.los == los].mean(axis=0), 1.0, atol=0.15)


def _neighbour_correlation(ch):
    gain = 10 ** ((-ch.path_loss_db + ch.shadow_fading_db) / 10)
    h = ch.h[..., 0] / np.sqrt(gain)
    a, b = h[:, :-1], h[:, 1:]
    same = ch.los[:, :-1] == ch.los[:, 1:]
    return np.abs(np.sum(a[same] * b[same].conj())) / np.sqrt(
        np.sum(np.abs(a[same]) ** 2) * np.sum(np.abs(b[same]) ** 2)
    )


def test_spatial_mode_is_smooth_and_independent_mode_is_white(walled_map):
    _, spatial = walled_map
    cfg = scenario(obstacles=[WALL], resolution=0.05, consistency="independent")
    independent = channel_map(cfg)
    # neighbours 2.5 cm = lambda/4.8 apart: closed-form |rho| of A1 drops is about 0.8 there
    assert _neighbour_correlation(spatial) > 0.6
    # independent drops: the sample correlation of 40 000 pairs is noise, ~ 1/sqrt(n)
    assert _neighbour_correlation(independent) < 0.05
    assert independent.sampling == "nearest" and independent.evaluator is None


def test_map_is_continuous_inside_a_condition(walled_map):
    _, ch = walled_map
    points = np.random.default_rng(4).uniform([0.5, 0.5], [9.5, 3.5], (200, 2))  # LOS, d > 0.5
    step = 1e-5
    h0 = ch.evaluator.channel_at(points)
    h1 = ch.evaluator.channel_at(points + [step, step])
    gain = ch.evaluator.large_scale_at(points).gain
    # a C1 field: |dh| <= k |dr| sqrt(G) (1 + sum of amplitudes) with margin; sum of the
    # amplitudes of four cross-faded drops of 240 rays is below 4 x 240 x 0.2
    bound = 2 * np.pi / LAMBDA_M * np.sqrt(2) * step * np.sqrt(gain) * 200
    assert np.all(np.abs(h1 - h0).max(axis=1) < bound)


# --- check 10: reproducibility --------------------------------------------------------------


def test_exact_evaluation_equals_the_grid_for_any_batching(walled_map):
    _, ch = walled_map
    rng = np.random.default_rng(5)
    iy, ix = rng.integers(0, 400, 300), rng.integers(0, 400, 300)
    points = np.stack([ch.x_m[ix], ch.y_m[iy]], axis=-1)
    whole = ch.evaluator.channel_at(points)
    pieces = np.concatenate([ch.evaluator.channel_at(p) for p in np.array_split(points, 7)])
    np.testing.assert_array_equal(whole, pieces)
    scale = np.abs(ch.h).max()
    np.testing.assert_allclose(whole, ch.h[iy, ix], rtol=0, atol=EXACT * scale)
    np.testing.assert_allclose(ch.sample_snr_db(points), ch.snr_db[iy, ix], atol=1e-8)


def test_same_seed_same_map_other_seed_other_map():
    cfg = scenario(obstacles=[WALL], resolution=0.1)
    first, second = channel_map(cfg), channel_map(cfg)
    np.testing.assert_array_equal(first.h, second.h)
    other = channel_map(scenario(obstacles=[WALL], resolution=0.1, seed=7))
    assert not np.allclose(first.h, other.h)


def test_field_does_not_depend_on_the_grid_resolution():
    fine = build_winner_field(scenario(obstacles=[WALL], resolution=0.025))
    coarse = build_winner_field(scenario(obstacles=[WALL], resolution=0.1))
    points = np.random.default_rng(6).uniform(0.1, 9.9, (100, 2))
    np.testing.assert_array_equal(fine.channel_at(points), coarse.channel_at(points))


def test_independent_map_is_reproducible():
    cfg = scenario(obstacles=[WALL], resolution=0.1, consistency="independent")
    np.testing.assert_array_equal(channel_map(cfg).h, channel_map(cfg).h)


def test_channel_map_pickles_with_its_evaluator(walled_map):
    _, ch = walled_map
    copy = pickle.loads(pickle.dumps(ch))
    points = np.random.default_rng(8).uniform(0.1, 9.9, (50, 2))
    np.testing.assert_array_equal(copy.sample_snr_db(points, "zf"), ch.sample_snr_db(points, "zf"))
    assert len(pickle.dumps(ch.evaluator)) < 8e6  # cheap to ship to joblib workers


def test_save_and_load_round_trip(tmp_path, walled_map):
    _, ch = walled_map
    ch.save(tmp_path / "channel.npz")
    loaded = ChannelMap.load(tmp_path / "channel.npz")
    np.testing.assert_array_equal(loaded.h, ch.h)
    np.testing.assert_array_equal(loaded.snr_db, ch.snr_db)
    assert loaded.sampling == "bilinear" and loaded.evaluator is None


# --- resolution, planning maps, options -----------------------------------------------------


def test_coarse_grid_warns_about_aliasing():
    with pytest.warns(ChannelAliasingWarning, match="lambda/4"):
        channel_map(scenario(resolution=0.05, plan_map="instantaneous"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        channel_map(scenario(resolution=0.05))
        channel_map(scenario(resolution=0.05, consistency="independent", plan_map="instantaneous"))


def test_local_mean_planning_map_is_the_smoothed_instantaneous_power():
    cfg = scenario(obstacles=[WALL], resolution=0.025, plan_map="local_mean")
    ch = channel_map(cfg)
    large_scale_db = (
        cfg.radio.tx_power_dbm - ch.path_loss_db + ch.shadow_fading_db - (cfg.radio.noise_power_dbm)
    )
    nlos = ~ch.los
    nlos[:20], nlos[-20:], nlos[:, :20], nlos[:, -20:] = False, False, False, False
    fading_inst = (ch.snr_db - large_scale_db)[nlos]
    fading_mean = (ch.snr_mean_db - large_scale_db)[nlos]
    # NLOS (Rayleigh) fading spreads by 5.6 dB in dB; the 0.3 m disc average (~80 independent
    # samples) by about 0.5 dB, plus the cross-fade between drops
    assert fading_inst.std() == pytest.approx(5.6, abs=0.6)
    assert fading_mean.std() < 1.5
    np.testing.assert_array_equal(ch.planning_snr_db("reference"), ch.snr_mean_db)
    np.testing.assert_array_equal(ch.planning_snr_db("zf"), ch.snr_zf_mean_db)
    assert ch.sample_snr_db(np.array([[5.0, 2.0]]))[0] != pytest.approx(
        ch.snr_mean_db[80, 200], abs=1e-6
    )  # paths see the instantaneous SNR, not the planning map


def test_pipeline_plans_on_the_local_mean():
    cfg = scenario(obstacles=[WALL], resolution=0.1, plan_map="local_mean")
    ctx = build_context(cfg)
    assert ctx.channel.plan_map == "local_mean"
    assert set(ctx.methods()) == {"blind", "blind_zf", "aware", "aware_zf"}


def test_winner_options_need_the_winner_model():
    text = """
name: t
workspace: {size_m: [4, 4], resolution_m: 0.1}
base_station: {position_m: [2, 0]}
channel: {model: log_distance, plan_map: local_mean}
agent: {start_m: [1, 3], goal_m: [3, 3]}
"""
    with pytest.raises(ConfigError, match="only used with model: winner2_a1"):
        load_config_text(text)


def test_worker_processes_evaluate_identically(walled_map):
    from joblib import Parallel, delayed

    _, ch = walled_map
    paths = [np.random.default_rng(seed).uniform(0.2, 9.8, (60, 2)) for seed in range(4)]
    here = [ch.sample_snr_db(path) for path in paths]
    there = Parallel(n_jobs=2)(delayed(ch.sample_snr_db)(path) for path in paths)
    for a, b in zip(here, there, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_paper_winner_scenario_solves_end_to_end(tmp_path):
    from pathlib import Path

    import pandas as pd
    from typer.testing import CliRunner

    from hpfcan.cli import app

    config = Path(__file__).resolve().parents[1] / "configs" / "paper-winner.yaml"
    result = CliRunner().invoke(app, ["solve", str(config), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    summary = pd.read_parquet(tmp_path / "out" / "summary.parquet").set_index("method")
    assert set(summary["status"]) == {"reached"}
    # the aware path avoids the shadows the blind one crosses
    assert summary.loc["aware", "dcz_fraction"] < summary.loc["blind", "dcz_fraction"]
    assert summary.loc["aware_zf", "mean_snr_db"] > summary.loc["aware", "mean_snr_db"]
