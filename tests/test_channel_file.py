"""`channel: {model: file}`: outside maps from a channel.npz or a CSV/parquet table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ConfigError
from hpfcan.pipeline import build_context
from hpfcan.radio.channel import compute_channel_map
from hpfcan.scenario.config import load_config, load_config_text
from hpfcan.scenario.workspace import build_workspace

#: a table on its own grid is reproduced exactly at shared points (linear interpolation)
EXACT = 1e-9


def _scenario_data(model="log_distance", resolution=0.1, **channel):
    return {
        "name": "file-test",
        "workspace": {
            "size_m": [4.0, 3.0],
            "resolution_m": resolution,
            "obstacles": [{"shape": "rectangle", "min_m": [1.6, 0.8], "max_m": [2.0, 2.2]}],
        },
        "base_station": {"position_m": [2.0, 0.0], "antennas": 4},
        "channel": {"model": model, **channel},
        "agent": {"start_m": [0.5, 2.5], "goal_m": [3.5, 2.5]},
    }


def _write_scenario(folder, **kwargs):
    path = folder / "scenario.yaml"
    path.write_text(yaml.safe_dump(_scenario_data(**kwargs)))
    return path


def _source_map(resolution=0.1):
    cfg = load_config_text(yaml.safe_dump(_scenario_data(resolution=resolution)))
    return cfg, compute_channel_map(cfg, build_workspace(cfg.workspace))


def test_npz_written_by_hpfcan_is_reproduced(tmp_path):
    _, source = _source_map()
    source.save(tmp_path / "channel.npz")
    cfg = load_config(_write_scenario(tmp_path, model="file", path="channel.npz"))
    assert cfg.channel.path == str(tmp_path / "channel.npz")  # resolved against the scenario
    ch = compute_channel_map(cfg, build_workspace(cfg.workspace))
    np.testing.assert_allclose(ch.snr_db, source.snr_db, atol=EXACT)
    np.testing.assert_allclose(ch.h, source.h, atol=EXACT * np.abs(source.h).max())
    assert ch.has_zf
    np.testing.assert_array_equal(ch.los, source.los)


def _table(source, with_h):
    xx, yy = np.meshgrid(source.x_m, source.y_m)
    frame = pd.DataFrame(
        {
            "x_m": xx.ravel(),
            "y_m": yy.ravel(),
            "snr_db": source.snr_db.ravel(),
            "comment": "measured",
        }
    )
    if with_h:
        for s in range(source.h.shape[-1]):
            frame[f"h{s}_re"] = source.h[..., s].real.ravel()
            frame[f"h{s}_im"] = source.h[..., s].imag.ravel()
    return frame


def test_csv_table_on_a_coarser_grid_is_resampled_and_has_no_zf(tmp_path):
    _, source = _source_map(resolution=0.2)
    _table(source, with_h=False).to_csv(tmp_path / "map.csv", index=False)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="map.csv", resolution=0.1))
    ctx = build_context(cfg)
    assert not ctx.channel.has_zf
    assert ctx.methods() == ["blind", "aware"]
    assert np.all(np.isfinite(ctx.channel.snr_db))
    # every fine cell centre lies between coarse centres (or within one spacing of the wall):
    # its value is within the range of the surrounding coarse values
    assert ctx.channel.snr_db.max() <= source.snr_db.max() + EXACT
    assert ctx.channel.snr_db.min() >= source.snr_db.min() - EXACT


def test_parquet_table_with_antennas_gives_zf(tmp_path):
    _, source = _source_map()
    frame = _table(source, with_h=True)
    frame["snr_db"] += 3.0  # the SNR is taken as given, h only sets the ZF gain over it
    frame.to_parquet(tmp_path / "map.parquet")
    cfg = load_config(_write_scenario(tmp_path, model="file", path="map.parquet"))
    ch = compute_channel_map(cfg, build_workspace(cfg.workspace))
    np.testing.assert_allclose(ch.snr_db, source.snr_db + 3.0, atol=EXACT)
    np.testing.assert_allclose(ch.snr_zf_db, source.snr_zf_db + 3.0, atol=1e-6)


def test_table_that_misses_part_of_the_room_is_refused(tmp_path):
    _, source = _source_map()
    frame = _table(source, with_h=False)
    frame[frame["x_m"] < 2.5].to_csv(tmp_path / "half.csv", index=False)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="half.csv"))
    with pytest.raises(ConfigError, match=r"half.csv: the map covers x 0.05 .. 2.45 m"):
        compute_channel_map(cfg, build_workspace(cfg.workspace))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda f: f.drop(columns="snr_db"), "lacks the column"),
        (lambda f: f.drop(columns="h2_im"), "must come in pairs"),
        (lambda f: f.drop(columns=["h3_re", "h3_im"]), "has 3 antenna"),
    ],
)
def test_bad_tables_are_refused_with_a_clear_message(tmp_path, change, message):
    _, source = _source_map()
    change(_table(source, with_h=True)).to_csv(tmp_path / "bad.csv", index=False)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="bad.csv"))
    with pytest.raises(ConfigError, match=message):
        compute_channel_map(cfg, build_workspace(cfg.workspace))


def test_missing_file_and_missing_path_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="channel.path: .*nowhere.npz: no such file"):
        load_config(_write_scenario(tmp_path, model="file", path="nowhere.npz"))
    with pytest.raises(ConfigError, match="model: file needs the path"):
        load_config(_write_scenario(tmp_path, model="file"))
    with pytest.raises(ConfigError, match="only used with model: file"):
        load_config(_write_scenario(tmp_path, path="x.csv"))


def test_solve_on_a_table_without_antennas_reports_no_zf(tmp_path):
    _, source = _source_map()
    _table(source, with_h=False).to_csv(tmp_path / "map.csv", index=False)
    scenario = _write_scenario(tmp_path, model="file", path="map.csv")
    result = CliRunner().invoke(
        app, ["solve", str(scenario), "--out", str(tmp_path / "out"), "--no-figures"]
    )
    assert result.exit_code == 0, result.output
    summary = pd.read_parquet(tmp_path / "out" / "summary.parquet")
    assert sorted(summary["method"]) == ["aware", "aware_robot", "blind", "geodesic"]
