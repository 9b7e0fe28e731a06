"""Figures drawn in forked children: every job once, balanced groups, the same files as drawn in
turn, and every failure of a child raised in the parent as it would be in turn."""

from __future__ import annotations

import errno
import functools
import os
import signal
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ResultsError
from hpfcan.output.forked import Job, Zygote, run_forked, split_jobs

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


def _jobs(costs):
    return [Job(f"job {k}", cost, lambda: None) for k, cost in enumerate(costs)]


def test_split_jobs_balances_the_cost_and_keeps_every_job_once_in_order():
    jobs = _jobs([0.29, 0.16, 0.24, 0.30, 0.18])  # the solve figures' costs
    groups = split_jobs(jobs, 2)
    assert sorted(job.name for group in groups for job in group) == sorted(j.name for j in jobs)
    loads = [sum(job.cost for job in group) for group in groups]
    assert max(loads) - min(loads) <= 0.30  # no better than the largest job can promise
    assert max(loads) == pytest.approx(0.64)  # longest first, each to the least loaded
    for group in groups:
        order = [jobs.index(job) for job in group]
        assert order == sorted(order)
    assert split_jobs(jobs, 1) == [jobs]
    assert len(split_jobs(jobs[:2], 8)) == 2  # never an empty group


def _pid_job(folder: Path, k: int) -> Job:
    return Job(f"job {k}", 1.0, lambda: (folder / f"{k}").write_text(str(os.getpid())))


def test_every_job_runs_once_and_the_groups_run_in_separate_processes(tmp_path):
    run_forked([_pid_job(tmp_path, k) for k in range(5)], workers=2)
    pids = {int((tmp_path / f"{k}").read_text()) for k in range(5)}
    assert len(pids) == 2 and os.getpid() in pids
    run_forked([_pid_job(tmp_path / "..", 9)], workers=2)  # one job: run here
    assert int((tmp_path / ".." / "9").read_text()) == os.getpid()


def _child_raises(err: BaseException) -> list[Job]:
    """Two jobs; the child's (the costlier one goes to this process) raises `err`."""

    def fail():
        raise err

    return [Job("figure here", 2.0, lambda: None), Job("figure there", 1.0, fail)]


def test_an_os_error_in_a_child_is_the_same_os_error_here():
    full = OSError(errno.ENOSPC, "No space left on device", "/out/figures/robot.png")
    with pytest.raises(OSError) as caught:
        run_forked(_child_raises(full), workers=2)
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == full.filename
    assert any("forked process drawing figure there" in n for n in caught.value.__notes__)


def test_a_bug_in_a_child_keeps_its_type_and_traceback():
    with pytest.raises(ZeroDivisionError) as caught:
        run_forked(_child_raises(ZeroDivisionError("division by zero")), workers=2)
    assert "Traceback" in caught.value.__notes__[0] and "fail" in caught.value.__notes__[0]


class _UnpicklableError(Exception):
    def __reduce__(self):
        raise TypeError("this exception cannot be pickled")


def test_an_exception_that_cannot_travel_becomes_one_message():
    with pytest.raises(ResultsError, match="figure there: _UnpicklableError: x and y"):
        run_forked(_child_raises(_UnpicklableError("x and y")), workers=2)


def test_a_child_killed_by_a_signal_is_named():
    def killed():
        os.kill(os.getpid(), signal.SIGKILL)

    jobs = [Job("figure here", 2.0, lambda: None), Job("figure robot", 1.0, killed)]
    with pytest.raises(ResultsError, match="figure robot was ended by signal SIGKILL"):
        run_forked(jobs, workers=2)


def test_warnings_of_a_child_are_raised_here():
    def warns():
        warnings.warn("a tick label was cut", UserWarning, stacklevel=1)

    with pytest.warns(UserWarning, match="a tick label was cut"):
        run_forked([Job("here", 2.0, lambda: None), Job("there", 1.0, warns)], workers=2)


