"""Scenario loading and validation (`hpfcan.scenario.config`)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from hpfcan.errors import ConfigError
from hpfcan.scenario.config import MAX_GRID_CELLS, load_config, load_config_text
from tests.conftest import CONFIGS


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_config_validates(path):
    cfg = load_config(path)
    assert cfg.name == path.stem


STUDY_CONFIGS = sorted((CONFIGS.parent / "experiments").glob("*/config*.yaml"))


@pytest.mark.parametrize("path", STUDY_CONFIGS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_study_configs_validate_and_build_on_the_default_room(path):
    """Studies of the default room extend it instead of copying it, so they cannot drift."""
    cfg = load_config(path)
    assert "shape:" not in path.read_text()  # the room comes from configs/, never a copy
    assert str(CONFIGS / "paper-cluttered.yaml") in [str(Path(b).resolve()) for b in cfg.bases]
    default = load_config(CONFIGS / "paper-cluttered.yaml").to_dict()
    if cfg.name == "paper-cluttered":
        assert cfg.to_dict() == default
    elif path.name == "config.yaml":
        assert cfg.name == path.parent.name


def test_shipped_configs_extend_the_default_instead_of_copying_it():
    """Only files with a room of their own list obstacles or read a robot map; the rest extend
    a file that does."""
    own_room = {"paper-cluttered.yaml", "office-rooms.yaml", "smoke.yaml", "warehouse.yaml"}
    for path in sorted(CONFIGS.glob("*.yaml")):
        cfg = load_config(path)
        text = path.read_text()
        own = "shape:" in text or re.search(r"^\s*map:", text, re.MULTILINE) is not None
        assert own == (path.name in own_room), path.name
        assert bool(cfg.bases) == (path.name not in own_room), path.name
        if cfg.bases:
            room = load_config(CONFIGS / "paper-cluttered.yaml").workspace.obstacles
            assert cfg.workspace.obstacles == room


def test_default_is_paper_cluttered():
    cfg = load_config()
    assert cfg.name == "paper-cluttered"
    assert cfg.base_station.position_m == (5.0, 0.0)
    assert cfg.base_station.antennas == 4
    assert cfg.workspace.size_m == (10.0, 10.0)


def test_defaults_fill_optional_sections(smoke_data):
    for section in ("radio", "channel", "planner", "montecarlo"):
        smoke_data.pop(section, None)
    cfg = load_config_text(__import__("yaml").safe_dump(smoke_data))
    assert cfg.radio.frequency_hz == 2.5e9
    assert cfg.radio.noise_power_dbm == -70.0
    assert cfg.channel.model == "log_distance"
    assert cfg.planner.dcz_threshold_db == 0.0
    assert cfg.planner.start_directions == 72
    assert cfg.montecarlo.trajectories == 4000


def test_float_without_dot_is_a_float():
    text = (CONFIGS / "smoke.yaml").read_text() + "radio: {frequency_hz: 5e9}\n"
    assert load_config_text(text).radio.frequency_hz == 5e9


def test_seed_override(smoke_data):
    cfg = load_config(CONFIGS / "smoke.yaml", seed=99)
    assert cfg.seed == 99


def _error(data) -> str:
    import yaml

    with pytest.raises(ConfigError) as info:
        load_config_text(yaml.safe_dump(data), source="s.yaml")
    return str(info.value)


def test_all_problems_reported_at_once(smoke_data):
    smoke_data["workspace"]["resolution_m"] = -1
    smoke_data["base_station"]["antenas"] = 4
    message = _error(smoke_data)
    assert message.startswith("s.yaml: the scenario is not valid:")
    assert "workspace.resolution_m: Input should be greater than or equal to 0.0001" in message
    assert "base_station.antenas: unknown field" in message


@pytest.mark.parametrize(
    ("mutate", "expected"),
    [
        (lambda d: d.pop("workspace"), "workspace: required field is missing"),
        (lambda d: d["agent"].pop("goal_m"), "agent.goal_m: required field is missing"),
        (lambda d: d.update(planer={}), "planer: unknown field"),
        (lambda d: d["workspace"].update(size_m=[4.0, "wide"]), "workspace.size_m[1]"),
        (lambda d: d["workspace"].update(size_m=[4.0, -3.0]), "workspace.size_m[1]"),
        (lambda d: d["workspace"].update(size_m=[0.0, 3.0]), "workspace.size_m[0]"),
        (lambda d: d["radio"].update(noise_power_dbm=math.nan), "radio.noise_power_dbm"),
        (lambda d: d.update(channel={"model": "raytracer"}), "channel.model"),
        (
            lambda d: d["workspace"]["obstacles"].append({"shape": "star"}),
            "workspace.obstacles[1]: unknown shape 'star'",
        ),
        (
            lambda d: d["workspace"]["obstacles"].append(
                {"shape": "circle", "center_m": [1, 1], "radius_m": 0}
            ),
            "workspace.obstacles[1].radius_m",
        ),
        (
            lambda d: d["workspace"]["obstacles"].append(
                {"shape": "rectangle", "min_m": [2, 2], "max_m": [1, 3]}
            ),
            "min_m must be smaller than max_m",
        ),
        (
            lambda d: d["workspace"]["obstacles"].append(
                {"shape": "polygon", "vertices_m": [[0, 0], [1, 1], [2, 2]]}
            ),
            "zero area",
        ),
        (lambda d: d["workspace"].update(resolution_m=0.07), "not a whole number of cells"),
        (lambda d: d["workspace"].update(resolution_m=0.0005), "fit in memory"),
        (lambda d: d["agent"].update(start_m=[5.0, 1.0]), "agent.start_m: (5, 1) lies outside"),
        (lambda d: d["agent"].update(goal_m=[0.5, 2.5]), "the goal equals the start"),
        (lambda d: d["base_station"].update(antennas=0), "base_station.antennas"),
        (lambda d: d["montecarlo"].update(trajectories=0), "montecarlo.trajectories"),
        (lambda d: d["montecarlo"].update(workers="two"), "montecarlo.workers"),
        (lambda d: d["planner"].update(start_directions=2), "planner.start_directions"),
        (lambda d: d.update(seed=-1), "seed"),
    ],
)
def test_bad_fields_are_named(smoke_data, mutate, expected):
    smoke_data.setdefault("radio", {})
    smoke_data.setdefault("planner", {})
    mutate(smoke_data)
    assert expected in _error(smoke_data)


def test_grid_limit_is_a_memory_message(smoke_data):
    smoke_data["workspace"]["size_m"] = [400.0, 400.0]
    message = _error(smoke_data)
    assert f"{MAX_GRID_CELLS:,}" in message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "the file is empty"),
        ("# only a comment\n", "holds no settings"),
        ("workspace: [1, 2\n", "YAML syntax error at line"),
        ("- just\n- a list\n", "must be a mapping"),
    ],
)
def test_malformed_files(text, expected):
    with pytest.raises(ConfigError, match=expected):
        load_config_text(text, source="x.yaml")


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="is a directory"):
        load_config(tmp_path)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(binary)


def test_the_packaged_default_is_the_shipped_one():
    """`hpfcan solve` without a config (an installed package has no configs/) runs the same
    scenario as configs/paper-cluttered.yaml."""
    packaged = load_config()
    shipped = load_config(CONFIGS / "paper-cluttered.yaml")
    assert packaged.to_dict() == shipped.to_dict()
