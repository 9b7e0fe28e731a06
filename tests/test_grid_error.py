"""The a-posteriori grid error of a path (:mod:`hpfcan.pipeline.grid_error`): the same planner
on the grid of twice the cell size, built from the h grid by 2 x 2 blocks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from hpfcan.errors import ConfigError
from hpfcan.output.tables import grid_notes, summary_frame
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.scenario.gallery import empty_room, scenario
from hpfcan.study.montecarlo import run_montecarlo
from tests.conftest import CONFIGS
from tests.montecarlo_scenarios import tiny_config

#: An off-axis pair in an empty 4 m x 3 m room (bearing 33 deg).
EMPTY_PAIR = ((0.55, 0.65), (3.35, 2.45))


def _empty(h: float, grid_error=True):
    start, goal = EMPTY_PAIR
    cfg = empty_room(
        size_m=(4.0, 3.0),
        resolution_m=h,
        start_m=start,
        goal_m=goal,
        planner={"grid_error": grid_error},
    )
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, start, goal)


@pytest.fixture(scope="module")
def empty_levels():
    return {h: _empty(h)[1] for h in (0.1, 0.05, 0.025, 0.0125)}


def test_blind_empty_room_estimate_is_small_first_order_and_bounds_the_error(empty_levels):
    """Blind, no obstacle: the estimate is below 2 cells, halves with the cell (first order),
    and bounds the distance to the path of the finest grid (the converged path's stand-in)."""
    finest = empty_levels[0.0125].planners["blind"].trajectory.xy_m
    estimate = {h: r.planners["blind"].grid_error.distance_m for h, r in empty_levels.items()}
    for h in (0.1, 0.05, 0.025):
        assert 0 < estimate[h] < 2 * h
        assert 1.7 < estimate[h] / estimate[h / 2] < 2.4
        path = empty_levels[h].planners["blind"].trajectory.xy_m
        assert hausdorff_m(path, finest) <= estimate[h]


def test_grid_sensitive_route_has_a_large_estimate_that_covers_the_finer_grid():
    """paper-winner pair 11 of the grid study: the aware path passes 0.10 m from an obstacle
    and fans out where |grad phi| falls 60-fold, so it moves 0.6 m from 0.05 to 0.025 m
    cells. Its estimate is many cells and, with the route spread and 2 cells, holds the 0.025
    m path; the blind path of the same pair stays within 2 cells and gets no note."""
    start, goal = (1.36098179, 8.15504763), (1.06942461, 5.82988721)
    base = load_config(CONFIGS / "paper-winner.yaml").to_dict()
    paths = {}
    for h, switch in ((0.05, True), (0.025, False)):
        data = {**base, "workspace": {**base["workspace"], "resolution_m": h}}
        data["planner"] = {**data["planner"], "grid_error": switch}
        ctx = build_context(parse_config(data))
        paths[h] = (ctx, solve_pair(ctx, start, goal))
    ctx, pair = paths[0.05]
    aware, blind = pair.planners["aware"], pair.planners["blind"]
    finer = paths[0.025][1].planners["aware"].trajectory.xy_m
    moved = hausdorff_m(aware.trajectory.xy_m, finer)
    assert moved > 10 * 0.05
    assert aware.grid_error.distance_m > 10 * 0.05
    assert moved <= aware.grid_error.distance_m + aware.route_spread_m + 2 * 0.05
    assert blind.grid_error.distance_m < 2 * 0.05
    notes = grid_notes(ctx, pair)
    assert len(notes) == 1 and notes[0].startswith("grid: the aware path moves up to")
    assert np.isnan(paths[0.025][1].planners["aware"].grid_error.distance_m)


def test_the_2h_grid_of_a_raster_map_follows_the_block_rules(tmp_path):
    """A robot map: a 2h cell is free exactly when its four cells are (one region here), and
    its aware conductivity is the geometric mean of theirs (ln gamma averaged)."""
    pixels = np.full((8, 12), 254, dtype=np.uint8)
    pixels[2:6, 5] = 0  # a wall one map cell (0.25 m) thick, 5 planning cells at 0.05 m
    pixels[6, 2:4] = 0
    from PIL import Image

    Image.fromarray(pixels, mode="L").save(tmp_path / "floor.pgm")
    (tmp_path / "floor.yaml").write_text(
        "image: floor.pgm\nresolution: 0.25\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    (tmp_path / "scenario.yaml").write_text(
        "workspace: {map: floor.yaml, resolution_m: 0.125}\n"
        "base_station: {position_m: [0.3, 0.1]}\n"
        "agent: {start_m: [0.3, 1.0], goal_m: [2.7, 1.0]}\n"
        "planner: {grid_error: true, inflation_m: 0.0}\n"
    )
    ctx = build_context(load_config(tmp_path / "scenario.yaml"))
    in_region = ctx.workspace.region == ctx.region_label
    ny, nx = in_region.shape
    coarse = ctx.coarse
    assert coarse.resolution_m == pytest.approx(0.25)
    assert coarse.in_region.shape == (ny // 2, nx // 2)
    gamma = ctx.operators["aware"].gamma
    aware = coarse.operators["aware"].gamma
    for j in range(ny // 2):
        for i in range(nx // 2):
            block = in_region[2 * j : 2 * j + 2, 2 * i : 2 * i + 2]
            assert coarse.in_region[j, i] == block.all()
            if block.all():
                cells = gamma[2 * j : 2 * j + 2, 2 * i : 2 * i + 2]
                assert aware[j, i] == pytest.approx(np.prod(cells) ** 0.25, rel=1e-12)
    assert not coarse.in_region.all() and coarse.in_region.any()
    assert np.isfinite(
        solve_pair(ctx, (0.3, 1.0), (2.7, 1.0)).planners["aware"].grid_error.distance_m
    )


def test_a_start_in_a_blocked_2h_cell_and_an_odd_grid_give_nan_with_the_reason():
    """The start's 2 x 2 block holds a blocked cell: no estimate, and the note says why; on
    a grid of 41 columns the last one lies outside the 2h grid."""
    post = {"shape": "rectangle", "min_m": [0.41, 0.41], "max_m": [0.49, 1.0], "loss_db": 3}
    cfg = scenario(
        size_m=(4.1, 3.0),
        resolution_m=0.1,
        obstacles=[post],
        start_m=(0.55, 0.55),
        goal_m=(4.05, 2.45),
        planner={"grid_error": True},
    )
    ctx = build_context(cfg)
    assert ctx.coarse.in_region.shape == (15, 20)
    pair = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    for result in pair.planners.values():
        assert result.trajectory.reached
        assert np.isnan(result.grid_error.distance_m)
        assert "the start (0.55, 0.55) lies in a cell of the 0.2 m grid" in result.grid_error.reason
    assert all(note.startswith("grid: no grid error estimate") for note in grid_notes(ctx, pair))
    # the same start with the goal in the left-out column, from a free 2h cell
    pair = solve_pair(ctx, (0.7, 0.7), (4.05, 2.45))
    assert "the goal (4.05, 2.45)" in pair.planners["blind"].grid_error.reason
    pair = solve_pair(ctx, (0.7, 0.7), (3.5, 2.45))
    assert np.isfinite(pair.planners["blind"].grid_error.distance_m)


def test_the_switch_adds_the_column_and_changes_no_other():
    """On or off, every other summary column is identical; off, the column is NaN and no 2h
    grid is built."""
    on_ctx, on = _empty(0.1, True)
    off_ctx, off = _empty(0.1, False)
    assert off_ctx.coarse is None and on_ctx.coarse is not None
    on_frame, off_frame = summary_frame(on), summary_frame(off)
    assert list(on_frame.columns)[-1] == "grid_error_m"
    assert off_frame["grid_error_m"].isna().all()
    assert on_frame.loc[on_frame["method"].isin(["blind", "aware"]), "grid_error_m"].notna().all()
    others = [c for c in on_frame.columns if c != "grid_error_m"]
    pd.testing.assert_frame_equal(on_frame[others], off_frame[others])
    assert grid_notes(off_ctx, off) == []


@pytest.mark.parametrize(("setting", "estimated"), [("auto", False), (True, True)])
def test_montecarlo_column_is_last_and_follows_the_switch(tmp_path, setting, estimated):
    """`hpfcan montecarlo` leaves the estimate off under auto (its cost) and computes it with
    true; the column comes last in the trajectory table."""
    data = tiny_config(trajectories=6, chunk_size=3).to_dict()
    data["planner"] = {**data["planner"], "grid_error": setting}
    run_montecarlo(parse_config(data), tmp_path / "mc", progress=False)
    table = pd.read_parquet(tmp_path / "mc" / "trajectories.parquet")
    assert table.columns[-1] == "grid_error_m"
    planned = table[table["method"].isin(["blind", "aware"]) & (table["status"] == "reached")]
    assert len(planned) > 0
    assert planned["grid_error_m"].notna().all() == estimated
    assert planned["grid_error_m"].isna().all() != estimated


@pytest.mark.parametrize("value", ["maybe", "yes", 1, None])
def test_a_bad_switch_is_one_clear_error(smoke_data, value):
    smoke_data["planner"] = {"grid_error": value}
    with pytest.raises(ConfigError) as err:
        parse_config(yaml.safe_load(yaml.safe_dump(smoke_data)), source="s.yaml")
    lines = str(err.value).splitlines()
    assert len(lines) == 2
    assert lines[1].startswith("  planner.grid_error: ")
    assert "give auto (on for hpfcan solve, off for hpfcan montecarlo), true or false" in lines[1]
