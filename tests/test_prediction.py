"""The channel predictor (hpfcan.radio.prediction) and the partial-CSI methods built on it."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import hpfcan.methods  # noqa: F401  (registers the extra methods)
from hpfcan.errors import ConfigError
from hpfcan.methods.csi import csi_state, prediction_quality
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.radio.prediction import Measurements, SiteKnowledge, fit_predictor
from hpfcan.scenario.config import load_config, parse_config

ROOT = Path(__file__).resolve().parents[1]


def _scenario(path: str, resolution_m: float | None = None, **csi):
    data = load_config(ROOT / path).to_dict()
    if resolution_m is not None:
        data["workspace"]["resolution_m"] = resolution_m
    if csi:
        data["csi"] = csi
    return parse_config(data)


@pytest.fixture(scope="module")
def smoke_ctx():
    return build_context(_scenario("configs/smoke.yaml"))


def _region_cells(ctx) -> int:
    return int((ctx.workspace.region == ctx.region_label).sum())


def test_every_cell_measured_without_noise_gives_the_true_map_and_the_aware_path(smoke_ctx):
    count = _region_cells(smoke_ctx)
    cfg = _scenario("configs/smoke.yaml", measurements=count, methods=["aware_predicted"])
    ctx = build_context(cfg)
    prediction = csi_state(ctx).prediction
    in_region = ctx.workspace.region == ctx.region_label
    assert np.array_equal(prediction.mean_snr_db[in_region], ctx.channel.snr_db[in_region])
    assert np.all(prediction.std_snr_db[in_region] == 0)
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("aware_predicted",))
    aware, predicted = pair.methods["aware"], pair.methods["aware_predicted"]
    assert np.array_equal(aware.xy_m, predicted.xy_m)
    assert aware.metrics == predicted.metrics
    assert aware.status == predicted.status == "reached"


def test_noise_free_kriging_interpolates_its_measurements(smoke_ctx):
    ctx = smoke_ctx
    site = SiteKnowledge.of(ctx.cfg, ctx.workspace, ctx.workspace.region == ctx.region_label)
    rng = np.random.default_rng(5)
    xy = rng.uniform([0.1, 0.1], [3.9, 2.9], size=(60, 2))  # points off the cell centres
    xy = xy[ctx.workspace.is_free(xy)]
    values = ctx.channel.sample_snr_db(xy) + rng.normal(0, 2.0, len(xy))  # rough, non-smooth data
    predictor = fit_predictor(site, Measurements(xy, values, 0.0))
    mean, std = predictor.predict_at(xy)
    np.testing.assert_allclose(mean, values, atol=1e-6)
    assert np.max(std) < 1e-3
    # ... but only there: 5 cm away the white part (the fitted multipath nugget) is unknown
    assert predictor.multipath_db2 > 1.0
    _, std_away = predictor.predict_at(xy + [5e-2, 0])
    assert np.min(std_away) > np.sqrt(predictor.multipath_db2) - 1e-9
    # with measurement noise it smooths: the data are no longer reproduced and std > 0
    noisy = fit_predictor(site, Measurements(xy, values, 2.0))
    mean_noisy, std_noisy = noisy.predict_at(xy)
    assert np.max(np.abs(mean_noisy - values)) > 0.1
    assert np.min(std_noisy) > 0.1


#: Measurement draws averaged per count in the quality tests.
QUALITY_DRAWS = 3


@pytest.fixture(scope="module")
def quality():
    """RMSE and 95 % coverage against the count, on a log_distance and a winner2_a1 map."""
    results = {}
    for name, path in (
        ("log_distance", "configs/paper-cluttered.yaml"),
        ("winner2_a1", "configs/paper-winner.yaml"),
    ):
        base = build_context(_scenario(path, resolution_m=0.1))
        for count in (10, 100, 1000):
            # three measurement draws per count (the map stays the same): one draw of 10 points
            # can land well or badly, so the averages are compared
            draws = []
            for offset in range(QUALITY_DRAWS):
                cfg = _scenario(path, resolution_m=0.1, measurements=count, noise_db=1.0)
                cfg = cfg.model_copy(update={"seed": cfg.seed + offset})
                ctx = dataclasses.replace(base, cfg=cfg)
                draws.append(prediction_quality(ctx, csi_state(ctx).prediction))
            results[name, count] = {k: float(np.mean([d[k] for d in draws])) for k in draws[0]}
    return results


@pytest.mark.parametrize("model", ["log_distance", "winner2_a1"])
def test_prediction_rmse_falls_as_the_count_grows(quality, model):
    rmse = [quality[model, count]["rmse_plan_db"] for count in (10, 100, 1000)]
    print(f"{model}: RMSE [dB] against the full-CSI planning map at 10, 100, 1000: {rmse}")
    assert rmse[0] > rmse[1] > rmse[2]
    # winner2_a1: the instantaneous measurements carry the multipath the local mean averages out
    assert rmse[2] < (0.5 if model == "log_distance" else 0.75) * rmse[0]


@pytest.mark.parametrize("model", ["log_distance", "winner2_a1"])
def test_predicted_std_is_calibrated(quality, model):
    """Share of true values inside mean +- 1.96 std: near 95 % from 100 measurements on.

    With 10 the variogram rests on 45 pairs and the std can be too small (winner2_a1: about
    77 % coverage, reported by the partial-CSI study).
    """
    coverage = {count: quality[model, count]["coverage_95"] for count in (10, 100, 1000)}
    print(f"{model}: coverage of mean +- 1.96 std by count {coverage}")
    assert all(0.85 <= coverage[count] <= 0.99 for count in (100, 1000)), coverage
    assert coverage[10] >= 0.6, coverage


def test_the_predictor_reads_the_channel_only_through_measurements(smoke_ctx):
    source = (ROOT / "hpfcan/radio/prediction.py").read_text(encoding="utf-8")
    imported = {
        node.module for node in ast.walk(ast.parse(source)) if isinstance(node, ast.ImportFrom)
    }
    assert not any(name.startswith(("hpfcan.radio", "hpfcan.pipeline")) for name in imported)
    site = SiteKnowledge.of(
        smoke_ctx.cfg, smoke_ctx.workspace, smoke_ctx.workspace.region == smoke_ctx.region_label
    )
    with pytest.raises(TypeError, match="only through Measurements"):
        fit_predictor(site, smoke_ctx.channel)
    assert all(o.loss_db == 0 for o in site.obstacles)


def test_the_true_map_away_from_the_measurements_does_not_change_the_prediction(smoke_ctx):
    cfg = _scenario("configs/smoke.yaml", measurements=40, noise_db=1.0)
    ctx = dataclasses.replace(smoke_ctx, cfg=cfg)
    state = csi_state(ctx)
    xy = state.prior.xy_m
    h = ctx.workspace.resolution_m
    measured = np.zeros(ctx.workspace.shape, dtype=bool)
    measured[(xy[:, 1] // h).astype(int), (xy[:, 0] // h).astype(int)] = True
    other = np.where(measured, ctx.channel.snr_db, ctx.channel.snr_db - 17.0)
    changed = dataclasses.replace(ctx.channel, snr_db=other)
    ctx_changed = dataclasses.replace(ctx, channel=changed)
    again = csi_state(ctx_changed).prediction
    assert np.array_equal(again.mean_snr_db, state.prediction.mean_snr_db, equal_nan=True)
    assert np.array_equal(again.std_snr_db, state.prediction.std_snr_db, equal_nan=True)


def test_layouts_are_drawn_from_the_seed_and_follow_their_rule(smoke_ctx):
    def prior(seed=7, **csi):
        cfg = _scenario("configs/smoke.yaml", **csi)
        cfg = cfg.model_copy(update={"seed": seed})
        return csi_state(dataclasses.replace(smoke_ctx, cfg=cfg)).prior

    first, again = prior(measurements=30, noise_db=2.0), prior(measurements=30, noise_db=2.0)
    assert np.array_equal(first.xy_m, again.xy_m) and np.array_equal(first.snr_db, again.snr_db)
    assert not np.array_equal(first.xy_m, prior(seed=8, measurements=30).xy_m)
    assert len(np.unique(first.xy_m, axis=0)) == 30
    grid = prior(measurements=50, layout="grid")
    assert abs(len(grid) - 50) <= 5
    steps = np.diff(np.unique(grid.xy_m[:, 0]))
    assert np.ptp(steps) < 0.11  # one lattice spacing (up to the cell snapping)
    along = prior(measurements=25, layout="along_path")
    blind = solve_pair(smoke_ctx, smoke_ctx.cfg.agent.start_m, smoke_ctx.cfg.agent.goal_m)
    assert len(along) == 25
    np.testing.assert_allclose(along.xy_m[0], blind.methods["blind"].xy_m[0])
    np.testing.assert_allclose(along.xy_m[-1], blind.methods["blind"].xy_m[-1])
    with pytest.raises(ConfigError, match="csi.measurements"):
        prior(measurements=_region_cells(smoke_ctx) + 1)


def test_aware_online_measures_and_replans_reproducibly(smoke_ctx):
    cfg = _scenario(
        "configs/smoke.yaml",
        measurements=10,
        noise_db=1.0,
        measure_every_m=0.2,
        replan_every_m=0.5,
        methods=["aware_online"],
    )
    ctx = dataclasses.replace(smoke_ctx, cfg=cfg)
    other = solve_pair(ctx, (0.5, 0.5), (3.5, 0.5), extra_methods=("aware_online",))
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("aware_online",))
    run = pair.extras["aware_online"]
    result = pair.methods["aware_online"]
    assert result.status == "reached" and run.replans >= 2
    travelled = result.metrics["length_m"]
    assert len(run.online_xy_m) == int(travelled / 0.2 + 1e-9)
    assert len(run.measurements) == 10 + len(run.online_xy_m)
    assert np.linalg.norm(result.xy_m[-1] - np.asarray(cfg.agent.goal_m)) <= ctx.goal_tolerance_m
    assert other.methods["aware_online"].status == "reached"
    # the same pair in a fresh context, without the other pair before it: the same run
    fresh = dataclasses.replace(smoke_ctx, cfg=cfg)
    again = solve_pair(fresh, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("aware_online",))
    assert np.array_equal(again.methods["aware_online"].xy_m, result.xy_m)


def test_aware_online_iterative_replans_follow_the_factored_ones(smoke_ctx):
    """Re-plans solved by conjugate gradients on an earlier factor drive the path a new factor
    per re-plan drives, to the solver's accuracy."""
    from hpfcan.methods.csi_online import solve_aware_online

    cfg = _scenario(
        "configs/smoke.yaml",
        measurements=30,
        noise_db=1.0,
        measure_every_m=0.2,
        replan_every_m=0.5,
        methods=["aware_online"],
    )
    ctx = dataclasses.replace(smoke_ctx, cfg=cfg)
    start, goal = cfg.agent.start_m, cfg.agent.goal_m
    reference, factored = solve_aware_online(ctx, None, start, goal, max_kappa=0.0)
    result, iterative = solve_aware_online(ctx, None, start, goal, max_kappa=1e9)
    assert factored.factors == factored.replans >= 2 and factored.cg_iterations == 0
    assert iterative.factors == 0 and iterative.cg_iterations >= 2 * iterative.replans
    assert len(result.xy_m) == len(reference.xy_m)
    assert np.max(np.abs(result.xy_m - reference.xy_m)) < 1e-6
    assert result.metrics["dcz_fraction"] == reference.metrics["dcz_fraction"]


