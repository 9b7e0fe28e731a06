"""Inputs that must be refused before any work starts (issue 11, "Inputs accepted that should
not be"): duplicate keys, coercions, unbounded numbers, resources, special files, implausible
physics, degenerate polygons. Every case fails with one message that names the file and the
field, exit code 1 and no traceback.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import pytest
import yaml

from hpfcan.cli import app
from hpfcan.errors import ConfigError
from hpfcan.scenario.config import (
    MAX_GRID_CELLS,
    MAX_YAML_DEPTH,
    load_config,
    load_config_text,
    parse_config,
    polygon_problem,
)
from hpfcan.study import resources
from hpfcan.study.resources import (
    AUTO_TRAJECTORIES_PER_WORKER,
    auto_workers,
    estimate_memory,
    map_bytes_per_cell,
    plan_resources,
)
from tests.conftest import CONFIGS, REPO
from tests.montecarlo_scenarios import tiny_config


def _clean_failure(result, *needles) -> str:
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    text = result.stderr
    assert text.startswith("error: "), text
    for needle in needles:
        assert needle in text, text
    return text


def _validate(runner, path):
    return runner.invoke(app, ["validate", str(path)])


def _error(data, source="s.yaml") -> str:
    with pytest.raises(ConfigError) as info:
        parse_config(data, source=source)
    return str(info.value)


SMOKE_TEXT = (CONFIGS / "smoke.yaml").read_text()


# --- duplicate keys -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "key", "line", "first"),
    [
        # a whole second agent section: PyYAML would keep the last one silently
        (SMOKE_TEXT + "agent:\n  start_m: [0.5, 1.5]\n  goal_m: [3.5, 1.5]\n", "'agent'", 18, 11),
        (
            SMOKE_TEXT.replace(
                "  resolution_m: 0.1\n", "  resolution_m: 0.1\n  resolution_m: 0.2\n"
            ),
            "'resolution_m'",
            7,
            6,
        ),
        # inside a flow mapping inside a list, three levels down
        (SMOKE_TEXT.replace("loss_db: 12}", "loss_db: 12, loss_db: 3}"), "'loss_db'", 8, 8),
    ],
)
def test_duplicate_keys_are_refused_with_key_and_line(runner, write_yaml, text, key, line, first):
    path = write_yaml(text)
    message = _clean_failure(_validate(runner, path), str(path), f"line {line}", key)
    assert f"first given at line {first}" in message


def test_yaml_merge_keys_may_still_override():
    """A key after a ``<<`` merge overrides the merged one on purpose: no duplicate."""
    cfg = load_config_text(
        SMOKE_TEXT.replace(
            "agent:\n  start_m: [0.5, 2.5]\n",
            "agent:\n  <<: {start_m: [0.6, 2.5]}\n  start_m: [0.5, 2.5]\n",
        )
    )
    assert cfg.agent.start_m == (0.5, 2.5)


# --- type coercions -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.update(seed=True), "seed: Input should be a valid integer, got true"),
        (lambda d: d.update(seed="5"), "seed: Input should be a valid integer, got '5'"),
        (lambda d: d.update(seed=7.0), "seed: Input should be a valid integer, got 7.0"),
        (lambda d: d["base_station"].update(antennas=4.0), "base_station.antennas"),
        (lambda d: d["montecarlo"].update(workers=True), "montecarlo.workers"),
        (lambda d: d["montecarlo"].update(trajectories="20"), "montecarlo.trajectories"),
        (lambda d: d.update(radio={"frequency_hz": "2.5e9"}), "radio.frequency_hz"),
        (lambda d: d.update(radio={"tx_power_dbm": False}), "radio.tx_power_dbm"),
        (lambda d: d["workspace"].update(size_m=[True, 3.0]), "workspace.size_m[0]"),
        (lambda d: d["agent"].update(start_m=["0.5", 2.5]), "agent.start_m[0]"),
        (lambda d: d.update(geodesic={"fmm_order": True}), "geodesic.fmm_order"),
        (lambda d: d.update(planner={"start_directions": 72.0}), "planner.start_directions"),
        (lambda d: d.update(name=12), "name: Input should be a valid string, got 12"),
    ],
)
def test_coercions_are_refused(smoke_data, mutate, needle):
    mutate(smoke_data)
    assert needle in _error(smoke_data)


def test_integers_still_count_as_floats(smoke_data):
    smoke_data["workspace"]["size_m"] = [4, 3]
    smoke_data["radio"] = {"tx_power_dbm": 3, "frequency_hz": 2_400_000_000}
    cfg = parse_config(smoke_data)
    assert cfg.workspace.size_m == (4.0, 3.0) and cfg.radio.tx_power_dbm == 3.0


# --- unbounded numbers --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.update(planner={"step_m": 1e-9}), "planner.step_m: a trace may take"),
        (lambda d: d.update(planner={"step_m": 0.5}), "planner.step_m: 0.5 m is longer than"),
        (
            lambda d: d.update(planner={"sample_spacing_m": 1e-7}),
            "planner.sample_spacing_m: the longest allowed path",
        ),
        (
            lambda d: d.update(planner={"max_path_factor": 1e12}),
            "planner.max_path_factor: Input should be less than or equal to 1000",
        ),
        (lambda d: d["workspace"].update(size_m=[1e308, 3.0]), "workspace.size_m[0]"),
        (lambda d: d["workspace"].update(resolution_m=1e-300), "workspace.resolution_m"),
        (lambda d: d["workspace"].update(size_m=[1e4, 1e4]), "fit in memory"),
        (lambda d: d["agent"].update(start_m=[1e308, 1.0]), "agent.start_m[0]"),
        (lambda d: d.update(seed=2**64), "seed: Input should be less than or equal to"),
        (lambda d: d.update(name="n" * 300), "name: String should have at most 64"),
        (lambda d: d["montecarlo"].update(workers=10**6), "montecarlo.workers"),
        (lambda d: d["montecarlo"].update(trajectories=10**12), "montecarlo.trajectories"),
        (lambda d: d.update(robot={"control_period_s": 1e-300}), "robot.control_period_s"),
        (lambda d: d.update(robot={"max_time_s": 1e6}), "robot.max_time_s: a run may take"),
        (lambda d: d.update(planner={"start_radius_m": 2.0}), "planner.start_radius_m"),
        (
            lambda d: d["workspace"]["obstacles"].append(
                {"shape": "circle", "center_m": [1, 1], "radius_m": 1e300}
            ),
            "workspace.obstacles[1].radius_m",
        ),
        (
            lambda d: d.update(channel={"model": "winner2_a1", "drop_spacing_m": 0.01}),
            "channel.drop_spacing_m: 0.01 m needs",
        ),
        (
            lambda d: d.update(channel={"model": "winner2_a1", "local_mean_radius_m": 5.0}),
            "channel.local_mean_radius_m",
        ),
    ],
)
def test_unbounded_numbers_are_refused(smoke_data, mutate, needle):
    mutate(smoke_data)
    assert needle in _error(smoke_data)


def test_bounds_messages_say_what_to_use(smoke_data):
    smoke_data["planner"] = {"step_m": 1e-9}
    message = _error(smoke_data)
    # max_path_factor 20 x (4 + 3) m = 140 m in at most 1e7 steps
    assert "use step_m >= 1.4e-05" in message


def test_huge_yaml_numbers_end_in_one_message(runner, write_yaml):
    path = write_yaml(SMOKE_TEXT.replace("[4.0, 3.0]", "[1e308, 1e999]"))
    _clean_failure(_validate(runner, path), str(path), "workspace.size_m[0]", "size_m[1]")


@pytest.mark.parametrize("kind", ["list", "mapping"])
def test_deep_nesting_is_refused_at_its_line(runner, write_yaml, kind):
    deep = "[" * 3000 + "]" * 3000 if kind == "list" else "{a: " * 3000 + "1" + "}" * 3000
    path = write_yaml(SMOKE_TEXT + f"planner:\n  extra: {deep}\n")
    line = SMOKE_TEXT.count("\n") + 2
    _clean_failure(
        _validate(runner, path), str(path), f"line {line}", f"deeper than {MAX_YAML_DEPTH} levels"
    )


def test_alias_bomb_is_still_refused(runner, write_yaml):
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for previous, key in zip("abcdefg", "bcdefgh", strict=True):
        lines.append(f"{key}: &{key} [" + ", ".join(["*" + previous] * 9) + "]")
    bomb = "\n".join(lines)
    path = write_yaml(SMOKE_TEXT + bomb + "\n")
    _clean_failure(_validate(runner, path), str(path), "unknown field")


# --- resources: memory and workers --------------------------------------------------------


def _room(resolution_m: float, **sections) -> dict:
    data = yaml.safe_load(SMOKE_TEXT)
    data["workspace"] = {"size_m": [1000.0, 750.0], "resolution_m": resolution_m}
    data["base_station"]["position_m"] = [500.0, 0.0]
    data["agent"] = {"start_m": [100.0, 700.0], "goal_m": [900.0, 700.0]}
    data.update(sections)
    return data


def test_memory_estimate_follows_the_measured_fit():
    small = parse_config(_room(5.0))  # 200 x 150 cells
    large = parse_config(_room(0.5))  # 2000 x 1500 = 3 M cells
    est_small, est_large = estimate_memory(small, False), estimate_memory(large, False)
    assert est_large.cells == 3_000_000
    # measured: 2.9 kB per cell at 2.56 M cells; the estimate is the fit plus 15 %
    assert 8.5e9 < est_large.map_bytes < 11e9
    per_cell = [e.map_bytes / e.cells for e in (est_small, est_large)]
    assert per_cell[0] < per_cell[1]  # fill grows like ln(cells)
    assert estimate_memory(large, True).geodesic_bytes == pytest.approx(1.15 * 120 * 3e6 * 4)


def test_three_million_cells_in_4_2_gb_fail_before_factoring():
    cfg = parse_config(_room(0.5), source="big.yaml")
    with pytest.raises(ConfigError) as info:
        plan_resources(cfg, "solve", geodesic=False, available_bytes=int(4.2e9))
    message = str(info.value)
    assert message.startswith("big.yaml: workspace.resolution_m: this run needs about")
    assert "3,000,000 cells" in message and "4.2 GB is available" in message
    suggested = float(message.split("use resolution_m >= ")[1].split()[0])
    # resolutions that divide the 1000 m x 750 m room: the advice sits between two of them
    finer, coarser = 0.625, 1.0
    assert finer < suggested <= coarser
    with pytest.raises(ConfigError, match="this run needs"):
        plan_resources(parse_config(_room(finer)), "solve", False, available_bytes=int(4.2e9))
    plan_resources(parse_config(_room(coarser)), "solve", False, available_bytes=int(4.2e9))


def test_three_million_cells_under_ulimit_fail_in_validate(tmp_path):
    """A real address-space limit (``ulimit -v``), as in the run that died at 4.2 GB."""
    path = tmp_path / "big.yaml"
    path.write_text(yaml.safe_dump(_room(0.5)))
    limit = int(4.2e9)

    def limit_memory():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    result = subprocess.run(
        [sys.executable, "-m", "hpfcan", "validate", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        preexec_fn=limit_memory,
        timeout=120,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: {path}: workspace.resolution_m: this run needs")


def test_grid_limit_matches_the_memory_model(smoke_data):
    """The 4 M cell ceiling's message quotes what the measured fit says it needs."""
    need = MAX_GRID_CELLS * map_bytes_per_cell(MAX_GRID_CELLS)
    assert 11e9 < need < 13e9
    smoke_data["workspace"]["resolution_m"] = 0.0005
    assert "fit in memory (about 12 GB)" in _error(smoke_data)


