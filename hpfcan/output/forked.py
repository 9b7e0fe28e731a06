"""Independent jobs (figures) run in forked child processes, as if run one after the other.

When a solve's compute is finished its figures are independent of each other: each job draws
one figure and writes its files. :func:`run_forked` splits the jobs into `workers` groups of
about equal estimated cost (longest first, each to the least loaded group; ties to the
earlier group), runs the first group in this process and each other group in a child forked
from it. A child shares every computed array and the imported matplotlib without copying
them (copy-on-write), so it starts drawing at once; nothing is pickled on the way in.

The heap that exists when the jobs start is frozen (``gc.freeze``) while they run: the
collections that free each figure's reference cycles then traverse only the jobs' own
objects (a full collection over a solve's heap, some 2 x 10^5 objects, costs about 0.1 s,
per figure), and the children's collections leave the shared pages unwritten.

A job's outcome does not depend on where it runs: the same code draws the same pixels, so
the files are the same bytes as drawn in turn. Failures surface as they would in turn:

- An exception raised by a job in a child is sent back (pickled) and raised again here, the
  child's traceback attached as a note; warnings a child's jobs raise are raised again here.
  An exception that cannot be pickled becomes a :class:`~hpfcan.errors.ResultsError`
  naming the job and carrying the child's message.
- A child that ends without a word (killed by a signal, out of memory) is a
  :class:`~hpfcan.errors.ResultsError` naming its jobs and the signal.
- An exception in this process, Ctrl-C included, first ends and reaps every child (SIGKILL),
  so none writes after the caller has removed its staging folder.

Children ignore SIGINT (a terminal's Ctrl-C reaches the whole process group; this process
alone answers it) and leave with ``os._exit``, so they never flush this process's buffers or
run its exit handlers a second time. Without ``os.fork`` (or with one worker, or one job)
the jobs run here in turn.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pickle
import signal
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hpfcan.errors import ResultsError

__all__ = ["Job", "split_jobs", "run_forked"]


@dataclass(frozen=True)
class Job:
    """One independent piece of work: `run` takes no argument; `cost` is its estimated share
    (any unit, the same for all jobs of one call)."""

    name: str
    cost: float
    run: Callable[[], object]


def split_jobs(jobs: Sequence[Job], workers: int) -> list[list[Job]]:
    """`jobs` in at most `workers` non-empty groups of about equal total cost (greedy: the
    costliest job first, each to the group with the least cost so far, the first such group
    on a tie); within a group, jobs keep their given order."""
    groups: list[list[int]] = [[] for _ in range(max(1, min(workers, len(jobs))))]
    loads = [0.0] * len(groups)
    for k in sorted(range(len(jobs)), key=lambda k: -jobs[k].cost):
        target = loads.index(min(loads))
        groups[target].append(k)
        loads[target] += jobs[k].cost
    return [[jobs[k] for k in sorted(group)] for group in groups if group]


def run_forked(jobs: Sequence[Job], workers: int) -> None:
    """Run every job of `jobs`, in `workers` processes (this one and forked children)."""
    gc.freeze()
    try:
        _run_groups(split_jobs(jobs, workers))
    finally:
        gc.unfreeze()


def _run_groups(groups: list[list[Job]]) -> None:
    if len(groups) == 1 or not hasattr(os, "fork"):
        for group in groups:
            for job in group:
                job.run()
        return
    children: list[tuple[int, int, list[Job]]] = []  # (pid, read end of its pipe, its jobs)
    try:
        for group in groups[1:]:
            children.append(_fork(group))
        for job in groups[0]:
            job.run()
        reports = [(_read_all(fd), group) for _, fd, group in children]
        for (pid, _, group), (report, _) in zip(children, reports, strict=True):
            status = os.waitpid(pid, 0)[1]
            children = [c for c in children if c[0] != pid]
            _raise_from(report, status, group)
    finally:
        for pid, fd, _ in children:
            _end(pid)
            os.close(fd)


def _fork(group: list[Job]) -> tuple[int, int, list[Job]]:
    """Fork a child that runs `group` and reports on a pipe; return (pid, read end, group)."""
    read_fd, write_fd = os.pipe()
    with warnings.catch_warnings():
        # Python 3.12+ warns on every fork of a process with more than one OS thread: here
        # the others are BLAS's idle pool (OpenBLAS resets it in a child), and a child only
        # draws with modules already imported, so it waits on no lock another thread holds.
        warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read_fd)
        _child(group, write_fd)
    os.close(write_fd)
    return pid, read_fd, group


def _child(group: list[Job], write_fd: int) -> None:
    code = 0
    report: dict = {"warnings": []}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                for job in group:
                    report["job"] = job.name
                    job.run()
            finally:
                report["warnings"] = [(str(w.message), w.category) for w in caught]
        report.pop("job")
    except BaseException as err:  # noqa: BLE001 - every failure goes back to the parent
        code = 1
        report["traceback"] = "".join(traceback.format_exception(err))
        report["message"] = f"{type(err).__name__}: {err}"
        with contextlib.suppress(Exception):  # an unpicklable one travels as its message
            report["error"] = pickle.loads(pickle.dumps(err))
    try:
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(pickle.dumps(report))
    except BaseException:  # noqa: BLE001 - a report that cannot be sent: the exit code says it
        code = code or 2
    finally:
        os._exit(code)


def _read_all(fd: int) -> bytes:
    chunks = []
    while chunk := os.read(fd, 1 << 16):
        chunks.append(chunk)
    return b"".join(chunks)


def _raise_from(raw: bytes, status: int, group: list[Job]) -> None:
    """Raise here what a child reported (its warnings first), or why it said nothing."""
    names = ", ".join(job.name for job in group)
    try:
        report = pickle.loads(raw) if raw else None
    except Exception:  # noqa: BLE001 - a torn report is a child that did not finish
        report = None
    if report is None:
        if os.WIFSIGNALED(status):
            how = f"was ended by signal {signal.Signals(os.WTERMSIG(status)).name}"
        else:
            how = f"exited with status {os.waitstatus_to_exitcode(status)}"
        raise ResultsError(
            f"the process drawing {names} {how} before it finished (out of memory?); "
            "nothing was written"
        )
    for message, category in report["warnings"]:
        warnings.warn(message, category, stacklevel=3)
    if "message" not in report:
        return
    err = report.get("error")
    if err is None:
        raise ResultsError(f"{report['job']}: {report['message']}")
    err.add_note(f"raised in the forked process drawing {report['job']}:\n{report['traceback']}")
    raise err


def _end(pid: int) -> None:
    """Kill child `pid` (our own fork) if it still runs, and reap it."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)
