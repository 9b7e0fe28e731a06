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
    # nothing is derived from the scenario's obstacles for an outside map
    assert ch.los is None and ch.walls is None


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


# --- issue 10: imported maps are scored as given ----------------------------------------------


def _lattice_table(spacing=0.2, size=(4.0, 3.0)):
    """A multipath-like map: seeded random SNR (3 dB spread) on a lattice from 0 to the walls."""
    xs = np.arange(0.0, size[0] + 1e-9, spacing)
    ys = np.arange(0.0, size[1] + 1e-9, spacing)
    xx, yy = np.meshgrid(xs, ys)
    rng = np.random.default_rng(20161)
    snr = 15.0 + 3.0 * rng.standard_normal(xx.shape)
    return pd.DataFrame({"x_m": xx.ravel(), "y_m": yy.ravel(), "snr_db": snr.ravel()})


def _file_context(tmp_path, frame, name="map.csv", **kwargs):
    frame.to_csv(tmp_path / name, index=False)
    return build_context(load_config(_write_scenario(tmp_path, model="file", path=name, **kwargs)))


def test_paths_read_the_map_at_its_own_points_not_a_resampled_copy(tmp_path):
    # issue 10: cell centres half a cell off a 0.2 m lattice average 4 points each, the spread
    # fell from 3 dB to 1.4 dB and the minimum along paths was 2 dB optimistic
    frame = _lattice_table()
    ctx = _file_context(tmp_path, frame, resolution=0.2)
    points = frame[["x_m", "y_m"]].to_numpy()
    np.testing.assert_allclose(ctx.channel.sample_snr_db(points), frame["snr_db"], atol=EXACT)
    # between two points: linear in dB along the lattice edge
    mid = 0.5 * (points[0] + points[1])
    expected = 0.5 * (frame["snr_db"][0] + frame["snr_db"][1])
    assert ctx.channel.sample_snr_db(mid[None, :])[0] == pytest.approx(expected, abs=EXACT)
    # the planner's resampled copy is the smoothed one
    assert np.std(ctx.channel.snr_db) < 0.7 * np.std(frame["snr_db"])


def test_a_planning_grid_coarser_than_the_map_is_warned_about(tmp_path):
    from hpfcan.radio.models.file import ChannelResamplingWarning

    with pytest.warns(ChannelResamplingWarning, match=r"coarser than the map's point spacing"):
        _file_context(tmp_path, _lattice_table(spacing=0.1), resolution=0.2)


def test_a_descending_axis_in_an_npz_is_read_correctly(tmp_path):
    cfg, source = _source_map()
    source.save(tmp_path / "forward.npz")
    with np.load(tmp_path / "forward.npz") as data:
        flipped = {k: data[k] for k in data.files}
    flipped["x_m"] = flipped["x_m"][::-1]
    for name, value in flipped.items():
        if name != "x_m" and np.ndim(value) >= 2:
            flipped[name] = value[:, ::-1]
    np.savez(tmp_path / "flipped.npz", **flipped)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="flipped.npz"))
    ch = compute_channel_map(cfg, build_workspace(cfg.workspace))
    np.testing.assert_allclose(ch.snr_db, source.snr_db, atol=EXACT)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        ([(1.0, 1.0)], "has 1 point"),
        ([(1.0, 1.0), (2.0, 2.0)], "has 2 point"),
        ([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0), (4.0, 4.0)], "on one line"),
    ],
)
def test_too_few_or_collinear_points_are_a_clear_error(tmp_path, points, message):
    frame = pd.DataFrame(points, columns=["x_m", "y_m"]).assign(snr_db=10.0)
    frame.to_csv(tmp_path / "few.csv", index=False)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="few.csv"))
    with pytest.raises(ConfigError, match=message):
        compute_channel_map(cfg, build_workspace(cfg.workspace))


def _bad_tables():
    """Tables `solve` refuses (issue 10: `validate` passed them all)."""
    _, source = _source_map()
    full = _table(source, with_h=True)
    nan_row = full.copy()
    nan_row.loc[17, "snr_db"] = np.nan
    inf_h = full.copy()
    inf_h.loc[5, "h1_re"] = np.inf
    dead_h0 = full.copy()
    dead_h0.loc[9, ["h0_re", "h0_im"]] = 0.0
    dup_and_hole = full.copy()
    dup_and_hole.loc[40, ["x_m", "y_m"]] = dup_and_hole.loc[41, ["x_m", "y_m"]].to_numpy()
    partial = full[full["y_m"] < 2.4]
    return {
        "nan": (nan_row, "snr_db is NaN or infinite in data row 18"),
        "inf": (inf_h, "h1_re is NaN or infinite in data row 6"),
        "h0": (dead_h0, r"h0 \(the reference antenna\) is 0 in data row 10"),
        "duplicate": (dup_and_hole, r"appear in more than one row"),
        "coverage": (partial, r"of the workspace .* lies outside it"),
    }


