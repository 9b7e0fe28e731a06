"""Fault injection (issue 11): nothing lost, nothing mixed, one message per fault, no orphans.

Classes and what stands for the fault:

- data loss: --overwrite aimed at folders hpfcan did not write, or that a running study locks;
- silent mixing: edited input maps, chunks copied in from another study, stray, truncated,
  deleted and bit-flipped parts, a hand-edited plan;
- OS faults: a full disk (ENOSPC injected into the writes and renames), read-only folders
  (EROFS/EACCES injected: the suite may run as root, which ignores permissions), names too
  long, --out below a file or as a dangling symlink, `figures` as a file, staging folders of
  killed processes, a failure of the very last rename;
- processes: SIGKILL and SIGTERM of the main montecarlo process at seeded moments (workers
  gone within 5 s, resume equals a clean run), Ctrl-C (one line), a malformed scheduler.

Long variants (more kill moments) are marked slow.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ConfigError, ResultsError
from hpfcan.output.marker import MARKER, directory_lock, read_marker, verify_seal
from hpfcan.output.staging import staged_output
from hpfcan.study.chunkstore import ChunkStore
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import run_plot
from hpfcan.study.tasks import StudySpec, compute_chunk, input_digests
from tests.held_chunks import held_command, held_files
from tests.montecarlo_scenarios import TINY_SCENARIO, tiny_config, write_tiny_config

REPO = Path(__file__).resolve().parents[1]
#: A worker must be gone this long after its main process died [s] (issue 11).
WORKER_GRACE_S = 5.0
#: Give up waiting for a subprocess to write its first chunks (or to end) after this long [s]:
#: generous, a cold numba cache on a heavily loaded machine took 190 s to the first chunk.
START_TIMEOUT_S = 300.0


@pytest.fixture
def runner():
    return CliRunner(env={"COLUMNS": "120", "NO_COLOR": "1"})


def _one_line_error(result, *needles):
    """A clean failure: exit 1, one `error:` line holding every needle, no traceback."""
    assert result.exit_code == 1, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert "Traceback" not in result.output


def _tables(out_dir):
    return (
        pd.read_parquet(out_dir / "trajectories.parquet"),
        pd.read_parquet(out_dir / "samples.parquet"),
    )


def _assert_same_tables(a, b):
    for left, right in zip(_tables(a), _tables(b), strict=True):
        pd.testing.assert_frame_equal(left, right, check_exact=True)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


def _solve_args(config, out, *extra):
    return ["solve", str(config), "--out", str(out), "--no-figures", *extra]


@pytest.fixture(scope="module")
def reference_study(tmp_path_factory):
    """A clean 40-trajectory tiny study (5 chunks of 8) to compare repaired runs with."""
    out = tmp_path_factory.mktemp("reference") / "mc"
    run_montecarlo(tiny_config(), out, progress=False)
    return out


def _fresh_copy(study: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "mc"
    shutil.copytree(study, copy, symlinks=True)
    return copy


class _DiedError(Exception):
    """Stands for the process dying in the middle of a run."""


def _interrupted_study(out: Path, monkeypatch, cfg=None, chunks_done: int = 2) -> None:
    """A run that dies after `chunks_done` chunks were written (an unfinished directory)."""
    original = ChunkStore.write_chunk
    calls = []

    def dying(self, *args, **kwargs):
        if len(calls) == chunks_done:
            raise _DiedError
        calls.append(args[1])
        original(self, *args, **kwargs)

    monkeypatch.setattr(ChunkStore, "write_chunk", dying)
    with pytest.raises(_DiedError):
        run_montecarlo(cfg or tiny_config(), out, progress=False)
    monkeypatch.setattr(ChunkStore, "write_chunk", original)


# -- data loss ---------------------------------------------------------------------------------
def test_overwrite_refuses_a_folder_hpfcan_did_not_write(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "mine"
    out.mkdir()
    (out / "scenario.yaml").write_text("my scenario")
    (out / "notes.txt").write_text("my notes")
    before = _snapshot(out)
    result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
    _one_line_error(result, str(out), "not written by hpfcan", "--overwrite will not delete it")
    assert _snapshot(out) == before
    assert not list(tmp_path.glob(".mine.*"))


def test_overwrite_refuses_an_hpfcan_folder_with_foreign_files(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    (out / "notes.txt").write_text("added by hand")
    before = _snapshot(out)
    result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
    _one_line_error(result, "notes.txt", "hpfcan did not write")
    assert _snapshot(out) == before


def test_overwrite_replaces_an_hpfcan_folder_and_what_plot_added(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    assert runner.invoke(app, ["plot", str(out)]).exit_code == 0
    assert {"report.md", "figures/snr_distribution.png"} <= set(read_marker(out)["files"])
    result = runner.invoke(app, _solve_args(config, out, "--overwrite", "--seed", "5"))
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["seed"] == 5
    assert not (out / "report.md").exists() and verify_seal(out) == []
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_overwrite_honours_a_running_study_lock(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "mc"
    run_montecarlo(tiny_config(), out, progress=False)
    before = _snapshot(out)
    with directory_lock(out, "montecarlo", remove=True):
        result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
        _one_line_error(result, "another hpfcan montecarlo", "is writing into it")
    assert _snapshot(out) == before


def test_a_lock_taken_while_solve_ran_stops_the_swap(tmp_path):
    """The lock is checked again right before the old folder is replaced."""
    out = tmp_path / "out"
    with staged_output(out, "solve") as stage:
        (stage / "manifest.json").write_text("{}")
    busy = pytest.raises(ResultsError, match="is writing into it")
    with busy, staged_output(out, "solve", overwrite=True) as stage:
        (stage / "manifest.json").write_text('{"new": 1}')
        held = directory_lock(out, "montecarlo")
        held.__enter__()
    held.__exit__(None, None, None)
    assert (out / "manifest.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_solve_overwrite_is_refused_on_an_unfinished_study(runner, tmp_path, monkeypatch):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "mc"
    _interrupted_study(out, monkeypatch)
    before = _snapshot(out)
    result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
    _one_line_error(result, "unfinished hpfcan montecarlo run")
    assert _snapshot(out) == before


# -- silent mixing -----------------------------------------------------------------------------
def _write_map(path: Path, offset_db: float) -> None:
    """A CSV channel map on the tiny room's cell centres (SNR falling away from the BS)."""
    x, y = np.meshgrid(np.arange(30) * 0.1 + 0.05, np.arange(20) * 0.1 + 0.05)
    snr = 30.0 + offset_db - 8.0 * np.hypot(x - 0.6, y)
    pd.DataFrame({"x_m": x.ravel(), "y_m": y.ravel(), "snr_db": snr.ravel()}).to_csv(
        path, index=False
    )


