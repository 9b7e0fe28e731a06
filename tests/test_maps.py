"""Robot maps (``workspace: {map: floor.yaml}``): the map_server reading, blocked cells on
equal, finer and coarser planning grids, inflation, BS-ray wall crossings, clearances, errors,
and a solve whose paths keep off the map's cells.

The hand-checked map (6 x 4 pixels of 0.5 m, image rows top to bottom)::

    254 254 254 254 254 254      row 0 = iy 3 (top)
    254   0   0 254 205 254      row 1 = iy 2: occupied at ix 1, 2; unknown at ix 4
    254 254 254 254 205 254      row 2 = iy 1: unknown at ix 4
    254 254 254 254 254 254      row 3 = iy 0

With the default thresholds (occupied 0.65, free 0.196): 254 is free (p = 0.004), 0 occupied
(p = 1) and 205 unknown (p = 0.196, not below the free threshold).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hpfcan.errors import ConfigError
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.radio.channel import compute_channel_map
from hpfcan.radio.prediction import SiteKnowledge
from hpfcan.scenario.config import RectangleObstacle, load_config, parse_config
from hpfcan.scenario.geometry import box_distance, crossed_by_rays, segment_distance
from hpfcan.scenario.occupancy import load_map
from hpfcan.scenario.raster import RasterObstacles
from hpfcan.scenario.workspace import build_workspace
from hpfcan.study.tasks import input_digests, study_fingerprint

HAND = np.array(
    [
        [254, 254, 254, 254, 254, 254],
        [254, 0, 0, 254, 205, 254],
        [254, 254, 254, 254, 205, 254],
        [254, 254, 254, 254, 254, 254],
    ],
    dtype=np.uint8,
)
MAP_YAML = (
    "image: {image}\nresolution: {resolution}\norigin: [-1.0, 2.0, 0.0]\nnegate: {negate}\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
)


def _write_map(folder, pixels, name="floor", resolution=0.5, negate=0, extra="", mode="L"):
    image = f"{name}.pgm" if mode == "L" else f"{name}.png"
    Image.fromarray(pixels, mode=mode).save(folder / image)
    path = folder / f"{name}.yaml"
    path.write_text(MAP_YAML.format(image=image, resolution=resolution, negate=negate, extra=extra))
    return path


def _scenario(folder, map_name="floor.yaml", workspace_extra="", agent=None, bs=(0.25, 0.25)):
    start, goal = agent or ((0.25, 1.75), (2.75, 1.75))
    path = folder / "scenario.yaml"
    path.write_text(
        f"workspace: {{map: {map_name}{workspace_extra}}}\n"
        f"base_station: {{position_m: [{bs[0]}, {bs[1]}]}}\n"
        f"agent: {{start_m: [{start[0]}, {start[1]}], goal_m: [{goal[0]}, {goal[1]}]}}\n"
    )
    return path


def test_hand_map_cells_are_classified_as_map_server_does(tmp_path):
    occupancy = load_map(_write_map(tmp_path, HAND))
    assert occupancy.size_m == (3.0, 2.0)
    assert occupancy.origin_m == (-1.0, 2.0)
    occupied = np.zeros((4, 6), dtype=bool)
    occupied[2, 1:3] = True
    unknown = np.zeros((4, 6), dtype=bool)
    unknown[1:3, 4] = True
    np.testing.assert_array_equal(occupancy.occupied, occupied)
    np.testing.assert_array_equal(occupancy.unknown, unknown)
    np.testing.assert_allclose(occupancy.to_room([[-1.0, 2.0], [0.5, 3.0]]), [[0, 0], [1.5, 1]])
    # negate: p = shade, so 254 (p = 0.996) and 205 (p = 0.804) are occupied, 0 is free
    negated = load_map(_write_map(tmp_path, HAND, name="negated", negate=1))
    np.testing.assert_array_equal(negated.occupied, ~occupied)
    assert not negated.unknown.any()


def test_alpha_scale_and_raw_modes(tmp_path):
    # trinary averages alpha in: transparent near-white (254, 254, 254, 0) has shade 0.747,
    # p = 0.253: unknown; opaque white is free, opaque black occupied
    rgba = np.zeros((1, 4, 4), dtype=np.uint8)
    rgba[0, 0] = (254, 254, 254, 0)
    rgba[0, 1] = (255, 255, 255, 255)
    rgba[0, 2] = (0, 0, 0, 255)
    rgba[0, 3] = (128, 128, 128, 255)  # p = 0.498: unknown in trinary, uncertain in scale
    trinary = load_map(_write_map(tmp_path, rgba, name="t", mode="RGBA"))
    np.testing.assert_array_equal(trinary.occupied[0], [False, False, True, False])
    np.testing.assert_array_equal(trinary.unknown[0], [True, False, False, True])
    # scale: any alpha < 255 is unknown; the colour alone decides the rest
    scale = load_map(_write_map(tmp_path, rgba, name="s", mode="RGBA", extra="mode: scale\n"))
    np.testing.assert_array_equal(scale.occupied[0], [False, False, True, False])
    np.testing.assert_array_equal(scale.unknown[0], [True, False, False, True])
    # raw: the grey value is the occupancy in percent (> 100 unknown)
    raw_pixels = np.array([[0, 10, 50, 100, 200]], dtype=np.uint8)
    raw = load_map(_write_map(tmp_path, raw_pixels, name="r", extra="mode: raw\n"))
    np.testing.assert_array_equal(raw.occupied[0], [False, False, False, True, False])
    np.testing.assert_array_equal(raw.unknown[0], [False, False, True, False, True])


def test_room_comes_from_the_map_and_is_recorded(tmp_path):
    _write_map(tmp_path, HAND)
    cfg = load_config(_scenario(tmp_path))
    assert cfg.workspace.size_m == (3.0, 2.0)
    assert cfg.workspace.resolution_m == 0.5
    again = parse_config(cfg.to_dict())  # config.yaml of a run: the absolute map path
    np.testing.assert_array_equal(again.workspace.occupancy.occupied, HAND[::-1] == 0)
    levels = load_config(_scenario(tmp_path, workspace_extra=", map_loss_db: {0: 9.5}"))
    assert parse_config(levels.to_dict()).workspace.map_loss_db == {0: 9.5}
    plain = parse_config(
        {
            "workspace": {"size_m": [3, 2], "resolution_m": 0.5},
            "base_station": {"position_m": [0.25, 0.25]},
            "agent": {"start_m": [0.25, 1.75], "goal_m": [2.75, 1.75]},
        }
    )
    assert "map" not in plain.to_dict()["workspace"]


def test_a_map_in_a_base_scenario_is_read_from_the_base_folder(tmp_path, monkeypatch):
    """workspace.map set by an `extends` base is relative to the base's folder; on the command
    line, to the working folder."""
    (tmp_path / "site").mkdir()
    _write_map(tmp_path / "site", HAND)
    _scenario(tmp_path / "site")
    child = tmp_path / "studies" / "child.yaml"
    child.parent.mkdir()
    child.write_text("extends: ../site/scenario.yaml\nseed: 3\n")
    expected = (tmp_path / "site" / "floor.yaml").resolve()
    assert Path(load_config(child).workspace.map) == expected
    monkeypatch.chdir(tmp_path / "site")
    override = ["workspace.map=floor.yaml"]
    assert Path(load_config(child, overrides=override).workspace.map) == expected
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="map"):
        load_config(child, overrides=override)


def test_blocked_cells_and_walls_of_the_hand_map(tmp_path):
    _write_map(tmp_path, HAND)
    cfg = load_config(_scenario(tmp_path))
    ws = build_workspace(cfg.workspace)
    expected = np.zeros((4, 6), dtype=bool)
    expected[2, 1:3] = expected[1:3, 4] = True
    np.testing.assert_array_equal(ws.blocked, expected)
    channel = compute_channel_map(cfg, ws)
    # BS in cell (0, 0); the rays to row 3 pass the wall at ix 1..2 except the one to ix 5,
    # which passes the corner (3, 2) of the cell grid diagonally; ix 0 goes up column 0.
    # The unknown cells do not attenuate: the ray to (4, 2) passes only free and unknown cells.
    walls = np.array(
        [
            [0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0, 0],
            [0, 1, 1, 1, 0, 0],
            [0, 1, 1, 1, 1, 0],
        ]
    )
    np.testing.assert_array_equal(channel.walls, walls)
    np.testing.assert_array_equal(channel.los, walls == 0)


def _shapes_of(mask: np.ndarray, h: float, loss_db: float = 12.0) -> list[dict]:
    """One rectangle per blocked cell (the same obstacles written as shapes)."""
    iy, ix = np.nonzero(mask)
    return [
        {
            "shape": "rectangle",
            "min_m": [float(i * h), float(j * h)],
            "max_m": [float((i + 1) * h), float((j + 1) * h)],
            "loss_db": loss_db,
        }
        for j, i in zip(iy, ix, strict=True)
    ]


def test_wall_runs_match_the_shape_obstacles_of_the_same_walls(tmp_path):
    """Walls one cell thick and apart: each occupied cell the ray crosses is one wall; the
    raster count equals the rectangles' crossing count (corner rule included) on every cell."""
    pixels = np.full((20, 24), 254, dtype=np.uint8)
    pixels[4, 2:20] = 0
    pixels[9, 5:22] = 0
    pixels[14, 1:12] = 0
    _write_map(tmp_path, pixels, resolution=0.25)
    cfg = load_config(_scenario(tmp_path, agent=((0.3, 4.8), (5.7, 4.8)), bs=(3.1, 0.2)))
    ws = build_workspace(cfg.workspace)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    walls, _, _ = ws.raster.wall_crossings(cfg.base_station.position_m, xx, yy)
    reference = np.zeros_like(walls)
    occupied = cfg.workspace.occupancy.occupied
    for row in np.unique(np.nonzero(occupied)[0]):
        cols = np.nonzero(occupied[row])[0]
        wall = RectangleObstacle(
            shape="rectangle",
            min_m=(cols[0] * 0.25, row * 0.25),
            max_m=((cols[-1] + 1) * 0.25, (row + 1) * 0.25),
        )
        reference += crossed_by_rays(wall, cfg.base_station.position_m, xx, yy)
    np.testing.assert_array_equal(walls, reference)
    assert walls.max() == 3


