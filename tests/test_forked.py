"""Figures drawn in forked children: every job once, balanced groups, the same files as drawn in
turn, and every failure of a child raised in the parent as it would be in turn."""

from __future__ import annotations

import errno
import os
import signal
import time
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ResultsError
from hpfcan.output.forked import Job, run_forked, split_jobs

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
        pid_file.write_text(str(os.getpid()))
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
