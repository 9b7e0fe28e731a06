"""Ray-traced channels (``channel.model: sionna_rt``): the 3-D scene, the backend, the physics.

The backend tests trace a real radio map of a small room (6 m x 4 m, one thick concrete
wall, 2e5 rays per element: about a second per map on a 2-core machine) and check physical
properties, not numbers copied from a run. They need the ``sionna-rt`` package and LLVM >= 16
(`make install` installs both); without them they fail with the backend's message, never skip.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from hpfcan.cli import app
from hpfcan.errors import ConfigError, MissingDependencyError
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.radio import antenna
from hpfcan.radio.channel import compute_channel_map
from hpfcan.radio.models import room_scene, sionna_rt
from hpfcan.scenario.config import ITU_MATERIAL_RANGES_GHZ, parse_config
from hpfcan.scenario.workspace import build_workspace

WALL = {"shape": "rectangle", "min_m": [2.8, 1.5], "max_m": [3.2, 4.0], "material": "concrete"}


def _room(**channel) -> dict:
    return {
        "name": "rt-small",
        "seed": 7,
        "workspace": {"size_m": [6.0, 4.0], "resolution_m": 0.1, "obstacles": [dict(WALL)]},
        "base_station": {"position_m": [1.0, 1.0], "antennas": 4},
        "channel": {"model": "sionna_rt", "rays": 200_000, **channel},
        "planner": {"gamma_floor_db": "auto"},
        "agent": {"start_m": [0.5, 3.0], "goal_m": [5.5, 3.0]},
    }


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    """The small room's channel map, traced into a fresh cache (so it is really traced)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HPFCAN_CACHE_DIR", str(tmp_path_factory.mktemp("rt-cache")))
        cfg = parse_config(_room())
        ws = build_workspace(cfg.workspace, cfg.inflation_m)
        yield cfg, ws, compute_channel_map(cfg, ws)


def _free_space_gain_db(cfg, xx, yy) -> np.ndarray:
    """Friis gain (lambda / 4 pi d)^2 [dB] from the array centre, 3-D distance."""
    bs = sionna_rt.element_positions_m(cfg).mean(axis=0)
    d = np.sqrt((xx - bs[0]) ** 2 + (yy - bs[1]) ** 2 + (cfg.channel.rx_height_m - bs[2]) ** 2)
    return 20 * np.log10(antenna.wavelength_m(cfg.radio.frequency_hz) / (4 * np.pi * d))


# --- configuration -------------------------------------------------------------------------


def test_unknown_material_names_the_field_and_lists_the_valid_ones():
    data = _room()
    data["workspace"]["obstacles"][0]["material"] = "concret"
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    message = str(err.value)
    assert "workspace.obstacles[0].material: unknown material 'concret'" in message
    assert all(name in message for name in ITU_MATERIAL_RANGES_GHZ)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"channel": {"model": "log_distance", "rays": 1000}},
            "rays: only used with model: sionna_rt",
        ),
        (
            {"channel": {"model": "sionna_rt", "bs_height_m": 3.0}},
            "channel.bs_height_m: 3 m is not below",
        ),
        (
            {"workspace_height": 2.0, "obstacle_height": 2.5},
            "obstacles[0].height_m: 2.5 m is above",
        ),
        ({"material": "floorboard"}, "covers 50 .. 100 GHz, not radio.frequency_hz = 2.5 GHz"),
        ({"channel": {"model": "sionna_rt", "rays": 10}}, "channel.rays"),
    ],
)
def test_bad_ray_tracing_settings_are_refused(change, message):
    data = _room()
    if "channel" in change:
        data["channel"] = change["channel"]
    if "workspace_height" in change:
        data["workspace"]["height_m"] = change["workspace_height"]
        data["workspace"]["obstacles"][0]["height_m"] = change["obstacle_height"]
    if "material" in change:
        data["workspace"]["material"] = change["material"]
    with pytest.raises(ConfigError, match=None) as err:
        parse_config(data)
    assert message in str(err.value)