def test_a_failure_here_ends_the_children_at_once(tmp_path):
    pid_file = tmp_path / "child"

    def slow():
        # renamed into place: the parent, which waits for the file, never reads it half written
        pid_file.with_suffix(".tmp").write_text(str(os.getpid()))
        pid_file.with_suffix(".tmp").replace(pid_file)
        time.sleep(60)
        (tmp_path / "late").write_text("written after the parent gave up")

    def fail_after_the_child_started():
        while not pid_file.exists():
            time.sleep(0.01)
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_forked([Job("here", 2.0, fail_after_the_child_started), Job("there", 1.0, slow)], 2)
    assert time.perf_counter() - t0 < 20
    with pytest.raises(ProcessLookupError):  # killed and reaped: no zombie either
        os.kill(int(pid_file.read_text()), 0)
    assert not (tmp_path / "late").exists()


def _run_solve(out: Path, *options: str):
    return CliRunner().invoke(
        app, ["solve", str(CONFIGS / "smoke.yaml"), "--out", str(out), *options]
    )


def test_forked_figures_are_the_bytes_of_figures_drawn_in_turn(tmp_path, monkeypatch):
    import hpfcan.study.resources as resources

    files = {}
    for cores in (1, 2):
        monkeypatch.setattr(resources, "usable_cores", lambda cores=cores: cores)
        out = tmp_path / f"cores-{cores}"
        result = _run_solve(out, "--figures", "png,pdf")
        assert result.exit_code == 0, result.output
        files[cores] = {p.name: p.read_bytes() for p in (out / "figures").iterdir()}
    assert len(files[1]) == 10 and not [n for n in files[2] if n.startswith(".")]
    assert files[2] == files[1]


def test_a_figure_failing_in_a_child_is_one_error_line_and_the_old_results_stay(
    tmp_path, monkeypatch
):
    import hpfcan.output.figures as figures
    import hpfcan.study.resources as resources

    out = tmp_path / "out"
    assert _run_solve(out).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    monkeypatch.setattr(resources, "usable_cores", lambda: 2)

    from hpfcan.study.solve import FIGURE_COSTS

    names = ("solve", "start_circle", "channel", "robot", "geodesic")  # as solve draws them
    figure_jobs = [Job(name, FIGURE_COSTS[name], None) for name in names]
    name = split_jobs(figure_jobs, 2)[1][0].name  # a figure a child draws
    failed_in = tmp_path.parent / "failed-in"

    def disk_full(*args):
        failed_in.write_text(str(os.getpid()))
        raise OSError(errno.ENOSPC, "No space left on device", str(out / f"figures/{name}.png"))

    monkeypatch.setattr(figures, f"{name}_figure", disk_full)
    result = _run_solve(out, "--overwrite")
    assert int(failed_in.read_text()) != os.getpid()  # it failed in a forked child
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == [
        f"error: {out}/figures/{name}.png: No space left on device (the disk is full; free "
        "some space and run the command again)"
    ]
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left


def test_the_heap_is_frozen_while_the_jobs_run_and_thawed_after(tmp_path):
    """The collections between figures then traverse only the figures' own objects."""
    import gc

    seen = []
    run_forked([Job("here", 1.0, lambda: seen.append(gc.get_freeze_count()))], workers=1)
    assert seen[0] > 1000 and gc.get_freeze_count() == 0


def test_forking_beside_other_threads_warns_nothing():
    """Python 3.12+ warns on a fork beside other threads (BLAS's pool is always there)."""
    import threading

    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            run_forked([Job("here", 2.0, lambda: None), Job("there", 1.0, lambda: None)], 2)
    finally:
        stop.set()
        other.join()


# --------------------------------------------------------------------------- the zygote

_PREPARED: dict[str, int] = {}  # set by _prepare in a zygote, inherited by its children


def _prepare(folder: Path, seconds: float = 0.0) -> None:
    """A zygote's preparation: note its pid (children inherit it), take `seconds`, and write
    `preparing` (before) and `prepared` (after) with its pid."""
    _PREPARED["pid"] = os.getpid()
    for name, pause in (("preparing", seconds), ("prepared", 0.0)):
        (folder / f"{name}.tmp").write_text(str(os.getpid()))
        (folder / f"{name}.tmp").rename(folder / name)  # whole when it appears
        time.sleep(pause)


def _wait_for(path: Path) -> None:
    deadline = time.monotonic() + 60
    while not path.exists():
        assert time.monotonic() < deadline, path
        time.sleep(0.01)