def _file_config(folder: Path, map_name: str = "map.csv") -> Path:
    data = {
        **TINY_SCENARIO,
        "channel": {"model": "file", "path": map_name},
        "montecarlo": {**TINY_SCENARIO["montecarlo"], "trajectories": 16},
    }
    path = folder / "file-map.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_an_edited_map_is_another_study_and_a_moved_one_is_not(runner, tmp_path):
    from hpfcan.scenario.config import load_config

    _write_map(tmp_path / "map.csv", 0.0)
    config = _file_config(tmp_path)
    out = tmp_path / "mc"
    first = run_montecarlo(load_config(config), out, progress=False)

    _write_map(tmp_path / "map.csv", 6.0)  # same path, other contents
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(out), "--resume"])
    assert result.exit_code == 1 and "holds a different Monte-Carlo study" in result.output
    assert "input files.channel.path" in result.output and "Traceback" not in result.output

    _write_map(tmp_path / "moved.csv", 0.0)  # the first contents under another name
    moved = run_montecarlo(load_config(_file_config(tmp_path, "moved.csv")), out, resume=True)
    assert moved.computed_chunks == 0
    pd.testing.assert_frame_equal(moved.trajectories, first.trajectories, check_exact=True)


def test_a_worker_refuses_a_map_edited_after_planning(tmp_path):
    from hpfcan.scenario.config import load_config

    _write_map(tmp_path / "map.csv", 0.0)
    cfg = load_config(_file_config(tmp_path))
    inputs = tuple(input_digests(cfg).items())
    _write_map(tmp_path / "map.csv", 3.0)
    spec = StudySpec(cfg, 1, "edited-map-key", 16, 8, inputs, None)
    with pytest.raises(ConfigError, match="changed while the study ran"):
        compute_chunk(spec, 0)