def test_workers_are_capped_by_cores_and_memory_with_a_note():
    cfg = tiny_config(workers=1000)
    plan = plan_resources(cfg, "montecarlo", False, available_bytes=int(64e9), cores=2)
    assert plan.workers == 2 and plan.cfg.montecarlo.workers == 2
    assert plan.notes[0].startswith("montecarlo.workers: 1000 requested, running 2 (2 CPU core(s)")
    plan = plan_resources(cfg, "montecarlo", False, available_bytes=int(1.2e9), cores=64)
    assert 1 <= plan.workers < 5
    assert "memory for" in plan.notes[0]
    assert plan.main_bytes + plan.workers * plan.worker_bytes <= 1.2e9
    assert plan.cfg.source == cfg.source
    same = plan_resources(tiny_config(workers=2), "montecarlo", False, int(64e9), cores=2)
    assert same.workers == 2 and same.notes == ()


def test_cli_never_starts_a_thousand_workers(runner, tmp_path, monkeypatch):
    seen = {}

    def fake_run(cfg, out_dir, resume=False, progress=None, overwrite=False):
        seen["workers"] = cfg.montecarlo.workers
        raise ConfigError("stop here")

    monkeypatch.setattr("hpfcan.study.montecarlo.run_montecarlo", fake_run)
    monkeypatch.setattr(resources, "usable_cores", lambda: 2)
    path = tmp_path / "s.yaml"
    path.write_text(SMOKE_TEXT)
    result = runner.invoke(app, ["montecarlo", str(path), "--workers", "1000", "--out", "o"])
    _clean_failure(result, "stop here")
    assert seen["workers"] == 2
    assert "note: montecarlo.workers: 1000 requested, running 2" in result.stdout