def _write_pids(path: Path) -> None:
    """A zygote's job: write this process's pid and the pid the preparation ran in."""
    path.write_text(f"{os.getpid()} {_PREPARED.get('pid')}")


def _zygote_jobs(folder: Path, run, count: int = 5) -> list[Job]:
    return [Job(f"job {k}", 1.0, functools.partial(run, folder / f"{k}")) for k in range(count)]


def test_a_zygote_prepares_while_this_process_works_then_runs_every_job_in_its_processes(
    tmp_path,
):
    with Zygote(functools.partial(_prepare, tmp_path)) as zygote:
        _wait_for(tmp_path / "prepared")  # prepared before any job was sent
        zygote_pid = int((tmp_path / "prepared").read_text())
        assert zygote_pid != os.getpid()
        zygote.run(_zygote_jobs(tmp_path, _write_pids), workers=2)
    ran = [tuple(map(int, (tmp_path / f"{k}").read_text().split())) for k in range(5)]
    assert {prepared for _, prepared in ran} == {zygote_pid}  # the children inherit it
    assert {pid for pid, _ in ran} - {zygote_pid} and zygote_pid in {pid for pid, _ in ran}
    assert len({pid for pid, _ in ran}) == 2 and os.getpid() not in {pid for pid, _ in ran}
    with pytest.raises(ProcessLookupError):  # reaped
        os.kill(zygote_pid, 0)


def _save_arrays(path: Path, arrays: dict) -> None:
    np.savez(path, **arrays)


def test_arrays_reach_the_zygote_intact(tmp_path):
    rng = np.random.default_rng(3)
    big = rng.normal(size=(700, 900))  # 5 MB: out of band, larger than a pipe's buffer
    arrays = {
        "big": big,
        "strided": big[::3, 1::2],  # not contiguous: travels in band
        "fortran": np.asfortranarray(big[:50, :70]),
        "empty": np.zeros((0, 3)),
        "complex": (big[:20] + 1j * big[20:40]).astype(np.complex64),
        "flags": big[:30] > 0,
    }
    jobs = [Job("arrays", 1.0, functools.partial(_save_arrays, tmp_path / "got.npz", arrays))]
    with Zygote(lambda: None) as zygote:
        zygote.run(jobs, workers=2)
    with np.load(tmp_path / "got.npz") as got:
        assert sorted(got.files) == sorted(arrays)
        for name, array in arrays.items():
            assert got[name].dtype == array.dtype and got[name].shape == array.shape, name
            np.testing.assert_array_equal(got[name], array, err_msg=name)


def _raise(err: BaseException) -> None:
    raise err


def _raise_unpicklable() -> None:
    raise _UnpicklableError("x and y")


def _kill_self() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def _warn(message: str) -> None:
    warnings.warn(message, UserWarning, stacklevel=1)


def _jobs_failing_with(run) -> list[Job]:
    """Two jobs for two workers: `run` in the zygote's child, a no-op in the zygote."""
    return [Job("figure here", 2.0, _noop), Job("figure there", 1.0, run)]


def _noop() -> None:
    pass


def _run_in_zygote(jobs: list[Job], workers: int = 2) -> None:
    with Zygote(lambda: None) as zygote:
        zygote.run(jobs, workers)


def test_failures_in_a_zygote_and_its_children_surface_here_as_from_forked_children():
    full = OSError(errno.ENOSPC, "No space left on device", "/out/figures/robot.png")
    for jobs in (  # in the zygote's child, and in the zygote itself (the costlier job)
        _jobs_failing_with(functools.partial(_raise, full)),
        [Job("figure there", 2.0, functools.partial(_raise, full)), Job("x", 1.0, _noop)],
    ):
        with pytest.raises(OSError) as caught:
            _run_in_zygote(jobs)
        assert caught.value.errno == errno.ENOSPC and caught.value.filename == full.filename
        assert any("forked process drawing figure there" in n for n in caught.value.__notes__)
    with pytest.raises(ResultsError, match="figure there: _UnpicklableError: x and y"):
        _run_in_zygote([Job("figure there", 1.0, _raise_unpicklable)])
    with pytest.raises(ResultsError, match="figure there was ended by signal SIGKILL"):
        _run_in_zygote(_jobs_failing_with(_kill_self))
    with pytest.warns(UserWarning, match="a tick label was cut"):
        _run_in_zygote(_jobs_failing_with(functools.partial(_warn, "a tick label was cut")))