def test_a_chunk_of_another_study_is_refused_by_name(tmp_path, monkeypatch):
    out = tmp_path / "mc"
    _interrupted_study(out, monkeypatch)
    other = tmp_path / "seed12"
    run_montecarlo(tiny_config().model_copy(update={"seed": 12}), other, progress=False)
    foreign = "chunks/trajectories-00003.parquet"
    shutil.copy(other / foreign, out / foreign)
    with pytest.raises(ResultsError, match=r"trajectories-00003\.parquet: belongs to another"):
        run_montecarlo(tiny_config(), out, resume=True, progress=False)
    assert (out / foreign).read_bytes() == (other / foreign).read_bytes()  # never deleted


@pytest.mark.parametrize("where", ["unfinished", "complete"])
def test_a_stray_part_is_refused_by_name(tmp_path, monkeypatch, reference_study, where):
    if where == "unfinished":
        out = tmp_path / "mc"
        _interrupted_study(out, monkeypatch)
    else:
        out = _fresh_copy(reference_study, tmp_path)
    stray = out / "samples.parquet" / "part-00099.parquet"
    shutil.copy(reference_study / "samples.parquet" / "part-00000.parquet", stray)
    with pytest.raises(ResultsError, match=r"part-00099\.parquet: no chunk of this study"):
        run_montecarlo(tiny_config(), out, resume=True, progress=False)
    assert stray.is_file()
    if where == "complete":
        assert ChunkStore(out).is_complete()  # refused before anything changed
        with pytest.raises(ResultsError, match=r"part-00099\.parquet: not written by this run"):
            run_plot(out)


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip_two_bytes(path: Path) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle] ^= 0xFF
    data[middle + 1] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("damage", "name"),
    [
        (_truncate, "samples.parquet/part-00002.parquet"),
        (Path.unlink, "samples.parquet/part-00004.parquet"),
        (_flip_two_bytes, "samples.parquet/part-00001.parquet"),
        (_flip_two_bytes, "chunks/trajectories-00003.parquet"),
        (_truncate, "trajectories.parquet"),
    ],
)
def test_a_damaged_complete_study_is_refused_by_plot_and_repaired_by_resume(
    tmp_path, reference_study, damage, name
):
    out = _fresh_copy(reference_study, tmp_path)
    damage(out / name)
    with pytest.raises(ResultsError, match=f"{name}: .*the results do not verify"):
        run_plot(out)
    repaired = run_montecarlo(tiny_config(), out, resume=True, progress=False)
    assert repaired.computed_chunks == (0 if name == "trajectories.parquet" else 1)
    assert any(name in line for line in repaired.repaired)
    _assert_same_tables(out, reference_study)
    assert verify_seal(out, ("chunks", "samples.parquet")) == []
    run_plot(out)


def test_a_damaged_chunk_of_an_unfinished_study_is_computed_again(
    tmp_path, monkeypatch, reference_study
):
    out = tmp_path / "mc"
    _interrupted_study(out, monkeypatch, chunks_done=3)
    _flip_two_bytes(out / "samples.parquet" / "part-00001.parquet")
    (out / "chunks" / "trajectories-00002.parquet").unlink()
    resumed = run_montecarlo(tiny_config(), out, resume=True, progress=False)
    assert resumed.computed_chunks == 4 and resumed.reused_chunks == 1
    assert "samples.parquet/part-00001.parquet" in resumed.repaired
    _assert_same_tables(out, reference_study)


@pytest.mark.parametrize(
    "edit", [{"trajectories": 51}, {"chunks": 7}, {"chunk_size": 10, "chunks": 4}]
)
def test_a_hand_edited_plan_is_refused(tmp_path, monkeypatch, edit):
    out = tmp_path / "mc"
    _interrupted_study(out, monkeypatch)
    plan_path = out / "chunks" / "plan.json"
    plan = json.loads(plan_path.read_text())
    plan_path.write_text(json.dumps({**plan, **edit}))
    with pytest.raises(ResultsError, match="plan.json: its chunk layout was edited"):
        run_montecarlo(tiny_config(), out, resume=True, progress=False)


