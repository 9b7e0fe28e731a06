"""`hpfcan plot`: the statistics (against hand-computed values), the bootstrap and the files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ResultsError
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import (
    ResultDir,
    bootstrap_share_interval,
    load_result_dir,
    method_statistics,
    pooled_from_trajectories,
)
from hpfcan.study.solve import run_solve
from tests.montecarlo_scenarios import tiny_config

#: Allowed ratio error of a bootstrap 95 % width against the analytic normal width: the
#: sampling error of the width itself at these sizes is ~5 %, the 2000-resample percentile
#: error ~3 %; a bootstrap over samples instead of trajectories is off by a factor ~7.
WIDTH_RTOL = 0.15
Z_95 = 1.959964


@pytest.fixture(scope="module")
def mc_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report") / "mc"
    run_montecarlo(tiny_config(trajectories=40), out, progress=False)
    return out


def _rng(seed=5):
    return np.random.default_rng(seed)


def test_bootstrap_width_matches_binomial_for_independent_samples():
    trajectories, per_path, p = 400, 50, 0.2
    hits = _rng(1).binomial(per_path, p, size=(trajectories, 1))
    counts = np.full((trajectories, 1), per_path)
    low, high = bootstrap_share_interval(hits, counts, _rng())[0]
    share = hits.sum() / counts.sum()
    expected = 2 * Z_95 * np.sqrt(share * (1 - share) / counts.sum())
    assert low < share < high
    assert high - low == pytest.approx(expected, rel=WIDTH_RTOL)


def test_bootstrap_resamples_trajectories_not_samples():
    """Whole paths in or out of the DCZ: the width follows the number of paths."""
    trajectories, per_path, q = 300, 60, 0.3
    inside = _rng(2).random(trajectories) < q
    hits = np.where(inside, per_path, 0)[:, None]
    counts = np.full((trajectories, 1), per_path)
    low, high = bootstrap_share_interval(hits, counts, _rng())[0]
    share = inside.mean()
    expected = 2 * Z_95 * np.sqrt(share * (1 - share) / trajectories)
    assert high - low == pytest.approx(expected, rel=WIDTH_RTOL)


def test_bootstrap_edge_cases_and_seeding():
    counts = np.full((50, 2), 10)
    hits = np.column_stack([np.full(50, 3), np.zeros(50)])
    interval = bootstrap_share_interval(hits, counts, _rng())
    np.testing.assert_allclose(interval, [[0.3, 0.3], [0.0, 0.0]])
    assert np.isnan(bootstrap_share_interval(hits[:1], counts[:1], _rng())).all()
    varied = _rng(3).integers(0, 10, size=(50, 2))
    again = bootstrap_share_interval(varied, counts, _rng(9))
    np.testing.assert_array_equal(again, bootstrap_share_interval(varied, counts, _rng(9)))


def _hand_made() -> ResultDir:
    """Three trajectories, one method, SNR values chosen so every statistic is easy by hand.

    Trajectory 2 stagnated: its samples (and NaN metrics) must not be pooled.
    """
    snr_0 = np.array([-2.0, 1.0, 3.0, 5.0])  # 1 of 4 in the DCZ (<= 0 dB)
    snr_1 = np.array([-1.0, 0.0, 10.0, 12.0, 14.0, 20.0])  # 2 of 6
    snr_2 = np.array([-9.0, -8.0, np.nan])  # a failed path: never pooled
    samples = pd.DataFrame(
        {
            "trajectory_id": [0] * 4 + [1] * 6 + [2] * 3,
            "method": "aware",
            "snr_db": np.concatenate([snr_0, snr_1, snr_2]),
        }
    )
    samples["in_dcz"] = samples["snr_db"] <= 0.0
    trajectories = pd.DataFrame(
        {
            "trajectory_id": [0, 1, 2],
            "method": "aware",
            "status": ["reached", "reached", "stagnated"],
            "length_m": [2.0, 7.0, np.nan],
            "dcz_fraction": [0.25, 2 / 6, np.nan],
            "n_samples": [4, 6, 3],
        }
    )
    manifest = {"seed": 3, "config": {"planner": {"dcz_threshold_db": 0.0}}}
    return ResultDir(Path("."), "montecarlo", manifest, trajectories, samples)


def test_statistics_by_hand_pool_reached_paths_only():
    result = _hand_made()
    row = method_statistics(result).iloc[0]
    reached = np.concatenate([[-2.0, 1.0, 3.0, 5.0], [-1.0, 0.0, 10.0, 12.0, 14.0, 20.0]])
    assert row["dcz_share"] == pytest.approx(3 / 10)
    assert row["mean_snr_db"] == pytest.approx(reached.mean())
    assert row["median_snr_db"] == pytest.approx(4.0)  # middle of 3.0 and 5.0
    assert row["p10_snr_db"] == pytest.approx(np.percentile(reached, 10))
    assert row["mean_path_dcz"] == pytest.approx((0.25 + 2 / 6) / 2)
    assert row["reached"] == 2 and row["trajectories"] == 3
    assert row["reached_share"] == pytest.approx(2 / 3)
    assert row["status_counts"] == "reached 2, stagnated 1"
    assert row["samples"] == 10
    assert row["mean_length_m"] == pytest.approx(4.5)  # the stagnated path does not count
    assert row["dcz_low"] <= row["dcz_share"] <= row["dcz_high"]
    assert pooled_from_trajectories(result.trajectories)["aware"] == pytest.approx(0.3)


def test_a_method_without_reached_paths_has_no_statistics():
    result = _hand_made()
    failed = result.trajectories.assign(status="max_steps", dcz_fraction=np.nan)
    row = method_statistics(
        ResultDir(Path("."), "montecarlo", result.manifest, failed, result.samples)
    ).iloc[0]
    assert row["reached"] == 0 and row["samples"] == 0
    assert np.isnan(row["dcz_share"]) and np.isnan(row["mean_snr_db"])
    assert row["status_counts"] == "max_steps 3"
    assert np.isnan(pooled_from_trajectories(failed)["aware"])


def test_pooled_share_from_either_table_agrees(mc_dir):
    result = load_result_dir(mc_dir)
    stats = method_statistics(result).set_index("method")
    pooled = pooled_from_trajectories(result.trajectories)
    np.testing.assert_allclose(stats.loc[pooled.index, "dcz_share"], pooled, rtol=1e-12)
    assert (stats["trajectories"] == 40).all()


def test_plot_montecarlo_dir(mc_dir):
    result = CliRunner().invoke(app, ["plot", str(mc_dir)])
    assert result.exit_code == 0, result.output
    for name in ("snr_distribution", "paired"):
        for suffix in (".pdf", ".png"):
            assert (mc_dir / "figures" / f"{name}{suffix}").stat().st_size > 10_000
    report = (mc_dir / "report.md").read_text()
    stats = method_statistics(load_result_dir(mc_dir)).set_index("method")
    for method in ("blind", "blind_zf", "aware", "aware_zf"):
        assert f"| {method} |" in report and method in result.output
        assert f"{100 * stats.loc[method, 'dcz_share']:.1f} %" in report
    assert "seed 11" in report
    # a user's room is compared with itself, never with the paper's numbers
    assert "paper" not in report.lower() and "paper" not in result.output.lower()
    assert "| aware vs blind |" in report and "| aware_zf vs blind_zf |" in report
    assert "### Worst pairs of aware against blind" in report
    assert f"hpfcan solve {mc_dir / 'config.yaml'} --trajectory " in report
    assert "aware vs blind:" in result.output and "--trajectory" in result.output


def test_plot_figure_formats(tmp_path):
    copy = tmp_path / "mc"  # a fresh study: a plotted folder's seal lists its figures
    run_montecarlo(tiny_config(trajectories=8), copy, progress=False)
    assert CliRunner().invoke(app, ["plot", str(copy), "--figures", "none"]).exit_code == 0
    assert not (copy / "figures").exists() and (copy / "report.md").is_file()
    assert CliRunner().invoke(app, ["plot", str(copy), "--figures", "png"]).exit_code == 0
    assert sorted(p.suffix for p in (copy / "figures").iterdir()) == [".png", ".png"]
    bad = CliRunner().invoke(app, ["plot", str(copy), "--figures", "gif"])
    assert bad.exit_code != 0 and "gif" in bad.output and "Traceback" not in bad.output


def test_plot_solve_dir(tmp_path):
    out = tmp_path / "solve"
    run_solve(tiny_config(), out, figures=False)
    result = CliRunner().invoke(app, ["plot", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "figures" / "snr_distribution.png").is_file()
    report = (out / "report.md").read_text()
    assert "1 trajectory," in report and "n/a (one trajectory)" in report
    summary = pd.read_parquet(out / "summary.parquet").set_index("method")
    stats = method_statistics(load_result_dir(out)).set_index("method")
    np.testing.assert_allclose(stats["dcz_share"], summary.loc[stats.index, "dcz_fraction"])


def test_plot_refuses_unfinished_and_foreign_dirs(tmp_path):
    runner = CliRunner()
    unfinished = tmp_path / "unfinished"
    (unfinished / "chunks").mkdir(parents=True)
    result = runner.invoke(app, ["plot", str(unfinished)])
    assert result.exit_code == 1 and "--resume" in result.output
    assert "Traceback" not in result.output
    result = runner.invoke(app, ["plot", str(tmp_path / "nowhere")])
    assert result.exit_code == 1 and "no such directory" in result.output
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "manifest.json").write_text(json.dumps({"job": "paper-study"}))
    with pytest.raises(ResultsError, match="not 'paper-study'"):
        load_result_dir(foreign)