def test_auto_workers_run_one_per_idle_core_and_only_when_the_study_repays_them():
    big = 10 * AUTO_TRAJECTORIES_PER_WORKER
    assert auto_workers(big, cores=2, load=0.9)[0] == 2  # quiet machine, this process only
    assert auto_workers(big, cores=2, load=1.9)[0] == 1  # another process keeps a core busy
    workers, why = auto_workers(big, cores=2, load=12.0)  # every core busy: a share, not a core
    assert workers == 1 and "0.0" not in why and "load average 12.0" in why
    assert auto_workers(big, cores=8, load=4.2)[0] == 5
    # a small study: the second worker's start-up would cost more than it saves
    workers, why = auto_workers(2 * AUTO_TRAJECTORIES_PER_WORKER - 1, cores=2, load=0.0)
    assert workers == 1 and "repay its start-up" in why
    assert auto_workers(2 * AUTO_TRAJECTORIES_PER_WORKER, cores=2, load=0.0)[0] == 2


def test_cli_auto_workers_are_resolved_with_a_note(runner, tmp_path, monkeypatch):
    seen = {}

    def fake_run(cfg, out_dir, **_):
        seen["workers"] = cfg.montecarlo.workers
        raise ConfigError("stop here")

    monkeypatch.setattr("hpfcan.study.montecarlo.run_montecarlo", fake_run)
    monkeypatch.setattr(resources, "usable_cores", lambda: 2)
    monkeypatch.setattr(resources.os, "getloadavg", lambda: (0.5, 0.5, 0.5))
    path = tmp_path / "s.yaml"
    path.write_text(SMOKE_TEXT)
    args = ["montecarlo", str(path), "--workers", "auto", "--trajectories", "40", "--out", "o"]
    result = runner.invoke(app, args)
    _clean_failure(result, "stop here")
    assert seen["workers"] == 1
    assert "note: montecarlo.workers: auto, running 1 (40 trajectories" in result.stdout


