"""`hpfcan calibrate`: the spread estimators on known cases, the outputs and their contract."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.radio.models.winner.calibration import (
    INPUT_COLUMNS,
    MEASURED_COLUMNS,
    circular_angle_spread_deg,
    draw_calibration,
    moment_k_factor,
)
from hpfcan.radio.models.winner.drop import wrap_deg

#: closed-form cases are exact up to rounding
EXACT = 1e-9


def _brute_force_spread(angles, power, step=0.05):
    """TR 25.996 Annex A by a dense scan of the shift Delta."""
    best = np.inf
    for delta in np.arange(0.0, 360.0, step):
        shifted = wrap_deg(angles + delta)
        mu = np.sum(power * shifted) / power.sum()
        centred = wrap_deg(shifted - mu)
        best = min(best, np.sqrt(np.sum(power * centred**2) / power.sum()))
    return best


def test_circular_angle_spread_known_cases():
    cases = np.array([[10.0, -10.0], [170.0, -170.0], [5.0, 5.0], [0.0, 90.0]])
    np.testing.assert_allclose(
        circular_angle_spread_deg(cases, np.ones((4, 2))), [10, 10, 0, 45], atol=EXACT
    )


def test_circular_angle_spread_equals_a_dense_scan():
    rng = np.random.default_rng(2)
    angles = rng.uniform(-180, 180, (6, 25))
    power = rng.random((6, 25)) ** 3
    fast = circular_angle_spread_deg(angles, power)
    # the scanned minimum is attained on intervals wider than the 0.05 deg step here
    np.testing.assert_allclose(
        fast, [_brute_force_spread(a, p) for a, p in zip(angles, power, strict=True)], atol=1e-6
    )


def test_moment_k_factor_of_one_dominant_path():
    power = np.array([5.0, *np.full(1000, 1e-3)])  # K = 5 with a diffuse part of 1000 rays
    assert moment_k_factor(power) == pytest.approx(5.0, rel=1e-3)
    assert moment_k_factor(np.full(400, 1.0)) == pytest.approx(1 / 19, rel=1e-9)


def test_drops_do_not_depend_on_the_batch():
    many = draw_calibration("los", 12, seed=5)
    few = draw_calibration("los", 4, seed=5)
    pd.testing.assert_frame_equal(many.iloc[:4].reset_index(drop=True), few, check_exact=True)


@pytest.mark.parametrize("condition", ["los", "nlos"])
def test_calibrate_command_writes_its_contract(tmp_path, condition):
    out = tmp_path / condition
    result = CliRunner().invoke(
        app,
        ["calibrate", "--condition", condition, "--drops", "40", "--seed", "3", "--out", str(out)],
    )
    assert result.exit_code == 0, result.output
    frame = pd.read_parquet(out / "calibration.parquet")
    inputs = [c for c in INPUT_COLUMNS if condition == "los" or c != "k_db_input"]
    assert list(frame.columns) == [*inputs, *MEASURED_COLUMNS]
    assert len(frame) == 40
    report = (out / "calibration.md").read_text()
    table_mean = {"los": "-7.42", "nlos": "-7.60"}[condition]
    assert f"| log10 DS/s | {table_mean} |" in report
    for suffix in ("pdf", "png"):
        assert (out / "figures" / f"calibration-cdf.{suffix}").stat().st_size > 0


def test_calibrate_refuses_a_bad_condition(tmp_path):
    result = CliRunner().invoke(
        app, ["calibrate", "--condition", "foo", "--drops", "3", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "Traceback" not in result.output
