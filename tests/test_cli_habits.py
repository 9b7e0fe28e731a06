"""Command-line habits: --version, -h, flags that accept what they show, overrides on every
command, montecarlo --overwrite / --extra-methods, the default scenario, 80-column tables,
DCZ shares in percent and the one-time numba note."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import typer
import yaml
from typer.testing import CliRunner

import hpfcan
from hpfcan.cli import app
from tests.conftest import CONFIGS

SMOKE = CONFIGS / "smoke.yaml"
COMMANDS = [c.name or c.callback.__name__ for c in app.registered_commands]
#: the least each command needs to parse its arguments
REQUIRED = {
    "plot": ["somewhere"],
    "calibrate": ["--condition", "los", "--drops", "1", "--out", "x"],
    "sweep": ["--param", "seed=1,2"],
}


@pytest.fixture
def narrow():
    """A runner whose terminal is 80 columns wide."""
    return CliRunner(env={"COLUMNS": "80", "NO_COLOR": "1"})


@pytest.fixture
def warm_jit(monkeypatch):
    monkeypatch.setattr("hpfcan.planning.trajectory.jit_cache_is_warm", lambda: True)


def _ok(result):
    assert result.exit_code == 0, result.output
    return result.output


def _clean_failure(result, *needles):
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    for needle in needles:
        assert needle in result.stderr, result.stderr


def _assert_fits(text: str, folder, width: int = 80):
    """Every line fits, but for those naming a file in `folder` (a path cannot be wrapped)."""
    wide = [line for line in text.splitlines() if len(line) > width and str(folder) not in line]
    assert not wide, "\n".join(wide)


# --- --version, -h ------------------------------------------------------------------------
def test_version_prints_the_package_version(runner):
    assert _ok(runner.invoke(app, ["--version"])).strip() == f"hpfcan {hpfcan.__version__}"


@pytest.mark.parametrize("command", [[], *([c] for c in COMMANDS)], ids=str)
def test_dash_h_is_help_everywhere(runner, command):
    short = _ok(runner.invoke(app, [*command, "-h"]))
    assert short == _ok(runner.invoke(app, [*command, "--help"]))
    assert "Example: hpfcan" in short


# --- boolean flags ---------------------------------------------------------------------------
def _bool_options(name):
    command = typer.main.get_command(app).commands[name]
    options = [p for p in command.params if p.param_type_name == "option"]
    return command, [p for p in options if p.is_flag]


@pytest.mark.parametrize("name", COMMANDS)
def test_every_boolean_flag_accepts_what_it_shows(name):
    command, flags = _bool_options(name)
    assert [f for f in flags if f.name != "help"] or name in ("validate", "plot")
    for option in flags:
        if option.name == "help":
            continue
        shown = [*option.opts, *option.secondary_opts]
        # a flag is shown as --x/--no-x, or is itself a --no-x switch
        assert option.secondary_opts or option.opts[0].startswith("--no-"), shown
        for spelling in shown:
            args = [*REQUIRED.get(name, []), spelling]
            with command.make_context(name, args) as ctx:
                expected = not spelling.startswith("--no-") or not option.secondary_opts
                assert ctx.params[option.name] is expected, (spelling, ctx.params)


def test_resume_and_no_resume_both_parse_for_montecarlo(runner, tmp_path, monkeypatch):
    seen = []

    def fake_run(cfg, out_dir, resume=False, progress=None, overwrite=False):
        seen.append(resume)
        raise hpfcan.HpfcanError("stop here")

    monkeypatch.setattr("hpfcan.study.montecarlo.run_montecarlo", fake_run)
    for flag in ("--resume", "--no-resume"):
        result = runner.invoke(app, ["montecarlo", str(SMOKE), flag, "--out", str(tmp_path / "o")])
        _clean_failure(result, "stop here")
    assert seen == [True, False]


# --- overrides on every command ------------------------------------------------------------
@pytest.mark.parametrize("command", ["validate", "solve", "montecarlo", "sweep"])
def test_a_bad_override_is_one_clear_error_on_every_command(runner, tmp_path, command):
    extra = {"sweep": ["--param", "seed=1,2"]}.get(command, [])
    out = [] if command == "validate" else ["--out", str(tmp_path / "o")]
    result = runner.invoke(app, [command, str(SMOKE), "planner.gama=2", *extra, *out])
    _clean_failure(result, "planner.gama: unknown field", "from the command line: planner.gama=2")
    assert not (tmp_path / "o").exists()  # nothing was written


def test_duplicate_override_keys_are_refused(runner):
    result = runner.invoke(app, ["validate", str(SMOKE), "seed=1", "seed=2"])
    _clean_failure(result, "seed is given twice")
    result = runner.invoke(app, ["validate", str(SMOKE), "seed=1", "--seed", "2"])
    _clean_failure(result, "the seed is given twice (--seed and seed=...)")
    result = runner.invoke(app, ["sweep", str(SMOKE), "--param", "seed=1,2", "--seed", "2"])
    _clean_failure(result, "the seed is given twice")


def test_validate_reports_the_bases_and_overrides(runner):
    output = _ok(runner.invoke(app, ["validate", str(SMOKE), "workspace.resolution_m=0.05"]))
    assert "80 x 60 cells" in output
    assert "with overrides: workspace.resolution_m=0.05" in output
    assert "extends" not in output
    output = _ok(runner.invoke(app, ["validate", str(CONFIGS / "paper-winner.yaml")]))
    assert f"extends: {CONFIGS / 'paper-cluttered.yaml'}" in output


def test_solve_records_overrides_in_config_and_manifest(runner, tmp_path, warm_jit):
    out = tmp_path / "o"
    overrides = ["planner.gamma_floor_db=-20", "radio.noise_power_dbm=-80"]
    _ok(runner.invoke(app, ["solve", str(SMOKE), *overrides, "--out", str(out), "--no-figures"]))
    written = yaml.safe_load((out / "config.yaml").read_text())
    assert written["planner"]["gamma_floor_db"] == -20.0
    assert written["radio"]["noise_power_dbm"] == -80.0
    assert "extends" not in written  # the effective, merged config
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["overrides"] == overrides
    assert manifest["config"] == written
    # the same scenario written out solves to the same numbers: the record is complete
    again = tmp_path / "again"
    _ok(
        runner.invoke(app, ["solve", str(out / "config.yaml"), "--out", str(again), "--no-figures"])
    )
    pd.testing.assert_frame_equal(
        pd.read_parquet(out / "summary.parquet"), pd.read_parquet(again / "summary.parquet")
    )


# --- the default scenario ------------------------------------------------------------------
def test_solve_without_a_config_says_which_scenario_it_runs(runner, monkeypatch, warm_jit):
    seen = {}

    def fake_run(cfg, out_dir, **kwargs):
        seen["cfg"] = cfg
        raise hpfcan.HpfcanError("stop here")

    monkeypatch.setattr("hpfcan.study.solve.run_solve", fake_run)
    result = runner.invoke(app, ["solve", "workspace.resolution_m=0.1"])
    _clean_failure(result, "stop here")
    assert "running the shipped default scenario paper-cluttered.yaml" in result.stdout
    default = hpfcan.load_config()
    assert seen["cfg"].name == default.name == "paper-cluttered"
    assert seen["cfg"].workspace.resolution_m == 0.1  # the override applies to the default
    assert seen["cfg"].workspace.obstacles == default.workspace.obstacles


# --- montecarlo --overwrite and --extra-methods ---------------------------------------------
def _mc(runner, out, *extra):
    args = ["montecarlo", str(SMOKE), "--trajectories", "3", "--workers", "1", "--out", str(out)]
    return runner.invoke(app, [*args, *extra])


def test_montecarlo_overwrite_replaces_only_what_hpfcan_wrote(runner, tmp_path, warm_jit):
    out = tmp_path / "mc"
    _ok(_mc(runner, out))
    _clean_failure(_mc(runner, out, "seed=8"), "is not empty")
    _ok(_mc(runner, out, "seed=8", "--overwrite"))
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 8 and manifest["overrides"] == ["seed=8"]
    assert pd.read_parquet(out / "trajectories.parquet")["trajectory_id"].nunique() == 3
    assert not list(tmp_path.glob(".mc.old-*"))  # the old run is gone, nothing stranded
    (out / "notes.txt").write_text("mine")
    _clean_failure(_mc(runner, out, "--overwrite"), "hpfcan did not write", "notes.txt")
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "manifest.json").read_text())["seed"] == 8  # old run intact
    _clean_failure(_mc(runner, out, "--overwrite", "--resume"), "give one")


def test_montecarlo_overwrite_refuses_a_folder_hpfcan_did_not_write(runner, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("keep")
    _clean_failure(_mc(runner, out, "--overwrite"), "was not written by hpfcan")
    assert (out / "thesis.tex").read_text() == "keep"


def test_montecarlo_extra_methods_option(runner, tmp_path, warm_jit):
    out = tmp_path / "mc"
    _ok(_mc(runner, out, "--extra-methods", "geodesic,aware_robot"))
    table = pd.read_parquet(out / "trajectories.parquet")
    assert set(table["method"]) == {
        "blind",
        "blind_zf",
        "aware",
        "aware_zf",
        "geodesic",
        "aware_robot",
    }
    _clean_failure(_mc(runner, tmp_path / "x", "--extra-methods", "magic"), "--extra-methods")


def test_resume_with_other_overrides_is_refused(runner, tmp_path, warm_jit):
    out = tmp_path / "mc"
    _ok(_mc(runner, out))
    (out / "manifest.json").unlink()  # as if interrupted before the end
    result = _mc(runner, out, "--resume", "radio.noise_power_dbm=-80")
    _clean_failure(result, "different Monte-Carlo study", "radio.noise_power_dbm")
    resumed = _ok(_mc(runner, out, "--resume", "montecarlo.workers=1"))  # may differ
    assert "computed 0, reused 3" in " ".join(resumed.split())  # nothing recomputed


def test_resume_with_other_code_is_refused(runner, tmp_path, warm_jit, monkeypatch):
    """One version number covers many builds (every commit of a development tree): a study is
    resumed only by the code that started it, which the refusal names."""
    from hpfcan._version import source_sha256
    from hpfcan.output import provenance
    from hpfcan.study import chunkstore, tasks

    out = tmp_path / "mc"
    _ok(_mc(runner, out))
    (out / "manifest.json").unlink()  # as if interrupted before the end
    plan = json.loads((out / "chunks" / "plan.json").read_text())
    assert plan["provenance"]["versions"]["hpfcan_source_sha256"] == source_sha256()

    def files():  # all but the lock that a run takes on the directory
        return {
            p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".hpfcan.lock"
        }

    before = files()
    other = "f" * 64
    for module in (tasks, chunkstore, provenance):
        monkeypatch.setattr(module, "source_sha256", lambda: other)
    result = _mc(runner, out, "--resume")
    _clean_failure(result, "different Monte-Carlo study", "hpfcan code")
    assert f"(code {source_sha256()[:12]}) in the directory" in result.stderr
    assert f"(code {other[:12]}) now" in result.stderr
    assert files() == before  # nothing written or removed
    monkeypatch.undo()
    resumed = _ok(_mc(runner, out, "--resume"))
    assert "computed 0, reused 3" in " ".join(resumed.split())


def test_the_code_digest_follows_code_and_data_not_caches(tmp_path, monkeypatch):
    from hpfcan import _version

    (tmp_path / "data").mkdir()
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "data" / "map.yaml").write_text("a: 1\n")
    (tmp_path / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"1")
    (tmp_path / "notes.txt").write_text("not code")
    monkeypatch.setattr(_version, "_PACKAGE", tmp_path)
    digest = _version.source_sha256.__wrapped__

    first = digest()
    (tmp_path / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"2")
    (tmp_path / "notes.txt").write_text("other notes")
    assert digest() == first
    (tmp_path / "a.py").write_text("x = 2\n")
    assert digest() != first
    (tmp_path / "a.py").write_text("x = 1\n")
    assert digest() == first
    (tmp_path / "data" / "map.yaml").write_text("a: 2\n")
    assert digest() != first
    (tmp_path / "data" / "map.yaml").write_text("a: 1\n")
    (tmp_path / "b.py").write_text("")
    assert digest() != first  # a new empty module counts


# --- console tables: 80 columns, DCZ in percent -------------------------------------------------
def test_console_tables_fit_80_columns_and_show_dcz_in_percent(narrow, tmp_path, warm_jit):
    solve_out, mc_out = tmp_path / "solve", tmp_path / "mc"
    solved = _ok(narrow.invoke(app, ["solve", str(SMOKE), "--out", str(solve_out), "--no-figures"]))
    _assert_fits(solved, tmp_path)
    summary = pd.read_parquet(solve_out / "summary.parquet")
    lines = solved.splitlines()
    header = next(k for k, line in enumerate(lines) if line.startswith("method"))
    assert lines[header + 1].split()[3] == "[%]"  # the unit row under "DCZ"
    for k, row in enumerate(summary.itertuples()):
        cells = lines[header + 2 + k].split()
        assert cells[0] == row.method
        assert cells[5] == f"{100 * row.dcz_fraction:.1f}"
    for command in (
        ["validate", str(SMOKE)],
        ["montecarlo", str(SMOKE), "--trajectories", "4", "--workers", "1", "--out", str(mc_out)],
        ["plot", str(mc_out), "--figures", "none"],
    ):
        _assert_fits(_ok(narrow.invoke(app, command)), tmp_path)
    report = (mc_out / "report.md").read_text()
    assert " %" in report  # the markdown report gives shares in percent


def test_numba_note_only_while_the_cache_is_cold(runner, tmp_path, monkeypatch):
    def solve(out):
        args = ["solve", str(SMOKE), "--out", str(tmp_path / out), "--no-figures"]
        return _ok(runner.invoke(app, args))

    monkeypatch.setattr("hpfcan.planning.trajectory.jit_cache_is_warm", lambda: False)
    cold = solve("a")
    assert cold.count("numba compiles") == 1
    note = next(line for line in cold.splitlines() if "numba compiles" in line)
    assert len(note) <= 80  # one line in a CI log
    monkeypatch.setattr("hpfcan.planning.trajectory.jit_cache_is_warm", lambda: True)
    assert "numba compiles" not in solve("b")


def test_the_jit_cache_check_sees_the_compiled_tracer():
    from hpfcan.planning.trajectory import jit_cache_is_warm

    # this suite has traced paths before (or does now), so numba wrote the tracer's cache
    hpfcan.solve_pair(hpfcan.build_context(hpfcan.load_config(SMOKE)), (0.5, 2.5), (3.5, 2.5))
    assert jit_cache_is_warm()