def test_cli_refuses_a_grid_that_does_not_fit(runner, write_yaml, monkeypatch):
    monkeypatch.setattr(resources, "available_memory_bytes", lambda: int(4.2e9))
    path = write_yaml(yaml.safe_dump(_room(0.5)))
    for command in (["validate"], ["solve", "--out", str(path.parent / "out")]):
        result = runner.invoke(app, [*command, str(path)])
        _clean_failure(result, f"{path}: workspace.resolution_m", "use resolution_m >=")
    assert not (path.parent / "out").exists()


# --- special and oversized files ----------------------------------------------------------


def test_device_and_fifo_configs_fail_fast(runner, tmp_path):
    _clean_failure(_validate(runner, "/dev/zero"), "/dev/zero: is a device")
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    _clean_failure(_validate(runner, fifo), f"{fifo}: is a FIFO")  # would block on open


def test_oversized_config_is_not_read(runner, tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("wb") as handle:
        handle.truncate(50_000_000)  # sparse: costs no disk
    _clean_failure(_validate(runner, path), str(path), "50 MB, more than the 1 MB")


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_special_map_files_are_refused(runner, tmp_path, kind):
    target = {"device": "/dev/zero", "fifo": str(tmp_path / "map.csv"), "directory": str(tmp_path)}
    if kind == "fifo":
        os.mkfifo(target["fifo"])
    data = yaml.safe_load(SMOKE_TEXT)
    data["channel"] = {"model": "file", "path": target[kind]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    expected = {"fifo": "is a FIFO", "device": "is a device", "directory": "is a directory"}
    _clean_failure(_validate(runner, path), f"{path}: channel.path", expected[kind])


def test_oversized_map_file_is_refused(tmp_path, monkeypatch):
    big = tmp_path / "map.csv"
    with big.open("wb") as handle:
        handle.truncate(5_000_000_000)  # sparse
    data = yaml.safe_load(SMOKE_TEXT)
    data["channel"] = {"model": "file", "path": "map.csv"}
    with pytest.raises(ConfigError, match=r"channel.path: .*map.csv: is 5 GB, more than the 4 GB"):
        parse_config(data, source="s.yaml", base_dir=tmp_path)


# --- implausible physics ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.update(radio={"frequency_hz": 1.0}), "radio.frequency_hz"),
        (lambda d: d.update(radio={"frequency_hz": 1e15}), "radio.frequency_hz"),
        (lambda d: d.update(radio={"tx_power_dbm": 400}), "radio.tx_power_dbm"),
        (lambda d: d.update(radio={"noise_power_dbm": -300}), "radio.noise_power_dbm"),
        (
            lambda d: d["base_station"].update(position_m=[1.8, 1.5]),
            "base_station.position_m: (1.8, 1.5) lies inside obstacle workspace.obstacles[0]",
        ),
        (
            lambda d: d["base_station"].update(position_m=[2.0, -5.0]),
            "base_station.position_m: (2, -5) lies outside the room",
        ),
        (
            lambda d: d["base_station"].update(position_m=[40.0, 1.0]),
            "base_station.position_m: (40, 1) lies outside the room",
        ),
        (lambda d: d["base_station"].update(spacing_wavelengths=1e9), "spacing_wavelengths"),
        (
            lambda d: d["workspace"]["obstacles"][0].update(loss_db=1e6),
            "workspace.obstacles[0].loss_db",
        ),
    ],
)
def test_implausible_physics_names_the_field(runner, write_yaml, smoke_data, mutate, needle):
    mutate(smoke_data)
    path = write_yaml(smoke_data)
    _clean_failure(_validate(runner, path), str(path), needle)