# -- OS faults ---------------------------------------------------------------------------------
def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_while_solve_writes_a_table(runner, tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    before = _snapshot(out)

    def arrow_full(table, where, **kwargs):  # what pyarrow raises on a full disk
        raise OSError(f"Error writing bytes to file. Detail: [errno {errno.ENOSPC}] No space")

    monkeypatch.setattr(pq, "write_table", arrow_full)
    result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
    _one_line_error(result, "samples.parquet", "No space left on device", "the disk is full")
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


@pytest.mark.parametrize("fails", ["retire", "move"])
def test_a_failure_at_the_very_end_strands_nothing(runner, tmp_path, monkeypatch, fails):
    import hpfcan.output.staging as staging

    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    before = _snapshot(out)
    real_replace = os.replace

    def replace(src, dst):
        step = "move" if ".partial-" in str(src) else "retire"
        if step == fails:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(src), str(dst))
        real_replace(src, dst)

    monkeypatch.setattr(staging.os, "replace", replace)
    result = runner.invoke(app, _solve_args(config, out, "--overwrite"))
    _one_line_error(result, "No space left on device")
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


def test_full_disk_during_montecarlo_then_resume(runner, tmp_path, monkeypatch, reference_study):
    import hpfcan.study.chunkstore as chunkstore

    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "mc"
    real_write = chunkstore.write_table
    writes = []

    def filling_disk(frame, path, meta):
        writes.append(path)
        if len(writes) > 5:  # two chunks and a half fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real_write(frame, path, meta)

    monkeypatch.setattr(chunkstore, "write_table", filling_disk)
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(out)])
    _one_line_error(result, "No space left on device", "the disk is full", "--resume")
    assert not [p for p in out.rglob(".*.tmp")]
    monkeypatch.setattr(chunkstore, "write_table", real_write)
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(out), "--resume"])
    assert result.exit_code == 0, result.output
    _assert_same_tables(out, reference_study)


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES])
def test_read_only_output_folder(runner, tmp_path, monkeypatch, code):
    import tempfile

    config = write_tiny_config(tmp_path / "tiny.yaml")

    def refused(*_args, dir=None, **_kwargs):  # noqa: A002 - mkdtemp's own keyword
        raise OSError(code, os.strerror(code), dir)

    monkeypatch.setattr(tempfile, "mkdtemp", refused)
    result = runner.invoke(app, _solve_args(config, tmp_path / "out"))
    _one_line_error(result, str(tmp_path), os.strerror(code), "choose a location")


def test_read_only_montecarlo_folder(runner, tmp_path, monkeypatch):
    from pathlib import Path as _Path

    config = write_tiny_config(tmp_path / "tiny.yaml")
    real_mkdir = _Path.mkdir

    def read_only(self, *args, **kwargs):
        if self.name == "mc":
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(_Path, "mkdir", read_only)
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(tmp_path / "mc")])
    _one_line_error(result, "mc", "Read-only file system")


def test_bad_out_paths_are_one_line(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    (tmp_path / "a-file").write_text("x")
    cases = {
        tmp_path / "a-file" / "out": "is a file, not a directory",
        tmp_path / ("n" * 250): "the name is too long",
        tmp_path / "a-file": "exists and is not a directory",
    }
    for out, needle in cases.items():
        for command in (_solve_args(config, out), ["montecarlo", str(config), "--out", str(out)]):
            _one_line_error(runner.invoke(app, command), needle)
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    _one_line_error(runner.invoke(app, _solve_args(config, dangling)), "does not exist")
    assert not (tmp_path / "nowhere").exists()
    assert (tmp_path / "a-file").read_text() == "x"


def test_a_symlinked_out_replaces_the_target_and_keeps_the_link(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    target = tmp_path / "disk" / "results"
    target.parent.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    target.mkdir()
    assert runner.invoke(app, _solve_args(config, link)).exit_code == 0
    assert runner.invoke(app, _solve_args(config, link, "--overwrite")).exit_code == 0
    assert link.is_symlink() and (target / "manifest.json").is_file()
    mc_link = tmp_path / "mc-link"
    mc_link.symlink_to(tmp_path / "disk" / "mc", target_is_directory=True)
    (tmp_path / "disk" / "mc").mkdir()
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(mc_link)])
    assert result.exit_code == 0, result.output
    assert mc_link.is_symlink() and ChunkStore(tmp_path / "disk" / "mc").is_complete()