def test_other_models_drop_the_ray_tracing_options_from_the_saved_config():
    data = _room()
    data["channel"] = {"model": "log_distance"}
    saved = parse_config(data).to_dict()
    assert not set(saved["channel"]) & set(sionna_rt.SIONNA_ONLY_FIELDS)
    assert parse_config(saved).to_dict() == saved


# --- the 3-D scene -------------------------------------------------------------------------


def _volume_m3(surface: room_scene.Surface) -> float:
    """Divergence theorem: V = sum over faces of (a . (b x c)) / 6 for outward faces."""
    a, b, c = (surface.vertices[surface.faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6)


def test_scene_solids_are_closed_outward_and_of_the_right_volume():
    data = _room()
    data["workspace"]["height_m"] = 2.5
    data["workspace"]["obstacles"] = [
        {**WALL, "height_m": 1.2},
        {"shape": "circle", "center_m": [4.5, 1.0], "radius_m": 0.4, "material": "metal"},
        {
            "shape": "polygon",
            "vertices_m": [[4.0, 2.5], [5.5, 2.5], [5.5, 3.5], [4.8, 3.0], [4.0, 3.5]],
            "material": "wood",
        },
    ]
    cfg = parse_config(data)
    room, wall, pillar, notch = room_scene.room_surfaces(cfg.workspace)
    assert _volume_m3(room) == pytest.approx(-6.0 * 4.0 * 2.5)  # normals into the room
    assert _volume_m3(wall) == pytest.approx(0.4 * 2.5 * 1.2)
    sides = room_scene.CIRCLE_SIDES
    polygon_area = 0.5 * sides * 0.4**2 * np.sin(2 * np.pi / sides)
    assert _volume_m3(pillar) == pytest.approx(polygon_area * 2.5)  # to the ceiling
    assert _volume_m3(notch) == pytest.approx((1.5 * 1.0 - 0.5 * 1.5 * 0.5) * 2.5)
    # closed: every edge is shared by exactly two faces, once in each direction
    for surface in (wall, pillar, notch):
        edges = np.concatenate(
            [surface.faces[:, [0, 1]], surface.faces[:, [1, 2]], surface.faces[:, [2, 0]]]
        )
        assert len({tuple(e) for e in edges}) == len(edges)
        assert {tuple(e) for e in edges} == {tuple(e[::-1]) for e in edges}
    assert [s.material for s in (room, wall, pillar, notch)] == [
        "concrete",
        "concrete",
        "metal",
        "wood",
    ]


def test_ply_file_round_trips(tmp_path):
    cfg = parse_config(_room())
    surface = room_scene.room_surfaces(cfg.workspace)[1]
    path = tmp_path / "wall.ply"
    room_scene.write_ply(path, surface)
    raw = path.read_bytes()
    header, body = raw.split(b"end_header\n", 1)
    assert b"element vertex 8" in header and b"element face 12" in header
    vertices = np.frombuffer(body[: 8 * 12], dtype="<f4").reshape(8, 3)
    faces = np.frombuffer(body[8 * 12 :], dtype=[("n", "u1"), ("v", "<i4", (3,))])
    np.testing.assert_allclose(vertices, surface.vertices, atol=1e-6)
    assert (faces["n"] == 3).all() and (faces["v"] == surface.faces).all()


# --- the backend ---------------------------------------------------------------------------


def test_llvm_discovery_picks_a_recent_enough_library(tmp_path, monkeypatch):
    for name in (
        "llvm-14/lib/libLLVM-14.so",
        "llvm-19/lib/libLLVM-19.so",
        "llvm-17/lib/libLLVM.so.17",
    ):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(b"")
    monkeypatch.setattr(sionna_rt, "LLVM_SEARCH_PATTERNS", (f"{tmp_path}/llvm-*/lib/libLLVM*.so*",))
    assert sionna_rt.find_libllvm() == tmp_path / "llvm-19/lib/libLLVM-19.so"
    (tmp_path / "llvm-19/lib/libLLVM-19.so").unlink()
    (tmp_path / "llvm-17/lib/libLLVM.so.17").unlink()
    assert sionna_rt.find_libllvm() is None  # only LLVM 14 left: too old for Dr.Jit


def test_missing_llvm_and_missing_package_fail_with_what_to_install(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(sionna_rt, "find_libllvm", lambda: None)
    with pytest.raises(MissingDependencyError, match="apt-get install libllvm19"):
        sionna_rt.load_sionna_rt()
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", "/usr/lib/libLLVM-19.so")
    monkeypatch.setitem(sys.modules, "sionna.rt", None)  # `import sionna.rt` raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'hpfcan\[sionna\]'"):
        sionna_rt.load_sionna_rt()


def test_cli_reports_a_missing_backend_in_one_line(runner, write_yaml, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "sionna.rt", None)
    monkeypatch.setenv("HPFCAN_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "out"
    result = runner.invoke(app, ["solve", str(write_yaml(_room())), "--out", str(out)])
    assert result.exit_code != 0
    assert "sionna-rt package" in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_backend_is_installed_and_uses_a_recent_llvm():
    rt = sionna_rt.load_sionna_rt()  # fails (never skips) when `make install` did not run
    assert rt.RadioMapSolver is not None
    library = os.environ["DRJIT_LIBLLVM_PATH"]
    assert any(
        f"LLVM-{v}" in library or f"llvm-{v}" in library or f".so.{v}" in library
        for v in range(sionna_rt.MIN_LLVM_MAJOR, 40)
    )


def test_line_of_sight_cells_near_the_bs_are_close_to_free_space(traced):
    cfg, ws, channel = traced
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    distance = np.hypot(xx - 1.0, yy - 1.0)
    near = channel.los & (distance > 0.5) & (distance < 2.0) & (xx < 2.7)
    gain_db = -channel.path_loss_db[near]
    excess = gain_db - _free_space_gain_db(cfg, xx, yy)[near]
    # the direct ray plus weaker floor, ceiling and wall reflections (powers add)
    assert near.sum() > 100
    assert 0.0 < np.median(excess) < 3.0
    assert np.percentile(np.abs(excess), 90) < 4.0


def test_power_falls_with_distance_along_a_line_of_sight_ray(traced):
    cfg, ws, channel = traced
    # cells on the ray from the BS at (1, 1) along +x, under the wall's free end (y = 1.05)
    row = np.argmin(np.abs(ws.y_m - 1.05))
    cols = (ws.x_m > 1.5) & (ws.x_m < 5.5)
    gain_db = -channel.path_loss_db[row, cols]
    height = cfg.channel.bs_height_m - cfg.channel.rx_height_m
    distance = np.sqrt((ws.x_m[cols] - 1.0) ** 2 + 0.05**2 + height**2)  # 3-D
    slope = np.polyfit(np.log10(distance), gain_db, 1)[0]
    # free space: -20 dB per decade; reflections (the end wall's most) flatten it a little
    assert -30 < slope < -10
    assert gain_db[: len(gain_db) // 4].mean() > gain_db[-len(gain_db) // 4 :].mean() + 4


def test_thick_concrete_wall_casts_a_deep_shadow(traced):
    cfg, ws, channel = traced
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    excess = -channel.path_loss_db - _free_space_gain_db(cfg, xx, yy)
    shadow = (channel.walls == 1) & (xx > 3.7) & (yy > 2.5) & ~ws.blocked
    lit = channel.los & (xx > 3.7) & (yy < 1.3)
    assert shadow.sum() > 50 and lit.sum() > 50
    assert np.median(excess[shadow]) < np.median(excess[lit]) - 10


def test_per_antenna_powers_and_phases_are_consistent(traced):
    cfg, ws, channel = traced
    h = channel.h
    power_db = 10 * np.log10(np.abs(h) ** 2)
    los = channel.los & ~ws.blocked
    # elements 6 cm apart see nearly the same cell mean in line of sight
    spread = power_db[los].max(axis=-1) - power_db[los].min(axis=-1)
    assert np.median(spread) < 1.0
    # ZF over 4 elements: 10 log10(4) = 6 dB above the reference antenna, exactly sum |h_s|^2
    gain = channel.snr_zf_db - channel.snr_db
    assert np.median(gain[los]) == pytest.approx(10 * np.log10(4), abs=0.5)
    np.testing.assert_allclose(
        channel.snr_zf_db,
        cfg.radio.tx_power_dbm
        + 10 * np.log10(np.sum(np.abs(h) ** 2, axis=-1))
        - cfg.radio.noise_power_dbm,
    )
    # far from the array the phase steps between elements are the ULA steering vector's (up
    # to the wave front's curvature over the 18 cm aperture, k D^2 / 8d < 0.1 rad beyond 3 m)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    far = los & (np.hypot(xx - 1, yy - 1) > 3)
    elements = sionna_rt.element_positions_m(cfg)
    ux = (xx[far] - elements[:, 0].mean()) / np.sqrt(
        (xx[far] - elements[:, 0].mean()) ** 2 + (yy[far] - elements[0, 1]) ** 2 + 1.5**2
    )
    steering = antenna.steering_vector(ux, 4, 0.5, cfg.radio.frequency_hz)
    measured = h[far] / np.abs(h[far])
    step = np.angle(measured[:, 1:] * np.conj(measured[:, :-1]))
    expected = np.angle(steering[:, 1:] * np.conj(steering[:, :-1]))
    assert np.max(np.abs(np.angle(np.exp(1j * (step - expected))))) < 0.1


def test_map_is_traced_once_and_shared_and_the_seed_matters(traced, tmp_path, monkeypatch):
    cfg, ws, channel = traced
    monkeypatch.setenv("HPFCAN_CACHE_DIR", str(tmp_path))
    first = sionna_rt.cached_per_antenna_power(cfg, ws)
    assert list(tmp_path.glob("sionna_rt/*.npy")) == [
        tmp_path / "sionna_rt" / f"{sionna_rt.cache_key(cfg)}.npy"
    ]
    np.testing.assert_array_equal(sionna_rt.cached_per_antenna_power(cfg, ws), first)
    other = parse_config({**_room(), "seed": 8})
    assert sionna_rt.cache_key(other) != sionna_rt.cache_key(cfg)
    redrawn = sionna_rt.cached_per_antenna_power(other, ws)
    assert not np.array_equal(redrawn, first)
    lit = channel.los & ~ws.blocked
    # another seed is another Monte-Carlo estimate of the same cell means
    assert np.median(np.abs(10 * np.log10(redrawn[0][lit] / first[0][lit]))) < 1.0


def test_pipeline_plans_around_the_shadow(traced):
    cfg, ws, channel = traced
    ctx = build_context(cfg, channel=channel)
    result = solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
    blind, aware = result.methods["blind"], result.methods["aware"]
    assert blind.status == aware.status == "reached"
    # the aware path keeps to the lit side of the wall's end, scored on the same traced map
    assert aware.metrics["mean_snr_db"] > blind.metrics["mean_snr_db"]
    assert aware.metrics["min_snr_db"] > blind.metrics["min_snr_db"] + 1


def test_cells_no_ray_reached_take_the_local_mean_of_their_neighbours():
    power = np.full((2, 7, 7), 4.0)
    power[0, 3, 3] = 0.0  # one hole: the mean of the 24 reached cells around it
    power[1, 1:6, 1:6] = 0.0  # a 5 x 5 hole: its centre sees no reached cell -> the floor
    power[1, 0, 0] = 1.0
    filled = sionna_rt.fill_unreached(power)
    assert filled[0, 3, 3] == pytest.approx(4.0)
    assert filled[1, 3, 3] == pytest.approx(1.0)  # the smallest reached power
    # at (1, 1) the window holds 16 cells of the room, 7 of them reached (1 at the corner)
    assert filled[1, 1, 1] == pytest.approx(np.mean([1.0] + [4.0] * 6))
    assert (filled > 0).all() and (filled[power > 0] == power[power > 0]).all()
