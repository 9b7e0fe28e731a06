"""The opt-in methods aware_robot and geodesic in solve_pair and the `hpfcan solve` outputs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.methods import EXTRA_METHODS
from hpfcan.pipeline import METHODS, build_context, solve_pair
from hpfcan.robot.simulate import ROBOT_COLUMNS
from hpfcan.scenario.config import load_config
from hpfcan.study.solve import run_solve

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.fixture(scope="module")
def smoke():
    cfg = load_config(CONFIGS / "smoke.yaml")
    return cfg, build_context(cfg)


def test_extra_methods_are_opt_in_and_leave_the_base_rows_alone(smoke):
    cfg, ctx = smoke
    base = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    full = solve_pair(
        ctx, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("aware_robot", "geodesic")
    )
    assert set(base.methods) == set(METHODS) and base.extras == {}
    assert set(full.methods) == set(METHODS) | {"aware_robot", "geodesic"}
    for method in METHODS:
        assert full.methods[method].metrics == base.methods[method].metrics
    robot = full.methods["aware_robot"]
    np.testing.assert_allclose(robot.xy_m[0], cfg.agent.start_m)
    assert robot.status == full.extras["aware_robot"].status == "reached"
    assert robot.start_angle_deg == full.methods["aware"].start_angle_deg
    assert np.isnan(full.methods["geodesic"].rho_start)


def test_unknown_extra_method_is_refused(smoke):
    cfg, ctx = smoke
    with pytest.raises(ValueError, match="unknown extra methods"):
        solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m, extra_methods=("teleport",))


def test_solve_writes_robot_table_rows_and_figures(tmp_path):
    out = tmp_path / "solve"
    result = CliRunner().invoke(app, ["solve", str(CONFIGS / "smoke.yaml"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "aware_robot" in result.output and "geodesic" in result.output
    assert "robot reached" in result.output
    summary = pd.read_parquet(out / "summary.parquet")
    rows = summary.set_index("method")
    assert {"aware_robot", "geodesic"} <= set(rows.index)
    assert rows.loc["geodesic", "upsilon"] <= rows.loc["aware", "upsilon"]
    samples = pd.read_parquet(out / "samples.parquet")
    assert {"aware_robot", "geodesic"} <= set(samples["method"])
    robot = pd.read_parquet(out / "robot.parquet")
    assert robot.columns.tolist() == list(ROBOT_COLUMNS)
    assert robot["t_s"].is_monotonic_increasing and robot["v_m_s"].iloc[-1] == 0.0
    for name in ("robot", "geodesic"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"]["aware_robot"] == "reached"
    assert manifest["robot"]["control_period_s"] == pytest.approx(0.02)
    # no warnings; the aware route's spread on S (0.25 m at 0.1 m cells) is a note of its own
    assert [note for note in manifest["notes"] if not note.startswith("spread: ")] == []


def test_solve_skips_an_unavailable_extra_method_with_a_note(tmp_path, monkeypatch):
    geodesic = EXTRA_METHODS["geodesic"]
    unavailable = dataclasses.replace(geodesic, available=lambda: False)
    monkeypatch.setitem(EXTRA_METHODS, "geodesic", unavailable)
    outcome = run_solve(load_config(CONFIGS / "smoke.yaml"), tmp_path / "solve", figures=False)
    assert "geodesic" not in set(outcome.summary["method"])
    assert "aware_robot" in set(outcome.summary["method"])
    # the smoke pair's aware route spread (0.25 m at 0.1 m cells) follows as its own note
    assert [note for note in outcome.notes if not note.startswith("spread: ")] == [
        "method geodesic skipped: its optional dependencies are not installed",
    ]