def test_a_zygote_killed_by_a_signal_is_named(tmp_path):
    with Zygote(lambda: None) as zygote:
        jobs = _zygote_jobs(tmp_path, _write_pids, count=2)
        os.kill(zygote._pid, signal.SIGKILL)
        with pytest.raises(ResultsError, match="job 0, job 1 was ended by signal SIGKILL"):
            zygote.run(jobs, workers=2)
    assert not list(tmp_path.iterdir())


def _sleep_then_write(folder: Path, name: str, interrupt: int | None) -> None:
    """Write this pid, (one of them) send SIGINT to `interrupt` once both pids are written,
    sleep, and write a file nobody should see."""
    (folder / f"{name}.tmp").write_text(str(os.getpid()))
    (folder / f"{name}.tmp").rename(folder / f"{name}.pid")  # whole when it appears
    while interrupt is not None and len(list(folder.glob("*.pid"))) < 2:
        time.sleep(0.01)
    if interrupt is not None:
        os.kill(interrupt, signal.SIGINT)
    time.sleep(60)
    (folder / f"{name}.late").write_text("written after the parent gave up")


def test_ctrl_c_here_ends_the_zygote_and_its_children_at_once(tmp_path):
    jobs = [
        Job("here", 2.0, functools.partial(_sleep_then_write, tmp_path, "zygote", None)),
        Job("there", 1.0, functools.partial(_sleep_then_write, tmp_path, "child", os.getpid())),
    ]
    # Python's own Ctrl-C handler, also when the suite runs in the background with SIGINT ignored
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt), Zygote(lambda: None) as zygote:
            zygote.run(jobs, workers=2)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - t0 < 20
    for name in ("zygote", "child"):  # killed and reaped: no zombie either
        with pytest.raises(ProcessLookupError):
            os.kill(int((tmp_path / f"{name}.pid").read_text()), 0)
    assert not list(tmp_path.glob("*.late"))


def test_a_zygote_closed_while_it_prepares_ends_at_once(tmp_path):
    """As when the compute fails or Ctrl-C comes before the figures."""
    t0 = time.perf_counter()
    zygote = Zygote(functools.partial(_prepare, tmp_path, 60.0))
    _wait_for(tmp_path / "preparing")
    pid = int((tmp_path / "preparing").read_text())
    zygote.close()
    assert time.perf_counter() - t0 < 20
    with pytest.raises(ProcessLookupError):  # reaped
        os.kill(pid, 0)
    assert not (tmp_path / "prepared").exists()
    with pytest.raises(RuntimeError, match="closed"):
        zygote.run([Job("late", 1.0, _noop)], workers=2)


def test_a_solve_without_figures_or_on_one_core_forks_nothing(tmp_path, monkeypatch):
    import hpfcan.study.resources as resources

    def no_fork():
        raise AssertionError("forked")

    monkeypatch.setattr(os, "fork", no_fork)
    monkeypatch.setattr(resources, "usable_cores", lambda: 2)
    result = _run_solve(tmp_path / "none", "--figures", "none")
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "none" / "figures").exists()
    monkeypatch.setattr(resources, "usable_cores", lambda: 1)
    result = _run_solve(tmp_path / "one-core")
    assert result.exit_code == 0, result.output
    assert len(list((tmp_path / "one-core" / "figures").glob("*.png"))) == 5


def test_a_solve_on_two_cores_draws_without_importing_matplotlib_here(tmp_path):
    """The zygote imports matplotlib and draws; this process only computes."""
    import subprocess
    import sys

    code = (
        "import os, sys\n"
        "import hpfcan.study.resources as resources\n"
        "resources.usable_cores = lambda: 2\n"
        "from hpfcan.cli import app\n"
        f"app(['solve', {str(CONFIGS / 'smoke.yaml')!r}, '--out', {str(tmp_path / 'out')!r}],"
        " standalone_mode=False)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"
    assert len(list((tmp_path / "out" / "figures").glob("*.png"))) == 5