def test_base_station_on_a_wall_or_an_obstacle_face_is_fine(smoke_data):
    smoke_data["base_station"]["position_m"] = [1.6, 1.5]  # on the obstacle's left face
    parse_config(smoke_data)
    smoke_data["base_station"]["position_m"] = [4.0, 3.0]  # in the room's corner
    parse_config(smoke_data)


# --- degenerate polygons ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("vertices", "needle"),
    [
        # asymmetric bow tie: its shoelace area is not zero, yet its edges cross
        ([[1, 1], [3, 2], [3, 1], [1, 1.5]], "edges 0 (vertices 0-1) and 2 (vertices 2-3) cross"),
        ([[1, 1], [2, 1], [2, 2], [1, 1], [1, 2]], "vertices_m[0] and vertices_m[3] are the same"),
        ([[1, 1], [2, 1], [2, 1], [1, 2]], "vertices_m[1] and vertices_m[2] are the same"),
        ([[1, 1], [2, 2], [3, 3]], "zero area"),
        ([[1, 1], [2, 1], [2, 2], [1, 2], [1, 1.5], [0.5, 1.5], [1, 1.5]], "same point"),
        # a spike: the polygon runs out along an edge and straight back
        ([[1, 1], [3, 1], [2, 1], [2, 2]], "edges 0 (vertices 0-1) and 2 (vertices 2-3) cross"),
        # a vertex touching a non-neighbouring edge (a pinched polygon)
        ([[1, 1], [3, 1], [3, 2], [2, 1], [1, 2]], "cross or touch"),
    ],
)
def test_degenerate_polygons_are_refused(runner, write_yaml, smoke_data, vertices, needle):
    smoke_data["workspace"]["obstacles"].append({"shape": "polygon", "vertices_m": vertices})
    path = write_yaml(smoke_data)
    _clean_failure(_validate(runner, path), str(path), "workspace.obstacles[1]", needle)


@pytest.mark.parametrize(
    "vertices",
    [
        [[6, 4], [8, 4], [7, 5.5]],
        [[0, 0], [4, 0], [4, 1], [1, 1], [1, 4], [0, 4]],  # an L: concave is fine
        [[0, 0], [2, 0], [2, 2], [1, 0.5], [0, 2]],  # a deep notch that does not touch
        [[7.0, 1.0], [8.2, 1.0], [8.2, 1.6], [7.6, 2.0], [7.0, 1.6]],
    ],
)
def test_simple_polygons_pass(vertices):
    import numpy as np

    assert polygon_problem(np.asarray(vertices, dtype=float)) is None
    assert polygon_problem(np.asarray(vertices[::-1], dtype=float)) is None


# --- errors name the file -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "point", "needle"),
    [
        ("start_m", [1.8, 1.5], "agent.start_m: (1.8, 1.5) lies inside obstacle"),
        ("goal_m", [1.7, 2.0], "agent.goal_m: (1.7, 2) lies inside obstacle"),
    ],
)
@pytest.mark.parametrize("command", ["validate", "solve"])
def test_start_and_goal_errors_name_the_file(
    runner, write_yaml, smoke_data, tmp_path, command, field, point, needle
):
    smoke_data["agent"][field] = point
    path = write_yaml(smoke_data)
    args = [command, str(path)] + (["--out", str(tmp_path / "o")] if command == "solve" else [])
    text = _clean_failure(runner.invoke(app, args), needle)
    assert text.startswith(f"error: {path}: agent.{field}")


def test_library_errors_name_the_file_too(tmp_path):
    from hpfcan.errors import WorkspaceError
    from hpfcan.pipeline import build_context

    data = yaml.safe_load(SMOKE_TEXT)
    data["agent"]["goal_m"] = [1.8, 1.5]
    path = tmp_path / "room.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(WorkspaceError, match=rf"^{path}: agent.goal_m"):
        build_context(load_config(path))
