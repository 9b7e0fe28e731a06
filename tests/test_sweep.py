"""`hpfcan sweep`: one Monte-Carlo study per value, paired by a common seed, one table/figure."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from hpfcan.cli import app
from hpfcan.errors import ConfigError
from hpfcan.study.report import pooled_from_trajectories
from hpfcan.study.sweep import SWEEP_COLUMNS, parse_param, point_dir_name
from tests.conftest import CONFIGS

SMOKE = CONFIGS / "smoke.yaml"
KEY = "radio.noise_power_dbm"


@pytest.fixture(autouse=True)
def _warm_jit(monkeypatch):
    monkeypatch.setattr("hpfcan.planning.trajectory.jit_cache_is_warm", lambda: True)


def _sweep(runner, out, *extra, values="-80,-70"):
    args = ["sweep", str(SMOKE), "--param", f"{KEY}={values}", "--out", str(out)]
    return runner.invoke(app, [*args, "--trajectories", "6", "--workers", "1", *extra])


def _ok(result):
    assert result.exit_code == 0, result.output
    return result.output


def _clean_failure(result, *needles):
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    for needle in needles:
        assert needle in result.stderr, result.stderr


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """One small sweep of the noise power on the smoke room, shared by the tests below."""
    from typer.testing import CliRunner

    import hpfcan.planning.trajectory as trajectory

    saved, trajectory.jit_cache_is_warm = trajectory.jit_cache_is_warm, lambda: True
    try:
        out = tmp_path_factory.mktemp("sweep") / "noise"
        runner = CliRunner(env={"COLUMNS": "80", "NO_COLOR": "1"})
        output = _ok(_sweep(runner, out, "radio.tx_power_dbm=3", values="-80,-70,-60"))
    finally:
        trajectory.jit_cache_is_warm = saved
    return out, output


def test_one_study_per_value_in_its_own_folder(swept):
    out, _ = swept
    for value in ("-80", "-70", "-60"):
        study = out / f"{KEY}={value}"
        manifest = json.loads((study / "manifest.json").read_text())
        assert manifest["config"]["radio"]["noise_power_dbm"] == float(value)
        assert manifest["config"]["radio"]["tx_power_dbm"] == 3.0  # the other override too
        assert manifest["overrides"] == ["radio.tx_power_dbm=3", f"{KEY}={value}"]
        assert manifest["trajectories"] == 6


def test_common_random_numbers_make_the_values_paired(swept):
    """Same seed, same pairs; above the conductivity floor a uniform SNR shift leaves the
    harmonic field (and every path) unchanged, so mean SNR moves by exactly the noise step."""
    out, _ = swept
    tables = {v: pd.read_parquet(out / f"{KEY}={v}" / "trajectories.parquet") for v in (-80, -70)}
    pairs = ["trajectory_id", "method", "start_x_m", "start_y_m", "goal_x_m", "goal_y_m"]
    pd.testing.assert_frame_equal(tables[-80][pairs], tables[-70][pairs])
    np.testing.assert_allclose(tables[-80]["length_m"], tables[-70]["length_m"], rtol=1e-12)
    np.testing.assert_allclose(
        tables[-80]["mean_snr_db"] - tables[-70]["mean_snr_db"], 10.0, atol=1e-9
    )


def test_the_combined_table_matches_each_study(swept):
    out, _ = swept
    table = pd.read_parquet(out / "sweep.parquet")
    assert tuple(table.columns) == SWEEP_COLUMNS
    pd.testing.assert_frame_equal(
        table, pd.read_csv(out / "sweep.csv", dtype={"value": str}), check_dtype=False
    )
    assert list(dict.fromkeys(table["value"])) == ["-80", "-70", "-60"]
    np.testing.assert_array_equal(table["value_numeric"].unique(), [-80.0, -70.0, -60.0])
    for value, rows in table.groupby("value", sort=False):
        trajectories = pd.read_parquet(out / f"{KEY}={value}" / "trajectories.parquet")
        pooled = pooled_from_trajectories(trajectories)
        for row in rows.itertuples():
            paths = trajectories[trajectories["method"] == row.method]
            assert row.trajectories == len(paths) == 6
            assert row.reached == (paths["status"] == "reached").sum()
            assert row.dcz_share_pct == pytest.approx(100 * pooled[row.method], abs=1e-9)
            assert row.dcz_low_pct <= row.dcz_share_pct <= row.dcz_high_pct
            reached = paths[paths["status"] == "reached"]
            assert row.mean_upsilon == pytest.approx(reached["upsilon"].mean())
    markdown = (out / "sweep.md").read_text()
    assert f"| {KEY} | method |" in markdown and "DCZ [%]" in markdown


def test_console_table_fits_80_columns_and_the_figure_is_written(swept):
    out, output = swept
    assert all(len(line) <= 80 for line in output.splitlines() if str(out) not in line)
    assert "DCZ [%]" in output
    for suffix in ("png", "pdf"):
        assert (out / "figures" / f"sweep.{suffix}").stat().st_size > 1000
    with Image.open(out / "figures" / "sweep.png") as image:
        width, height = image.size
    assert width >= 1200 and height >= 400  # readable at print size (150 dpi, 10 in wide)


def test_resume_reuses_finished_studies_and_refuses_another_sweep(runner, tmp_path):
    out = tmp_path / "s"
    _ok(_sweep(runner, out))
    again = _ok(_sweep(runner, out, "--resume"))
    assert again.count("6 trajectories, 0 chunk(s) computed") == 2
    _clean_failure(_sweep(runner, out), "is not empty", "--resume")
    _clean_failure(_sweep(runner, out, "--resume", values="-80,-60"), "other values")
    _clean_failure(_sweep(runner, out, "--resume", "seed=3"), "other studies")


def test_bad_sweeps_are_refused_before_any_work(runner, tmp_path):
    out = tmp_path / "s"
    _clean_failure(_sweep(runner, out, values="-80,loud"), KEY, "command line")
    assert not out.exists()  # every value is checked before the first study
    two = ["--param", "seed=1,2"]
    _clean_failure(_sweep(runner, out, *two), "one key per sweep")
    _clean_failure(_sweep(runner, out, f"{KEY}=-90"), "given twice")


def test_parse_param_and_folder_names():
    assert parse_param("montecarlo.extra_methods=[geodesic],[geodesic,aware_robot]") == (
        "montecarlo.extra_methods",
        ["[geodesic]", "[geodesic,aware_robot]"],
    )
    for bad in ("seed", "seed=", "=1,2", "seed=1,,2", "seed=1,1"):
        with pytest.raises(ConfigError, match="--param"):
            parse_param(bad)
    assert point_dir_name("channel.path", "maps/a b.npz") == "channel.path=maps_a_b.npz"