def test_figures_as_a_file_is_one_line(runner, tmp_path, reference_study):
    out = _fresh_copy(reference_study, tmp_path)
    (out / "figures").write_text("in the way")
    result = runner.invoke(app, ["plot", str(out)])
    _one_line_error(result, "figures", "move it away")
    assert (out / "figures").read_text() == "in the way"


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_staging_left_by_a_killed_run_is_cleaned_at_the_next_run(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    dead = _dead_pid()
    stale = tmp_path / f".out.partial-{dead}-abc123"
    stale.mkdir()
    (stale / MARKER).write_text("{}")
    (stale / "samples.parquet").write_text("half")
    empty = tmp_path / f".out.partial-{dead}-def456"
    empty.mkdir()
    foreign = tmp_path / ".out.partial-notes"  # not an hpfcan name: left alone
    foreign.mkdir()
    alive = tmp_path / f".out.partial-{os.getpid()}-ghi789"  # a live process's: left alone
    alive.mkdir()
    assert runner.invoke(app, _solve_args(config, out, "--overwrite")).exit_code == 0
    assert not stale.exists() and not empty.exists() and foreign.is_dir() and alive.is_dir()


def test_a_folder_retired_by_a_killed_run_is_put_back(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    before = _snapshot(out)
    retired = tmp_path / f".out.old-{_dead_pid()}"
    out.rename(retired)  # killed between its two renames: the old results are aside
    result = runner.invoke(app, _solve_args(config, out))
    assert result.exit_code == 1 and "is not empty" in result.output
    assert _snapshot(out) == before and not retired.exists()


def test_kill_9_of_solve_leaves_staging_that_the_next_run_removes(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hpfcan", *_solve_args(config, out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=REPO,
    )
    deadline = time.monotonic() + START_TIMEOUT_S
    while not list(tmp_path.glob(".out.partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, "solve ended too early"
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert list(tmp_path.glob(".out.partial-*")) and not out.exists()
    assert runner.invoke(app, _solve_args(config, out)).exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.yaml"]


# -- processes ---------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in found.stdout.split()]


def _worker_processes(pid: int) -> list[int]:
    """The children of `pid` that run chunks (multiprocessing's and loky's trackers left out)."""
    workers = []
    for child in _children(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:  # gone meanwhile
            continue
        if b"resource_tracker" not in command:
            workers.append(child)
    return workers


def _handles_sigint(pid: int) -> bool:
    """Whether `pid` has a SIGINT handler installed (Python's: it is past its first moments)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text(encoding="ascii")
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) & (1 << (signal.SIGINT - 1)))


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_gone(pids: list[int]) -> list[int]:
    deadline = time.monotonic() + WORKER_GRACE_S
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        time.sleep(0.05)
        alive = [pid for pid in alive if _running(pid)]
    return alive


def _start_held_study(
    config: Path, out: Path, first_held: int, guarded: bool, *options: str
) -> subprocess.Popen:
    """A montecarlo run whose chunks from `first_held` on hold (:mod:`tests.held_chunks`)."""
    held = out.parent / "held"
    held.mkdir()
    return subprocess.Popen(
        held_command(held, first_held, guarded, "montecarlo", str(config), "--out", str(out))
        + list(options),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=REPO,
        start_new_session=True,  # its own process group, as a terminal job has
        preexec_fn=_default_sigint,
    )


def _default_sigint() -> None:
    """SIGINT at its default in the study, as in a terminal's foreground job: a test suite run
    in the background (``make test &``) inherits SIGINT ignored, and Python then installs no
    handler, in the study or its workers."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _give_up(proc: subprocess.Popen, why: str) -> None:
    """Fail the test, leaving no process and no open pipe behind (later tests would see them)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    _, err = proc.communicate()
    pytest.fail(f"{why}: {err.decode()}")


def _chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("trajectories-*.parquet"))


def _wait_until_held(proc, out: Path, chunks: int, workers: int = 2) -> None:
    """Wait until `chunks` chunk files are written and `workers` workers hold a later chunk.

    The study then can neither write another chunk nor end before the test's signal.
    """
    held = out.parent / "held"
    deadline = time.monotonic() + START_TIMEOUT_S
    while len(_chunk_files(out)) < chunks or len(held_files(held)) < workers:
        if proc.poll() is not None:
            _give_up(proc, "the run ended before the signal")
        if time.monotonic() > deadline:
            _give_up(proc, f"the run wrote no {chunks} chunks and held no {workers} in time")
        time.sleep(0.01)
    assert len(_chunk_files(out)) == chunks


KILL_TRAJECTORIES = 160
KILL_CHUNK = 8


def _signal_study_and_resume(tmp_path, sig: int, after_chunks: int, *options: str) -> None:
    """Signal the main process after `after_chunks` chunks; workers go, resume equals clean.

    The signal lands while both workers are in a chunk (held, :mod:`tests.held_chunks`).
    """
    config = write_tiny_config(
        tmp_path / "tiny.yaml", trajectories=KILL_TRAJECTORIES, chunk_size=KILL_CHUNK, workers=2
    )
    out = tmp_path / "killed"
    proc = _start_held_study(config, out, after_chunks, True, *options)
    chunks = KILL_TRAJECTORIES // KILL_CHUNK
    _wait_until_held(proc, out, after_chunks, workers=min(2, chunks - after_chunks))
    workers = _worker_processes(proc.pid)
    os.kill(proc.pid, sig)
    proc.wait()
    proc.stderr.close()
    assert proc.returncode == -sig
    assert len(workers) == 2, "the study ran without its two worker processes"
    assert _wait_gone(workers) == [], "workers outlived their study"
    written = _snapshot(out)
    time.sleep(2 * 0.5)  # two watchdog periods: nothing may appear any more
    assert _snapshot(out) == written
    assert len(_chunk_files(out)) == after_chunks
    cfg = tiny_config(trajectories=KILL_TRAJECTORIES, chunk_size=KILL_CHUNK, workers=1)
    run_montecarlo(cfg, out, resume=True, progress=False)
    reference = tmp_path / "reference"
    run_montecarlo(cfg, reference, progress=False)
    _assert_same_tables(out, reference)


#: Seeded "random" kill moments (chunks written before the signal).
_MOMENTS = np.random.default_rng(20261216).integers(1, KILL_TRAJECTORIES // KILL_CHUNK, 6)


@pytest.mark.parametrize("backend", ["loky", pytest.param("dask", marks=pytest.mark.slow)])
def test_sigkill_of_the_main_process_stops_the_workers(tmp_path, backend):
    _signal_study_and_resume(tmp_path, signal.SIGKILL, int(_MOMENTS[0]), "--backend", backend)


@pytest.mark.slow
@pytest.mark.parametrize("moment", [int(m) for m in _MOMENTS[1:]])
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_signals_at_seeded_moments_then_resume(tmp_path, sig, moment):
    _signal_study_and_resume(tmp_path, sig, moment)


@pytest.mark.parametrize("backend", ["loky", pytest.param("dask", marks=pytest.mark.slow)])
@pytest.mark.parametrize("after_chunks", [0, 2])
def test_ctrl_c_prints_one_line(tmp_path, after_chunks, backend):
    """SIGINT to the whole process group, as a terminal sends it; chunks from `after_chunks` hold.

    2: once two chunks are written and both workers hold a later one (:mod:`tests.held_chunks`).
    0: as soon as both worker processes run Python (their SIGINT handler is installed), while
    they still import, before their first chunk (where
    :func:`~hpfcan.study.workers.guard_worker` ignores SIGINT): without the mask inherited from
    the main process they would print KeyboardInterrupt tracebacks. Every chunk holds, unguarded,
    so none is written and the run cannot end before the signal, however late it comes.
    """
    config = write_tiny_config(tmp_path / "tiny.yaml", trajectories=400, workers=2)
    out = tmp_path / "mc"
    proc = _start_held_study(config, out, after_chunks, after_chunks > 0, "--backend", backend)
    if after_chunks:
        _wait_until_held(proc, out, after_chunks)
    else:
        deadline = time.monotonic() + START_TIMEOUT_S
        while sum(map(_handles_sigint, _worker_processes(proc.pid))) < 2:
            if proc.poll() is not None:
                _give_up(proc, "the run ended before the signal")
            if time.monotonic() > deadline:
                _give_up(proc, "the run started no two workers in time")
            time.sleep(0.01)
    workers = _worker_processes(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        _give_up(proc, "the run did not end after its Ctrl-C")
    lines = err.decode().strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1, err.decode()
    assert lines[0].startswith("interrupted: ") and "--resume" in lines[0]
    assert _wait_gone(workers) == []
    assert len(_chunk_files(out)) == after_chunks


#: A 2-worker study in a process where every warning is an error (as under pytest), whose loky
#: workers were first told to count any memory growth as a leak: loky replaces each of them
#: after a chunk and warns from its manager thread. Prints the worker pids that sent chunks.
_REPLACED_WORKERS_STUDY = """
import json, sys, time, warnings
from joblib import Parallel, delayed
from tests.montecarlo_scenarios import tiny_config
from hpfcan.study.montecarlo import run_montecarlo

def leak_on_any_growth():
    from joblib.externals.loky import process_executor
    process_executor._MAX_MEMORY_LEAK_SIZE = -1
    time.sleep(0.5)  # both workers take one

warnings.simplefilter("error")
Parallel(n_jobs=2, backend="loky")(delayed(leak_on_any_growth)() for _ in range(2))
outcome = run_montecarlo(
    tiny_config(trajectories=40, chunk_size=2, workers=2), sys.argv[1], progress=False
)
print(json.dumps(sorted(outcome.manifest["peak_rss_mb"]["workers"])))
"""


_LEAKED_SEMAPHORE = """
from joblib.externals.loky.backend import resource_tracker
from hpfcan.study.workers import sigint_blocked
with sigint_blocked():  # starts the trackers, as a study's workers do
    pass
# what a Ctrl-C leaves when it ends the study before loky unregisters its queue's semaphore
resource_tracker.register("/hpfcan-test-semaphore-never-created", "semlock")
"""


def test_the_resource_tracker_cleans_up_after_an_interruption_silently():
    """The tracker unlinks what an interrupted study left registered without two warnings
    after the interruption's one message (it printed 'leaked semlock objects' and a
    FileNotFoundError; the Ctrl-C test failed on it now and then)."""
    done = subprocess.run(
        [sys.executable, "-c", _LEAKED_SEMAPHORE],
        capture_output=True,  # also waits for the tracker, which writes to the same stderr
        text=True,
        cwd=REPO,
        timeout=START_TIMEOUT_S,
    )
    assert done.returncode == 0 and done.stderr == "", done.stderr


def test_a_study_outlives_loky_replacing_its_workers(tmp_path, reference_study):
    """loky's "a worker stopped" warning, an error here, must not end its manager thread.

    It did with workers started ahead by a throw-away task (loky took their memory baseline
    before the first chunk's imports and compiles): the study then waited for ever.
    """
    out = tmp_path / "mc"
    done = subprocess.run(
        [sys.executable, "-c", _REPLACED_WORKERS_STUDY, str(out)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=START_TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr
    assert len(json.loads(done.stdout)) > 2, "loky replaced no worker: the test did not bite"
    _assert_same_tables(out, reference_study)


def test_a_malformed_scheduler_fails_before_anything_starts(runner, tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = tmp_path / "mc"
    result = runner.invoke(
        app, ["montecarlo", str(config), "--out", str(out), "--scheduler", "not an address"]
    )
    _one_line_error(result, "'not an address': not a Dask scheduler address")
    assert not out.exists()


# -- real file systems (a small tmpfs; needs permission to mount, i.e. root) -------------------
@pytest.fixture
def small_disk(tmp_path):
    """A 160 KiB tmpfs: a 40-trajectory tiny study (about 370 KiB) fills it halfway through."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode:
        pytest.skip("mounting a tmpfs needs root")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=True)


def _remount(disk: Path, options: str) -> None:
    subprocess.run(["mount", "-o", f"remount,{options}", str(disk)], check=True)


@pytest.mark.slow
def test_a_really_full_disk_during_montecarlo_then_resume(
    runner, tmp_path, small_disk, reference_study
):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    out = small_disk / "mc"
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(out)])
    _one_line_error(result, "No space left on device", "--resume")
    assert not list(out.rglob(".*.tmp"))
    _remount(small_disk, "size=4m")
    result = runner.invoke(app, ["montecarlo", str(config), "--out", str(out), "--resume"])
    assert result.exit_code == 0, result.output
    _assert_same_tables(out, reference_study)


@pytest.mark.slow
def test_a_really_read_only_file_system(runner, tmp_path, small_disk):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    _remount(small_disk, "ro")
    for command in (
        _solve_args(config, small_disk / "out"),
        ["montecarlo", str(config), "--out", str(small_disk / "mc")],
        ["calibrate", "--condition", "los", "--drops", "5", "--out", str(small_disk / "cal")],
    ):
        _one_line_error(runner.invoke(app, command), str(small_disk), "Read-only file system")
    assert list(small_disk.iterdir()) == []