def test_thick_wall_is_one_crossing_and_losses_follow_grey_levels(tmp_path):
    pixels = np.full((10, 10), 254, dtype=np.uint8)
    pixels[3:6, :] = 0  # a wall three cells thick: iy 4..6, y in [2, 3.5] m
    pixels[1, 2:8] = 60
    _write_map(tmp_path, pixels, resolution=0.5)
    cfg = load_config(
        _scenario(
            tmp_path,
            workspace_extra=", map_loss_db: {0: 20, 60: 7}",
            agent=((0.5, 0.5), (4.5, 0.5)),
            bs=(2.6, 0.1),
        )
    )
    raster = build_workspace(cfg.workspace).raster
    walls, total, largest = raster.wall_crossings((2.6, 0.1), np.array([2.6, 2.6]), [4.8, 3.0])
    np.testing.assert_array_equal(walls, [2, 1])  # (2.6, 4.8): the thick wall, then grey 60
    np.testing.assert_allclose(total, [27.0, 20.0])
    np.testing.assert_allclose(largest, [20.0, 20.0])
    with pytest.raises(ConfigError, match=r"map_loss_db.*grey level\(s\) 60"):
        load_config(_scenario(tmp_path, workspace_extra=", map_loss_db: {0: 20}"))


MASK = np.zeros((12, 12), dtype=bool)
MASK[2:4, 3:9] = True
MASK[7, 1] = MASK[8, 2] = True  # diagonal neighbours
MASK[6:11, 9] = True


