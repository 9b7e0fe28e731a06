"""The command-line interface: help texts, `validate`, `solve` outputs and every bad-input class."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml

from hpfcan.cli import app
from tests.conftest import CONFIGS


def _run(runner, *args):
    result = runner.invoke(app, [str(a) for a in args])
    return result


@pytest.mark.parametrize(
    "command", [[]] + [[c.name or c.callback.__name__] for c in app.registered_commands]
)
def test_help_has_purpose_and_example(runner, command):
    result = _run(runner, *command, "--help")
    assert result.exit_code == 0
    assert "Example: hpfcan" in result.output


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_validate_accepts_shipped_configs(runner, path):
    result = _run(runner, "validate", path)
    assert result.exit_code == 0, result.output
    assert "valid scenario" in result.output


def _assert_clean_failure(result, *needles):
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    text = result.stderr
    assert text.startswith("error: "), text
    for needle in needles:
        assert needle in text, text


BAD_SCENARIOS = {
    "missing field": (lambda d: d["agent"].pop("start_m"), "agent.start_m: required field"),
    "unknown field": (lambda d: d["workspace"].update(resolutin_m=0.1), "workspace.resolutin_m"),
    "wrong type": (lambda d: d["base_station"].update(antennas="four"), "base_station.antennas"),
    "nan": (lambda d: d["workspace"].update(resolution_m=float("nan")), "resolution_m"),
    "negative size": (lambda d: d["workspace"].update(size_m=[-4, 3]), "workspace.size_m[0]"),
    "zero size": (lambda d: d["workspace"].update(size_m=[4, 0]), "workspace.size_m[1]"),
    "grid too large": (lambda d: d["workspace"].update(resolution_m=0.001), "fit in memory"),
    "start in obstacle": (lambda d: d["agent"].update(start_m=[1.8, 1.5]), "agent.start_m"),
    "goal outside": (lambda d: d["agent"].update(goal_m=[3.5, 3.5]), "agent.goal_m"),
    "start equals goal": (lambda d: d["agent"].update(goal_m=[0.5, 2.5]), "equals the start"),
    "unknown model": (lambda d: d.update(channel={"model": "magic"}), "channel.model"),
    "unknown shape": (
        lambda d: d["workspace"]["obstacles"].append({"shape": "hexagon"}),
        "unknown shape 'hexagon'",
    ),
    "unreachable goal": (
        lambda d: d["workspace"]["obstacles"].append(
            {"shape": "rectangle", "min_m": [2.6, 0.0], "max_m": [3.0, 3.0]}
        ),
        "cannot be reached",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
@pytest.mark.parametrize("command", ["validate", "solve"])
def test_bad_scenarios_fail_cleanly(runner, smoke_data, write_yaml, tmp_path, case, command):
    mutate, needle = BAD_SCENARIOS[case]
    mutate(smoke_data)
    path = write_yaml(smoke_data)
    out = tmp_path / "out"
    args = [command, path] + (["--out", out] if command == "solve" else [])
    result = _run(runner, *args)
    _assert_clean_failure(result, needle)
    assert str(path) in result.stderr  # names the file
    assert not out.exists()
    assert not list(tmp_path.glob(".out.partial-*"))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "the file is empty"),
        ("workspace: {size_m: [1, 2]\n", "YAML syntax error at line 2"),
        ("42\n", "must be a mapping"),
    ],
)
def test_malformed_files_fail_cleanly(runner, write_yaml, text, needle):
    path = write_yaml(text)
    _assert_clean_failure(_run(runner, "validate", path), str(path), needle)


def test_missing_file_fails_cleanly(runner, tmp_path):
    _assert_clean_failure(_run(runner, "solve", tmp_path / "none.yaml"), "no such file")


def test_unreadable_file_fails_cleanly(runner, write_yaml):
    path = write_yaml("name: x\n")
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    _assert_clean_failure(_run(runner, "validate", path), str(path), "cannot read")


def test_negative_seed_is_refused(runner):
    result = _run(runner, "validate", CONFIGS / "smoke.yaml", "--seed", "-3")
    _assert_clean_failure(result, "--seed")


def test_solve_writes_every_output(runner, tmp_path):
    out = tmp_path / "smoke"
    result = _run(runner, "solve", CONFIGS / "smoke.yaml", "--out", out, "--seed", "11")
    assert result.exit_code == 0, result.output
    for name in (
        "samples.parquet",
        "summary.parquet",
        "candidates.parquet",
        "channel.npz",
        "config.yaml",
        "manifest.json",
    ):
        assert (out / name).is_file(), name
    for name in ("solve", "start_circle", "channel", "robot"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
    assert not list((out / "figures").glob("*.pdf"))  # PNG unless asked for PDF
    samples = pd.read_parquet(out / "samples.parquet")
    assert list(samples.columns[:6]) == ["method", "s_m", "x_m", "y_m", "snr_db", "in_dcz"]
    summary = pd.read_parquet(out / "summary.parquet")
    assert list(summary.columns[:3]) == ["method", "status", "length_m"]
    for column in ("mean_snr_db", "min_snr_db", "dcz_fraction", "upsilon"):
        assert column in summary.columns
    assert set(summary["method"]) == {
        "blind",
        "blind_zf",
        "aware",
        "aware_zf",
        "aware_robot",
        "geodesic",
    }
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 11
    assert manifest["versions"]["hpfcan"]
    assert set(manifest["timings_s"]) >= {"context_s", "solve_pair_s"}
    resolved = yaml.safe_load((out / "config.yaml").read_text())
    assert resolved["seed"] == 11 and resolved["planner"]["start_directions"] == 72


def test_solve_refuses_non_empty_output_and_keeps_it(runner, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    result = _run(runner, "solve", CONFIGS / "smoke.yaml", "--out", out)
    _assert_clean_failure(result, "is not empty", "--overwrite")
    assert (out / "precious.txt").read_text() == "keep me"


def test_failed_overwrite_keeps_previous_results(runner, tmp_path, smoke_data, write_yaml):
    out = tmp_path / "res"
    assert (
        _run(runner, "solve", CONFIGS / "smoke.yaml", "--out", out, "--no-figures").exit_code == 0
    )
    before = (out / "summary.parquet").read_bytes()
    smoke_data["agent"]["start_m"] = [1.8, 1.5]  # inside the wall: fails after loading
    result = _run(runner, "solve", write_yaml(smoke_data), "--out", out, "--overwrite")
    _assert_clean_failure(result, "agent.start_m")
    assert (out / "summary.parquet").read_bytes() == before


def test_overwrite_replaces_results(runner, tmp_path):
    out = tmp_path / "res"
    assert (
        _run(runner, "solve", CONFIGS / "smoke.yaml", "--out", out, "--no-figures").exit_code == 0
    )
    result = _run(
        runner,
        "solve",
        CONFIGS / "smoke.yaml",
        "--out",
        out,
        "--no-figures",
        "--overwrite",
        "--seed",
        "5",
    )
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["seed"] == 5


def test_resolved_config_is_a_valid_scenario(runner, tmp_path):
    out = tmp_path / "res"
    assert (
        _run(runner, "solve", CONFIGS / "smoke.yaml", "--out", out, "--no-figures").exit_code == 0
    )
    result = _run(runner, "validate", out / "config.yaml")
    assert result.exit_code == 0, result.output
