"""Channel maps: path loss and wall losses against hand values, array phases, ZF gain, I/O."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hpfcan.errors import ConfigError
from hpfcan.radio.antenna import element_offsets_m, steering_vector, wavelength_m
from hpfcan.radio.beamforming import beamformed_gain, reference_gain, zf_gain, zf_precoder
from hpfcan.radio.channel import ChannelMap, compute_channel_map
from hpfcan.radio.pathloss import free_space_path_loss_db, wall_crossings, winner_a1_path_loss_db
from hpfcan.scenario.gallery import paper_like_room, scenario
from hpfcan.scenario.geometry import contains
from hpfcan.scenario.workspace import build_workspace

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
#: The reference notes quote path losses to 0.01 dB.
HAND_VALUE_TOL_DB = 0.01


@pytest.mark.parametrize(
    ("distance_m", "los", "expected_db"),
    # docs/channel-models.md (A1 path loss), examples at 2.5 GHz
    [
        (3, True, 49.70),
        (5, True, 53.85),
        (10, True, 59.48),
        (3, False, 55.34),
        (5, False, 63.50),
        (10, False, 74.58),
    ],
)
def test_winner_a1_path_loss_hand_values(distance_m, los, expected_db):
    value = winner_a1_path_loss_db(np.array(distance_m), 2.5e9, np.array(los))
    assert abs(value - expected_db) < HAND_VALUE_TOL_DB


def test_free_space_hand_value():
    # 20 log10(4 pi 10 m / 0.119917 m) = 60.41 dB
    assert abs(free_space_path_loss_db(np.array(10.0), 2.5e9) - 60.41) < HAND_VALUE_TOL_DB
    assert abs(wavelength_m(2.5e9) - 0.119917) < 1e-6


def _cell_value(ctx_map, ws, x, y, name):
    iy, ix = ws.cell_of(np.array([x, y]))
    return getattr(ctx_map, name)[iy, ix]


#: Wall term on top of the A1 NLOS fit at two points above the BS (the ray crosses the first
#: wall, y = 2..2.5, to reach y = 3.05; both walls to reach y = 6.05), by wall rule and the walls'
#: losses (first, second along the ray): A1 leaves out the largest crossed loss, whatever its
#: place along the ray.
WALL_TERMS_DB = {
    ("a1", 12, 5): (0.0, 5.0),
    ("a1", 5, 12): (0.0, 5.0),
    ("every_wall", 12, 5): (12.0, 17.0),
    ("every_wall", 5, 12): (5.0, 17.0),
}


@pytest.mark.parametrize(("rule", "first_db", "second_db"), list(WALL_TERMS_DB))
def test_map_path_loss_and_wall_losses_by_hand(rule, first_db, second_db):
    walls = [
        {"shape": "rectangle", "min_m": [4.0, 2.0], "max_m": [6.0, 2.5], "loss_db": first_db},
        {"shape": "rectangle", "min_m": [4.0, 4.0], "max_m": [6.0, 4.5], "loss_db": second_db},
    ]
    cfg = scenario(
        size_m=(10.0, 10.0),
        resolution_m=0.1,
        obstacles=walls,
        bs_m=(5.0, 0.0),
        start_m=(1.0, 1.0),
        goal_m=(9.0, 9.0),
        channel={"wall_rule": rule},
    )
    ws = build_workspace(cfg.workspace)
    cmap = compute_channel_map(cfg, ws)
    one_wall_db, two_walls_db = WALL_TERMS_DB[(rule, first_db, second_db)]
    # straight above the BS at y = 6.05: both walls crossed, NLOS
    d = math.hypot(0.05, 6.05)
    expected = 36.8 * math.log10(d) + 43.8 + 20 * math.log10(0.5) + two_walls_db
    assert abs(_cell_value(cmap, ws, 5.05, 6.05, "path_loss_db") - expected) < 1e-9
    assert _cell_value(cmap, ws, 5.05, 6.05, "walls") == 2
    assert not _cell_value(cmap, ws, 5.05, 6.05, "los")
    # between the walls, y = 3.05: one wall
    d = math.hypot(0.05, 3.05)
    expected = 36.8 * math.log10(d) + 43.8 + 20 * math.log10(0.5) + one_wall_db
    assert abs(_cell_value(cmap, ws, 5.05, 3.05, "path_loss_db") - expected) < 1e-9
    # far to the side, LOS: no wall term
    d = math.hypot(9.55 - 5.0, 1.05)
    expected = 18.7 * math.log10(d) + 46.8 + 20 * math.log10(0.5)
    assert abs(_cell_value(cmap, ws, 9.55, 1.05, "path_loss_db") - expected) < 1e-9
    assert _cell_value(cmap, ws, 9.55, 1.05, "los")
    # SNR = tx - PL - noise = 0 + 70 - PL
    pl = _cell_value(cmap, ws, 9.55, 1.05, "path_loss_db")
    assert abs(_cell_value(cmap, ws, 9.55, 1.05, "snr_db") - (70.0 - pl)) < 1e-9


def test_free_space_charges_every_wall_and_refuses_a_wall_rule():
    wall = {"shape": "rectangle", "min_m": [4.0, 2.0], "max_m": [6.0, 2.5], "loss_db": 12}
    cfg = scenario(
        size_m=(10.0, 10.0),
        resolution_m=0.1,
        obstacles=[wall],
        bs_m=(5.0, 0.0),
        start_m=(1.0, 1.0),
        goal_m=(9.0, 9.0),
        channel={"model": "free_space"},
    )
    ws = build_workspace(cfg.workspace)
    cmap = compute_channel_map(cfg, ws)
    expected = free_space_path_loss_db(np.array(math.hypot(0.05, 3.05)), 2.5e9) + 12.0
    assert abs(_cell_value(cmap, ws, 5.05, 3.05, "path_loss_db") - expected) < 1e-9
    assert "wall_rule" not in cfg.to_dict()["channel"]
    with pytest.raises(ConfigError, match=r"wall_rule: only used with model: log_distance"):
        scenario(channel={"model": "free_space", "wall_rule": "a1"})


def test_default_room_under_the_a1_wall_rule():
    # issue 10: 37.7 % of the free cells lie behind exactly one 12 dB obstacle; charging its
    # loss on top of the NLOS fit (every_wall) made 98 % of them dead and the room's DCZ area
    # 48.3 %; the fit alone (a1, the default) gives 42 % and 27.0 %
    from hpfcan.scenario.config import load_config

    cfg = load_config(CONFIGS / "paper-cluttered.yaml")
    assert cfg.channel.wall_rule == "a1"
    ws = build_workspace(cfg.workspace)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    walls, every_wall_db = wall_crossings(cfg, xx, yy, "every_wall")
    free = ~ws.blocked
    one_heavy = free & (walls == 1) & (every_wall_db == 12)
    assert one_heavy.sum() / free.sum() == pytest.approx(0.377, abs=5e-4)
    shares = {}
    for rule in ("a1", "every_wall"):
        ruled = cfg.model_copy(
            update={"channel": cfg.channel.model_copy(update={"wall_rule": rule})}
        )
        dead = compute_channel_map(ruled, ws).snr_db <= cfg.planner.dcz_threshold_db
        shares[rule] = (dead[one_heavy].mean(), dead[free].mean())
    assert shares["a1"][0] == pytest.approx(0.42, abs=0.005)
    assert shares["every_wall"][0] == pytest.approx(0.98, abs=0.005)
    assert shares["a1"][1] == pytest.approx(0.270, abs=5e-4)
    assert shares["every_wall"][1] == pytest.approx(0.483, abs=5e-4)


def test_wall_counts_match_dense_ray_sampling():
    """Vectorised crossings against a slow, obviously correct loop over sampled rays."""
    cfg = paper_like_room(resolution_m=0.25)
    ws = build_workspace(cfg.workspace)
    cmap = compute_channel_map(cfg, ws)
    t = np.linspace(0.0, 1.0, 4001)
    rng = np.random.default_rng(5)
    for iy, ix in zip(
        rng.integers(0, ws.shape[0], 150), rng.integers(0, ws.shape[1], 150), strict=True
    ):
        px = 5.0 + t * (ws.x_m[ix] - 5.0)
        py = t * ws.y_m[iy]
        expected = sum(bool(contains(o, px, py).any()) for o in cfg.workspace.obstacles)
        assert cmap.walls[iy, ix] == expected


def test_element_phases_are_the_direct_ray_steering_vector():
    cfg = paper_like_room(resolution_m=0.25)
    ws = build_workspace(cfg.workspace)
    cmap = compute_channel_map(cfg, ws)
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    ux = (xx - 5.0) / np.hypot(xx - 5.0, yy)
    a = steering_vector(ux, 4, 0.5, 2.5e9)
    # h_s / h_0 = a_s / a_0 : phase progression exp(j pi (s) ux) for half-wavelength spacing
    ratio = cmap.h / cmap.h[..., :1]
    assert np.allclose(ratio, a / a[..., :1])
    assert np.allclose(np.angle(a[..., 1] / a[..., 0]), np.angle(np.exp(1j * np.pi * ux)))
    assert np.allclose(
        element_offsets_m(4, 0.5, 2.5e9),
        np.array([-1.5, -0.5, 0.5, 1.5]) * 0.5 * wavelength_m(2.5e9),
    )
    # |h_s|^2 = 10^(-PL/10) on every element
    assert np.allclose(np.abs(cmap.h) ** 2, 10 ** (-cmap.path_loss_db / 10)[..., None])


def test_zf_snr_is_at_least_the_reference_snr():
    cfg = paper_like_room(resolution_m=0.1)
    cmap = compute_channel_map(cfg, build_workspace(cfg.workspace))
    assert np.all(cmap.snr_zf_db >= cmap.snr_db - 1e-12)
    # deterministic direct ray: ||h||^2 = n_T |h_0|^2, +6.02 dB for 4 antennas
    assert np.allclose(cmap.snr_zf_db - cmap.snr_db, 10 * math.log10(4))


def test_zf_precoder_is_eq20_and_equals_mrt_for_one_user(rng):
    h = rng.normal(size=(50, 4)) + 1j * rng.normal(size=(50, 4))
    w = zf_precoder(h[..., None])[..., 0]
    assert np.allclose(np.linalg.norm(w, axis=-1), 1.0)
    assert np.allclose(w, h / np.linalg.norm(h, axis=-1, keepdims=True))
    assert np.allclose(beamformed_gain(h, w), zf_gain(h))
    assert np.all(zf_gain(h) >= reference_gain(h))
    # several users: H^H W is diagonal (no inter-user interference)
    H = rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3))
    W = zf_precoder(H)
    cross = np.conj(H.T) @ W
    assert np.allclose(cross - np.diag(np.diag(cross)), 0.0, atol=1e-12)


def test_channel_map_round_trip(tmp_path):
    cfg = paper_like_room(resolution_m=0.25)
    cmap = compute_channel_map(cfg, build_workspace(cfg.workspace))
    cmap.save(tmp_path / "channel.npz")
    back = ChannelMap.load(tmp_path / "channel.npz")
    assert back.model == "log_distance" and back.h.shape == (40, 40, 4)
    assert np.array_equal(back.h, cmap.h) and np.array_equal(back.walls, cmap.walls)
    with np.load(tmp_path / "channel.npz") as data:
        for key in (
            "x_m",
            "y_m",
            "h",
            "snr_db",
            "snr_zf_db",
            "path_loss_db",
            "shadow_fading_db",
            "los",
            "walls",
        ):
            assert key in data.files