@pytest.mark.parametrize("planning_h", [0.1, 0.2, 0.4])
@pytest.mark.parametrize("inflation_m", [0.15, 0.33])
def test_blocked_and_inflated_cells_are_exact_on_finer_and_coarser_grids(planning_h, inflation_m):
    """Map cells 0.2 m; planning grids twice finer, equal and twice coarser. Reference: a
    planning cell is blocked when its box shares interior with a blocked box, inflated when
    its closed box is closer than r (geometry.box_distance on each blocked cell)."""
    s = 0.2
    raster = RasterObstacles(s, MASK, MASK, np.where(MASK, 12.0, 0.0))
    n = round(12 * s / planning_h)
    edges = np.arange(n + 1) * planning_h
    ix, iy = np.meshgrid(np.arange(n), np.arange(n))
    lo = np.column_stack([edges[ix.ravel()], edges[iy.ravel()]])
    hi = np.column_stack([edges[ix.ravel() + 1], edges[iy.ravel() + 1]])
    cells = [RectangleObstacle(**spec) for spec in _shapes_of(MASK, s)]
    gaps = np.min([box_distance(cell, lo, hi) for cell in cells], axis=0).reshape(n, n)
    overlap = np.zeros((n, n), dtype=bool)
    for cell in cells:
        (x0, y0), (x1, y1) = cell.min_m, cell.max_m
        overlap |= (
            (lo[:, 0] < x1 - 1e-12)
            & (hi[:, 0] > x0 + 1e-12)
            & (lo[:, 1] < y1 - 1e-12)
            & (hi[:, 1] > y0 + 1e-12)
        ).reshape(n, n)
    np.testing.assert_array_equal(raster.planning_blocked(planning_h, (n, n)), overlap)
    np.testing.assert_array_equal(
        raster.inflated(planning_h, (n, n), inflation_m), gaps < inflation_m
    )


