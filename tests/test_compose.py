"""Scenario composition: `extends` (base files) and KEY=VALUE overrides (scenario.compose)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from hpfcan.errors import ConfigError
from hpfcan.scenario.compose import Layers, merge, split_values
from hpfcan.scenario.config import load_config
from hpfcan.study.tasks import study_fingerprint
from tests.conftest import CONFIGS

SMOKE = yaml.safe_load((CONFIGS / "smoke.yaml").read_text())


def _write(path, data):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


# --- merge rules --------------------------------------------------------------------------
def test_extends_merges_mappings_replaces_lists_and_null_restores_the_default(tmp_path):
    _write(tmp_path / "base.yaml", {**SMOKE, "planner": {"step_m": 0.02, "start_directions": 36}})
    child = _write(
        tmp_path / "child.yaml",
        {
            "extends": "base.yaml",
            "name": "child",
            "planner": {"start_directions": 48, "step_m": None},  # merged key by key
            "workspace": {
                "obstacles": [{"shape": "circle", "center_m": [2, 1.5], "radius_m": 0.3}]
            },
        },
    )
    cfg = load_config(child)
    base = load_config(tmp_path / "base.yaml")
    assert cfg.name == "child"
    assert cfg.planner.start_directions == 48
    assert cfg.planner.step_m is None  # null removed the base's 0.02: the default again
    assert len(cfg.workspace.obstacles) == 1  # the list was replaced, not appended to
    assert cfg.workspace.obstacles[0].shape == "circle"
    assert cfg.workspace.size_m == base.workspace.size_m  # untouched keys come from the base
    assert cfg.agent == base.agent
    assert cfg.bases == (str(tmp_path / "base.yaml"),)


def test_a_list_of_bases_applies_in_order_and_a_shared_base_once(tmp_path):
    _write(tmp_path / "room.yaml", SMOKE)
    _write(tmp_path / "a.yaml", {"extends": "room.yaml", "seed": 11, "radio": {"tx_power_dbm": 5}})
    _write(tmp_path / "b.yaml", {"extends": "room.yaml", "seed": 12})
    child = _write(tmp_path / "c.yaml", {"extends": ["a.yaml", "b.yaml"], "name": "c"})
    cfg = load_config(child)
    assert cfg.seed == 12  # the later base wins
    # room.yaml is merged once, first: b's own copy of it does not undo a's tx power
    assert cfg.radio.tx_power_dbm == 5
    assert [p.rsplit("/", 1)[-1] for p in cfg.bases] == ["room.yaml", "a.yaml", "b.yaml"]


def test_extends_paths_are_relative_to_the_file_that_names_them(tmp_path):
    _write(tmp_path / "rooms" / "room.yaml", SMOKE)
    _write(tmp_path / "rooms" / "variant.yaml", {"extends": "room.yaml", "seed": 3})
    child = _write(tmp_path / "studies" / "s" / "x.yaml", {"extends": "../../rooms/variant.yaml"})
    assert load_config(child).seed == 3


def test_a_cycle_is_refused_naming_the_chain(tmp_path):
    _write(tmp_path / "a.yaml", {"extends": "b.yaml", **SMOKE})
    _write(tmp_path / "b.yaml", {"extends": "a.yaml"})
    with pytest.raises(ConfigError, match="cycle") as err:
        load_config(tmp_path / "a.yaml")
    message = str(err.value)
    assert message.count("a.yaml") >= 2 and "b.yaml" in message and "->" in message


def test_a_file_extending_itself_is_a_cycle(tmp_path):
    _write(tmp_path / "a.yaml", {"extends": "a.yaml", **SMOKE})
    with pytest.raises(ConfigError, match="cycle"):
        load_config(tmp_path / "a.yaml")


def test_chains_and_lists_of_bases_are_bounded(tmp_path):
    from hpfcan.scenario.compose import MAX_EXTENDS_DEPTH, MAX_EXTENDS_FILES

    _write(tmp_path / "c0.yaml", SMOKE)
    for k in range(1, MAX_EXTENDS_DEPTH + 1):
        _write(tmp_path / f"c{k}.yaml", {"extends": f"c{k - 1}.yaml"})
    # c15 .. c0: a chain of MAX_EXTENDS_DEPTH files loads, one more does not
    assert load_config(tmp_path / f"c{MAX_EXTENDS_DEPTH - 1}.yaml").name == "smoke"
    with pytest.raises(ConfigError, match="chain longer than"):
        load_config(tmp_path / f"c{MAX_EXTENDS_DEPTH}.yaml")
    names = [f"b{k}.yaml" for k in range(MAX_EXTENDS_FILES)]
    for name in names:
        _write(tmp_path / name, {"seed": 1})
    _write(tmp_path / "wide.yaml", {"extends": ["c0.yaml", *names]})
    with pytest.raises(ConfigError, match=f"more than {MAX_EXTENDS_FILES} files"):
        load_config(tmp_path / "wide.yaml")


def test_a_missing_base_names_the_extending_file_and_the_base(tmp_path):
    child = _write(tmp_path / "child.yaml", {"extends": "nowhere/base.yaml", "name": "x"})
    with pytest.raises(ConfigError) as err:
        load_config(child)
    assert str(child) in str(err.value)
    assert "nowhere/base.yaml: no such file" in str(err.value)


@pytest.mark.parametrize("bad", [5, [], [""], {"a": 1}, [1]])
def test_extends_must_name_files(tmp_path, bad):
    child = _write(tmp_path / "child.yaml", {**SMOKE, "extends": bad})
    with pytest.raises(ConfigError, match="extends: give a file name"):
        load_config(child)


def test_an_error_in_a_base_says_where_it_came_from(tmp_path):
    base = _write(tmp_path / "base.yaml", {**SMOKE, "planner": {"start_directoins": 8}})
    child = _write(tmp_path / "child.yaml", {"extends": "base.yaml", "name": "child"})
    with pytest.raises(ConfigError) as err:
        load_config(child)
    assert "planner.start_directoins: unknown field" in str(err.value)
    assert f"(from {base})" in str(err.value)


def test_the_fingerprint_covers_the_merged_content(tmp_path):
    _write(tmp_path / "base.yaml", SMOKE)
    child = _write(tmp_path / "child.yaml", {"extends": "base.yaml"})
    before = study_fingerprint(load_config(child))
    _write(tmp_path / "base.yaml", {**SMOKE, "radio": {"noise_power_dbm": -75}})
    assert study_fingerprint(load_config(child)) != before  # the child file did not change
    _write(tmp_path / "base.yaml", SMOKE)
    assert study_fingerprint(load_config(child)) == before


# --- overrides ----------------------------------------------------------------------------
def test_overrides_are_yaml_values_laid_over_the_file():
    cfg = load_config(
        CONFIGS / "smoke.yaml",
        overrides=[
            "planner.gamma_floor_db=-20",
            "radio.noise_power_dbm=-80",
            "radio.frequency_hz=5e9",  # YAML 1.2 float, as in the file
            "montecarlo.extra_methods=[geodesic]",
            "workspace.resolution_m=0.05",
        ],
    )
    assert cfg.planner.gamma_floor_db == -20.0
    assert cfg.radio.noise_power_dbm == -80.0
    assert cfg.radio.frequency_hz == 5e9
    assert cfg.montecarlo.extra_methods == ["geodesic"]
    assert cfg.workspace.shape_xy == (80, 60)
    assert cfg.overrides[0] == "planner.gamma_floor_db=-20"
    untouched = load_config(CONFIGS / "smoke.yaml")
    assert cfg.agent == untouched.agent and cfg.workspace.obstacles == untouched.workspace.obstacles


def test_an_override_creates_a_section_and_null_removes_one():
    cfg = load_config(CONFIGS / "smoke.yaml", overrides=["geodesic.metric=gamma"])
    assert cfg.geodesic.metric == "gamma"
    back = load_config(CONFIGS / "smoke.yaml", overrides=["montecarlo=null"])
    assert back.montecarlo.trajectories == 4000  # the schema default, not the file's 20


@pytest.mark.parametrize(
    ("override", "needles"),
    [
        ("planner.gama=1", ["planner.gama: unknown field", "command line: planner.gama=1"]),
        ("seed=true", ["seed:", "got true", "command line: seed=true"]),
        ("radio.noise_power_dbm=loud", ["radio.noise_power_dbm", "command line"]),
        ("planner.step_m=1.0", ["planner.step_m", "longer than a cell", "command line"]),
        ("workspace.obstacles.0.loss_db=3", ["is no dotted key", "give the whole list"]),
        ("workspace.obstacles.loss_db=3", ["workspace.obstacles is a list", "whole list"]),
        ("seed.value=3", ["seed is a single value"]),
        ("planner.step_m", ["KEY=VALUE"]),
        ("planner.step_m=", ["has no value", "null"]),
        ("extends=base.yaml", ["extends is set in the scenario file"]),
        ("radio.noise_power_dbm=[1,", ["radio.noise_power_dbm", "not valid YAML"]),
    ],
)
def test_a_bad_override_names_the_key_and_the_command_line(override, needles):
    with pytest.raises(ConfigError) as err:
        load_config(CONFIGS / "smoke.yaml", overrides=[override])
    for needle in needles:
        assert needle in str(err.value), str(err.value)


@pytest.mark.parametrize(
    "pair",
    [
        ["seed=1", "seed=2"],
        ["planner.step_m=0.02", "planner.step_m=0.02"],
        ["planner={step_m: 0.02}", "planner.step_m=0.03"],
    ],
)
def test_duplicate_or_overlapping_overrides_are_refused(pair):
    with pytest.raises(ConfigError, match="twice|overlaps"):
        load_config(CONFIGS / "smoke.yaml", overrides=pair)


def test_overrides_change_the_study_fingerprint_execution_settings_do_not():
    base = study_fingerprint(load_config(CONFIGS / "smoke.yaml"))
    changed = load_config(CONFIGS / "smoke.yaml", overrides=["radio.noise_power_dbm=-80"])
    assert study_fingerprint(changed) != base
    workers = load_config(CONFIGS / "smoke.yaml", overrides=["montecarlo.workers=2"])
    assert study_fingerprint(workers) == base


def test_split_values_keeps_commas_inside_brackets_and_quotes():
    assert split_values("-80,-70, -60") == ["-80", "-70", "-60"]
    assert split_values("[geodesic],[geodesic,aware_robot],[]") == [
        "[geodesic]",
        "[geodesic,aware_robot]",
        "[]",
    ]
    assert split_values("'a,b',c") == ["'a,b'", "c"]


# --- the merge itself, on arbitrary nested data ---------------------------------------------
_keys = st.sampled_from(["a", "b", "c", "d"])
_leaves = st.one_of(st.integers(-5, 5), st.lists(st.integers(0, 3), max_size=3), st.none())
_trees = st.recursive(
    st.dictionaries(_keys, _leaves, max_size=3),
    lambda children: st.dictionaries(_keys, st.one_of(_leaves, children), max_size=3),
    max_leaves=12,
)


def _leaf_paths(tree, prefix=()):
    for key, value in tree.items():
        if isinstance(value, dict) and value:
            yield from _leaf_paths(value, (*prefix, key))
        else:
            yield (*prefix, key), value


def _get(tree, path):
    for key in path:
        if not isinstance(tree, dict) or key not in tree:
            return "<absent>"
        tree = tree[key]
    return tree


def _overlaid(path, overlay):
    """True when `overlay` sets `path` or one of its ancestors to a non-mapping (or null)."""
    node = overlay
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
        if not isinstance(node, dict):
            return True
    return True


@given(_trees, _trees)
def test_merge_keeps_the_overlay_leaves_and_the_rest_of_the_base(base, overlay):
    layers = Layers()
    merge(layers, base, "base")
    merge(layers, overlay, "overlay")
    merged = layers.data
    for path, value in _leaf_paths(overlay):
        if value is None:
            assert _get(merged, path) == "<absent>"  # null deletes
        elif value == {}:
            continue  # an empty mapping merged into a mapping leaves it as it is
        else:
            assert _get(merged, path) == value
            assert layers.origin_of(path) == "overlay"
    for path, value in _leaf_paths(base):
        if value is not None and not _overlaid(path, overlay) and value != {}:
            assert _get(merged, path) == value
            assert layers.origin_of(path) == "base"


def test_a_relative_input_path_is_resolved_against_the_file_that_sets_it(tmp_path, monkeypatch):
    """channel.path in a base is relative to the base's folder; on the command line, to the
    working folder."""
    from tests.test_channel_file import _scenario_data, _source_map

    _, source = _source_map()
    (tmp_path / "maps").mkdir()
    source.save(tmp_path / "maps" / "channel.npz")
    _write(tmp_path / "maps" / "base.yaml", _scenario_data(model="file", path="channel.npz"))
    child = _write(tmp_path / "studies" / "child.yaml", {"extends": "../maps/base.yaml"})
    expected = tmp_path / "maps" / "channel.npz"
    assert Path(load_config(child).channel.path).resolve() == expected
    monkeypatch.chdir(tmp_path / "maps")
    cfg = load_config(child, overrides=["channel.path=channel.npz"])
    assert Path(cfg.channel.path).resolve() == expected
    with pytest.raises(ConfigError, match="no such file"):
        load_config(child, overrides=["channel.path=elsewhere.npz"])
