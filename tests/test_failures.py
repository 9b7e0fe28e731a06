"""A path that did not reach the goal is a failure: NaN metrics, a note, never drawn or pooled.

Issue 10 measured a stagnated geodesic of length 0 (one sample at the goal) reported as the best
method (mean SNR 23.35 dB, DCZ share 0) and pooled into the Monte-Carlo statistics. Here a
robot too wide for the room's gaps stalls: a real failure of an extra method, end to end.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.pipeline import METRIC_COLUMNS, build_context, method_result
from hpfcan.scenario.config import load_config_text
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import load_result_dir, method_statistics
from tests.montecarlo_scenarios import TINY_SCENARIO

#: The tiny room with a robot of 0.26 m radius: it cannot pass the 0.4 m and 0.5 m gaps beside
#: the wall, so it stalls on the pairs that need them; the planners, told to plan for a point
#: (planner.inflation_m: 0), reach every goal.
FAT_ROBOT = {
    **TINY_SCENARIO,
    "planner": {**TINY_SCENARIO.get("planner", {}), "inflation_m": 0.0},
    "robot": {"radius_m": 0.26},
}


def _write(path, data):
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_a_path_that_did_not_arrive_has_nan_metrics_and_no_samples():
    cfg = load_config_text(yaml.safe_dump(TINY_SCENARIO))
    ctx = build_context(cfg)
    xy = np.array([[0.3, 1.0], [1.0, 1.0]])
    failed = method_result(ctx, "aware", "aware", "reference", "stagnated", xy, 1.0, 0.0)
    assert failed.status == "stagnated"
    assert all(np.isnan(failed.metrics[name]) for name in METRIC_COLUMNS)
    assert failed.s_m.size == failed.snr_db.size == failed.in_dcz.size == 0
    arrived = method_result(ctx, "aware", "aware", "reference", "reached", xy, 1.0, 0.0)
    assert arrived.metrics["length_m"] == pytest.approx(0.7)
    assert np.isfinite(arrived.metrics["mean_snr_db"])


def test_solve_notes_a_failed_method_and_writes_no_samples_for_it(tmp_path):
    config = _write(tmp_path / "fat.yaml", FAT_ROBOT)
    out = tmp_path / "solve"
    result = CliRunner().invoke(app, ["solve", str(config), "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = pd.read_parquet(out / "summary.parquet").set_index("method")
    status = summary.loc["aware_robot", "status"]
    assert status == "stalled"
    assert summary.loc["aware_robot", list(METRIC_COLUMNS)].isna().all()
    assert summary.loc["aware_robot", "n_samples"] == 0
    assert summary.loc["aware", "status"] == "reached"
    samples = pd.read_parquet(out / "samples.parquet")
    assert "aware_robot" not in set(samples["method"])
    note = "method aware_robot: stalled, did not reach the goal"
    assert note in result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert any(n.startswith(note) for n in manifest["notes"])


def test_pooled_statistics_leave_failed_paths_out_and_count_them(tmp_path):
    data = {
        **FAT_ROBOT,
        "montecarlo": {**FAT_ROBOT["montecarlo"], "extra_methods": ["aware_robot"]},
    }
    cfg = load_config_text(yaml.safe_dump(data))
    outcome = run_montecarlo(cfg, tmp_path / "mc", progress=False)
    table = outcome.trajectories
    robot = table[table["method"] == "aware_robot"]
    stalled = robot["status"] != "reached"
    assert 0 < stalled.sum() < len(robot)
    assert robot.loc[stalled, "dcz_fraction"].isna().all()
    assert (robot.loc[stalled, "n_samples"] == 0).all()
    notes = outcome.manifest["notes"]
    assert any(
        n.startswith(f"method aware_robot: {stalled.sum()} of {len(robot)} paths") for n in notes
    )
    stats = method_statistics(load_result_dir(tmp_path / "mc")).set_index("method")
    row = stats.loc["aware_robot"]
    assert f"reached {int((~stalled).sum())}" in row["status_counts"]
    # the pooled share is over the samples of the arrived paths only
    arrived = robot[~stalled]
    pooled = (arrived["dcz_fraction"] * arrived["n_samples"]).sum() / arrived["n_samples"].sum()
    assert row["dcz_share"] == pytest.approx(pooled, abs=1e-12)
    assert row["mean_path_dcz"] == pytest.approx(arrived["dcz_fraction"].mean())