def test_clearance_is_the_exact_distance_to_the_cells():
    s = 0.2
    raster = RasterObstacles(s, MASK, MASK, np.where(MASK, 12.0, 0.0))
    cells = [RectangleObstacle(**spec) for spec in _shapes_of(MASK, s)]
    t = np.linspace(0.0, 1.0, 40)
    a = np.column_stack([0.1 + 2.2 * t, 0.15 + 1.9 * t**2])
    b = a + np.column_stack([0.07 * np.cos(9 * t), 0.05 * np.sin(7 * t)])
    reference = np.min([segment_distance(cell, a, b) for cell in cells], axis=0)
    np.testing.assert_allclose(raster.segment_distance(a, b), reference, atol=1e-12)
    assert (reference == 0).any() and (reference > 0.3).any()


#: The walls of the room map [m] (x0, y0, x1, y1): image rows 20..23 and 40..43 of 60.
ROOM_WALLS = ((1.0, 3.6, 6.0, 4.0), (2.5, 1.6, 8.0, 2.0))


def _room_map(folder) -> None:
    """An 8 m x 6 m map at 0.1 m with the two walls of :data:`ROOM_WALLS`."""
    pixels = np.full((60, 80), 254, dtype=np.uint8)
    pixels[20:24, 10:60] = 0
    pixels[40:44, 25:80] = 0
    _write_map(folder, pixels, name="room", resolution=0.1)