def test_csi_section_is_optional_and_validated():
    cfg = _scenario("configs/smoke.yaml")
    assert cfg.csi is None and "csi" not in cfg.to_dict()
    assert hpfcan.methods.scenario_extra_methods(cfg) == ()
    with_csi = _scenario("configs/smoke.yaml", measurements=20)
    assert with_csi.csi.caution == 1.0
    assert hpfcan.methods.scenario_extra_methods(with_csi) == (
        "aware_predicted",
        "aware_cautious",
        "aware_online",
    )
    assert parse_config(with_csi.to_dict()) == with_csi
    for bad, message in (
        ({"measurements": 20, "layout": "spiral"}, "csi.layout"),
        ({"measurements": 2}, "csi.measurements"),
        ({"measurements": 20, "measure_every_m": 1.0, "replan_every_m": 0.5}, "replan_every_m"),
        ({"measurements": 20, "noise_db": -1}, "csi.noise_db"),
    ):
        with pytest.raises(ConfigError, match=message):
            _scenario("configs/smoke.yaml", **bad)


def test_solve_writes_the_prediction_and_montecarlo_runs_the_csi_methods(tmp_path):
    import pandas as pd

    from hpfcan.study.montecarlo import run_montecarlo
    from hpfcan.study.solve import run_solve

    cfg = _scenario("configs/smoke.yaml", measurements=25, noise_db=1.0, replan_every_m=1.0)
    outcome = run_solve(cfg, tmp_path / "solve", figures=False)
    with np.load(tmp_path / "solve" / "prediction.npz") as saved:
        for key in ("x_m", "y_m", "mean_snr_db", "std_snr_db", "measured_xy_m", "measured_snr_db"):
            assert key in saved.files
        assert saved["mean_snr_db"].shape == outcome.context.channel.snr_db.shape
        assert saved["measured_xy_m"].shape == (25, 2)
    assert {"aware_predicted", "aware_cautious", "aware_online"} <= set(outcome.summary["method"])

    tables = []
    for chunk_size in (3, 8):
        mc = cfg.model_copy(
            update={
                "montecarlo": cfg.montecarlo.model_copy(
                    update={"trajectories": 8, "chunk_size": chunk_size, "workers": 1}
                )
            }
        )
        run_montecarlo(mc, tmp_path / f"mc{chunk_size}", progress=False)
        tables.append(pd.read_parquet(tmp_path / f"mc{chunk_size}" / "trajectories.parquet"))
    methods = set(tables[0]["method"])
    assert {"aware_predicted", "aware_cautious", "aware_online"} <= methods
    pd.testing.assert_frame_equal(tables[0], tables[1])


def test_a_distance_trend_knows_no_obstacles_and_predicts_worse_with_few_measurements():
    results = {}
    for trend in ("walls", "distance"):
        cfg = _scenario(
            "configs/paper-cluttered.yaml",
            resolution_m=0.1,
            measurements=30,
            noise_db=1.0,
            trend=trend,
        )
        ctx = build_context(cfg)
        state = csi_state(ctx)
        assert len(state.site.obstacles) == (0 if trend == "distance" else 6)
        assert (state.predictor.parameters["wall_gain_db"] == 0) == (trend == "distance")
        results[trend] = prediction_quality(ctx, state.prediction)["rmse_plan_db"]
    assert results["distance"] > results["walls"] + 1.0, results