@pytest.mark.parametrize("case", ["nan", "inf", "h0", "duplicate", "coverage"])
def test_validate_reads_the_map_and_refuses_what_solve_would(tmp_path, case):
    frame, message = _bad_tables()[case]
    frame.to_csv(tmp_path / "bad.csv", index=False)
    scenario = _write_scenario(tmp_path, model="file", path="bad.csv")
    result = CliRunner().invoke(app, ["validate", str(scenario)])
    assert result.exit_code == 1
    assert "Traceback" not in result.output
    assert "bad.csv" in result.output
    assert len([line for line in result.output.splitlines() if line.startswith("error:")]) == 1
    import re

    assert re.search(message, result.output), result.output


def test_a_lattice_with_a_missing_point_is_refused(tmp_path):
    frame = _lattice_table().drop(index=[30])
    frame.to_csv(tmp_path / "hole.csv", index=False)
    cfg = load_config(_write_scenario(tmp_path, model="file", path="hole.csv"))
    with pytest.raises(ConfigError, match=r"lattice with 1 point\(s\) missing"):
        compute_channel_map(cfg, build_workspace(cfg.workspace))


def test_validate_reports_an_outside_map_without_obstacle_data(tmp_path):
    _lattice_table(spacing=0.1).to_csv(tmp_path / "map.csv", index=False)
    scenario = _write_scenario(tmp_path, model="file", path="map.csv")
    result = CliRunner().invoke(app, ["validate", str(scenario)])
    assert result.exit_code == 0, result.output
    assert "an outside map (no LOS or wall data)" in result.output
    assert "NLOS" not in result.output
    assert "% of the free cells at or below it" in result.output
    assert "methods blind_zf, aware_zf skipped" in result.output


def test_the_conductivity_floor_share_is_reported_and_auto_follows_the_map(tmp_path):
    # issue 10: shifting a map (and eps_D) by -40 dB floored 77 % of the cells silently and
    # made the aware path worse than the blind one
    frame = _lattice_table(spacing=0.1)
    ctx = _file_context(tmp_path, frame, name="map.csv")
    # best cell at -25 dB: most cells under the -30 dB floor, the best ones still above it (a
    # floor above the whole map is refused, see test_potential)
    shifted = frame.assign(snr_db=frame["snr_db"] - frame["snr_db"].max() - 25.0)
    low = _file_context(tmp_path, shifted, name="low.csv")
    assert ctx.floor_share == 0.0 and not any("floor" in n for n in ctx.notes())
    assert low.floor_share > 0.05
    assert any(n.startswith("warning:") and "conductivity floor" in n for n in low.notes())
    auto_cfg = low.cfg.model_copy(
        update={"planner": low.cfg.planner.model_copy(update={"gamma_floor_db": "auto"})}
    )
    auto = build_context(auto_cfg, channel=low.channel)
    # 60 dB under the best cell is below the map's minimum here: the floor is the minimum
    assert auto.gamma_floor_db == pytest.approx(low.channel.snr_db[~low.workspace.blocked].min())
    # the conductivity is defined up to a scale: the shifted map with the auto floor plans
    # exactly like the original
    np.testing.assert_allclose(
        auto.operators["aware"].gamma / auto.operators["aware"].gamma.max(),
        ctx.operators["aware"].gamma / ctx.operators["aware"].gamma.max(),
        rtol=1e-9,
    )


def test_scattered_points_are_read_at_their_own_triangulation(tmp_path):
    rng = np.random.default_rng(77)
    inner = rng.uniform([0.0, 0.0], [4.0, 3.0], size=(150, 2))
    corners = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0], [4.0, 3.0]])
    points = np.vstack([corners, inner])
    frame = pd.DataFrame(points, columns=["x_m", "y_m"]).assign(
        snr_db=10.0 + 3.0 * rng.standard_normal(len(points))
    )
    ctx = _file_context(tmp_path, frame, name="scattered.csv")
    np.testing.assert_allclose(ctx.channel.sample_snr_db(points), frame["snr_db"], atol=EXACT)