def test_solve_on_a_map_equals_the_same_room_as_shapes_and_keeps_off_its_cells(tmp_path):
    """The map and the same walls written as rectangles give the same blocked and inflated
    cells, the same wall count and loss on every BS ray, hence the same paths."""
    _room_map(tmp_path)
    text = (
        "name: maproom\nworkspace: {map: room.yaml, map_loss_db: 10}\n"
        "base_station: {position_m: [4.0, 0.05]}\n"
        "agent: {start_m: [1.0, 5.5], goal_m: [7.0, 1.0]}\nrobot: {radius_m: 0.12}\n"
        "planner: {start_directions: 24}\n"
    )
    (tmp_path / "map.yaml").write_text(text)
    cfg = load_config(tmp_path / "map.yaml")
    ctx = build_context(cfg)
    as_shapes = cfg.to_dict()
    as_shapes["workspace"] = {
        "size_m": [8.0, 6.0],
        "resolution_m": 0.1,
        "obstacles": [
            {"shape": "rectangle", "min_m": [x0, y0], "max_m": [x1, y1], "loss_db": 10}
            for x0, y0, x1, y1 in ROOM_WALLS
        ],
    }
    shape_ctx = build_context(parse_config(as_shapes))
    np.testing.assert_array_equal(ctx.workspace.blocked, shape_ctx.workspace.blocked)
    np.testing.assert_array_equal(ctx.workspace.inflated, shape_ctx.workspace.inflated)
    np.testing.assert_array_equal(ctx.channel.walls, shape_ctx.channel.walls)
    np.testing.assert_array_equal(ctx.channel.snr_db, shape_ctx.channel.snr_db)
    assert ctx.channel.walls.max() == 2
    result = solve_pair(ctx, (1.0, 5.5), (7.0, 1.0))
    shape_result = solve_pair(shape_ctx, (1.0, 5.5), (7.0, 1.0))
    blocked = cfg.workspace.occupancy.blocked
    for method in ("blind", "aware"):
        path = result.methods[method]
        assert path.status == "reached"
        iy, ix = ctx.workspace.cell_of(path.xy_m)
        assert not blocked[iy, ix].any()
        assert ctx.workspace.clearance_m(path.xy_m) >= 0.12 - 1e-9
        np.testing.assert_allclose(
            ctx.workspace.clearance_m(path.xy_m), shape_ctx.workspace.clearance_m(path.xy_m)
        )
        np.testing.assert_array_equal(path.xy_m, shape_result.methods[method].xy_m)
    aware, blind = result.methods["aware"].metrics, result.methods["blind"].metrics
    assert aware["mean_snr_db"] > blind["mean_snr_db"]


@pytest.mark.parametrize(
    ("yaml_text", "field"),
    [
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0, 0.3]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\n",
            "origin: yaw 0.3 rad",
        ),
        (
            "image: none.pgm\nresolution: 0.5\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\n",
            "image: .*none.pgm: no such file",
        ),
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0, 0]\noccupied_thresh: 1.2\n"
            "free_thresh: 0.2\n",
            r"occupied_thresh: 1.2 is not in \[0, 1\]",
        ),
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0, 0]\noccupied_thresh: 0.4\n"
            "free_thresh: 0.4\n",
            "free_thresh: 0.4 must be smaller than occupied_thresh",
        ),
        (
            "image: floor.pgm\nresolution: -1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\n",
            "resolution: -1 m",
        ),
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\n",
            r"origin: must be \[x, y, yaw\]",
        ),
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\nmode: fancy\n",
            "mode: 'fancy'",
        ),
        (
            "image: floor.pgm\nresolution: 0.5\norigin: [0, 0, 0]\nfree_thresh: 0.2\n",
            "occupied_thresh: required",
        ),
    ],
)
def test_bad_map_files_name_the_file_and_the_field(tmp_path, yaml_text, field):
    Image.fromarray(HAND, mode="L").save(tmp_path / "floor.pgm")
    (tmp_path / "floor.yaml").write_text(yaml_text)
    with pytest.raises(
        ConfigError, match=rf"(?s)scenario.yaml: .*workspace: map: .*floor.yaml: {field}"
    ):
        load_config(_scenario(tmp_path))


def test_bad_scenario_fields_of_a_map(tmp_path):
    _write_map(tmp_path, HAND)
    with pytest.raises(ConfigError, match=r"size_m: .*differs from the extent of map"):
        load_config(_scenario(tmp_path, workspace_extra=", size_m: [3, 3]"))
    with pytest.raises(ConfigError, match=r"resolution_m: 0.3 m is not a whole number"):
        load_config(_scenario(tmp_path, workspace_extra=", resolution_m: 0.3"))
    with pytest.raises(ConfigError, match=r"base_station.position_m: \(0.75, 1.25\) lies inside"):
        load_config(_scenario(tmp_path, bs=(0.75, 1.25)))
    with pytest.raises(ConfigError, match="map_loss_db: only used with map"):
        parse_config(
            {
                "workspace": {"size_m": [3, 2], "resolution_m": 0.5, "map_loss_db": 3},
                "base_station": {"position_m": [0.25, 0.25]},
                "agent": {"start_m": [0.25, 1.75], "goal_m": [2.75, 1.75]},
            }
        )
    with pytest.raises(ConfigError, match="workspace.map: the ray tracer"):
        load_config(_scenario(tmp_path), overrides=["channel.model=sionna_rt"])
    # a BS on the border between a blocked and a free cell is on a wall, not inside it
    load_config(_scenario(tmp_path, bs=(0.5, 1.25)))


def test_validate_reports_a_broken_map_without_traceback(tmp_path):
    _write_map(tmp_path, HAND)
    (tmp_path / "floor.pgm").write_bytes(b"P5 not an image")
    run = subprocess.run(
        [sys.executable, "-m", "hpfcan", "validate", str(_scenario(tmp_path))],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0
    assert "Traceback" not in run.stderr
    assert "workspace: map:" in run.stderr and "floor.pgm: cannot read it as an image" in run.stderr


def test_study_fingerprint_follows_the_map_contents_not_its_path(tmp_path):
    _write_map(tmp_path, HAND)
    cfg = load_config(_scenario(tmp_path))
    assert set(input_digests(cfg)) == {"workspace.map", "workspace.map.image"}
    moved = tmp_path / "moved"
    moved.mkdir()
    _write_map(moved, HAND)
    assert study_fingerprint(load_config(_scenario(moved))) == study_fingerprint(cfg)
    edited = HAND.copy()
    edited[0, 0] = 0
    _write_map(moved, edited)
    assert study_fingerprint(load_config(_scenario(moved))) != study_fingerprint(cfg)


def test_the_predictor_knows_the_map_walls_but_not_their_losses(tmp_path):
    _write_map(tmp_path, HAND)
    cfg = load_config(_scenario(tmp_path, workspace_extra=", map_loss_db: 30"))
    ws = build_workspace(cfg.workspace)
    channel = compute_channel_map(cfg, ws)
    site = SiteKnowledge.of(cfg, ws, ~ws.blocked)
    np.testing.assert_array_equal(site.grid_regressors[..., 2], channel.walls)
    assert not site.raster.loss_db.any()
    assert (
        not SiteKnowledge.of(cfg, ws, ~ws.blocked, trend="distance").grid_regressors[..., 2].any()
    )


def test_figures_draw_the_map_cells_where_they_are(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hpfcan.output.figures import OBSTACLE_STYLE, draw_obstacles

    _write_map(tmp_path, HAND)
    cfg = load_config(_scenario(tmp_path))
    fig, ax = plt.subplots()
    draw_obstacles(ax, cfg)
    boxes = []
    for collection in ax.collections:
        vertices = np.vstack([p.vertices for p in collection.get_paths() if len(p.vertices)])
        face = collection.get_facecolor()
        colour = matplotlib.colors.to_hex(face[0]) if len(face) else "outline"
        boxes.append((colour, *vertices.min(axis=0), *vertices.max(axis=0)))
    plt.close(fig)
    # occupied cells (ix 1..2, iy 2): x in [0.5, 1.5], y in [1.0, 1.5]; unknown (ix 4, iy 1..2):
    # x in [2.0, 2.5], y in [0.5, 1.5]; fills and outlines run along the cell edges
    filled = {box[0]: np.array(box[1:]) for box in boxes if box[0] != "outline"}
    outlines = sorted(tuple(box[1:]) for box in boxes if box[0] == "outline")
    np.testing.assert_allclose(outlines, [(0.5, 1.0, 1.5, 1.5), (2.0, 0.5, 2.5, 1.5)])
    np.testing.assert_allclose(filled[OBSTACLE_STYLE["facecolor"]], [0.5, 1.0, 1.5, 1.5])
    np.testing.assert_allclose(filled["#f2f2f2"], [2.0, 0.5, 2.5, 1.5])
