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

A :class:`Zygote` takes the preparation off the critical path: forked before the jobs exist
(at the start of a solve), it prepares (imports matplotlib) on another core while this
process computes, then receives the jobs pickled through a pipe and runs them as
:func:`run_forked` would, in its own place and in children forked from it. The jobs travel
with protocol 5 and out-of-band buffers: each contiguous array is written from its own memory
and read into the memory of the array the zygote unpickles (one copy, in the zygote). Its
failures surface here as a child's do (through one more hop), and ending it (an exception
here, Ctrl-C included) ends and reaps its children first: it answers SIGTERM by killing them
(SIGTERM is held while it forks, so no child escapes unregistered), and this process waits
for it.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import os
import pickle
import signal
import struct
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NoReturn

from hpfcan.errors import ResultsError

__all__ = ["CAN_FORK", "Job", "split_jobs", "run_forked", "Zygote"]

#: Whether this platform forks (POSIX); without it the jobs run in turn and no zygote starts.
CAN_FORK = hasattr(os, "fork")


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
    _run_all(jobs, workers, {})


def _run_all(jobs: Sequence[Job], workers: int, report: dict) -> None:
    """:func:`run_forked`; the name of a job that fails in this process is left in
    ``report["job"]`` (a zygote reports it)."""
    gc.freeze()
    try:
        _run_groups(split_jobs(jobs, workers), report)
    finally:
        gc.unfreeze()


def _run_named(jobs: Sequence[Job], report: dict) -> None:
    """Run `jobs` in turn, each one's name in ``report["job"]`` while it runs."""
    for job in jobs:
        report["job"] = job.name
        job.run()
    report.pop("job", None)


def _run_groups(groups: list[list[Job]], report: dict) -> None:
    if len(groups) == 1 or not CAN_FORK:
        _run_named([job for group in groups for job in group], report)
        return
    children: list[tuple[int, int, list[Job]]] = []  # (pid, read end of its pipe, its jobs)
    try:
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
        try:  # a zygote's SIGTERM waits until every child it forks is in `children`
            for group in groups[1:]:
                children.append(_fork(group))
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
        _run_named(groups[0], report)
        reports = [(_read_all(fd), group) for _, fd, group in children]
        for (pid, _, group), (raw, _) in zip(children, reports, strict=True):
            status = os.waitpid(pid, 0)[1]
            children = [c for c in children if c[0] != pid]
            _raise_from(raw, status, group)
    finally:
        for pid, fd, _ in children:
            _end(pid)
            os.close(fd)


def _fork_quietly() -> int:
    """``os.fork()``, without the warning Python 3.12+ gives beside other threads."""
    with warnings.catch_warnings():
        # Python 3.12+ warns on every fork of a process with more than one OS thread: here
        # the others are BLAS's idle pool (OpenBLAS resets it in a child), and a child only
        # draws with modules already imported, so it waits on no lock another thread holds.
        warnings.filterwarnings("ignore", "This process .* is multi-threaded", DeprecationWarning)
        return os.fork()


def _fork(group: list[Job]) -> tuple[int, int, list[Job]]:
    """Fork a child that runs `group` and reports on a pipe; return (pid, read end, group)."""
    read_fd, write_fd = os.pipe()
    pid = _fork_quietly()
    if pid == 0:  # the child: never returns
        os.close(read_fd)
        _serve(write_fd, functools.partial(_run_named, group))
    os.close(write_fd)
    return pid, read_fd, group


def _serve(write_fd: int, work: Callable[[dict], None]) -> NoReturn:
    """The body of a forked process: `work(report)`, its report (warnings, the failure)
    pickled on `write_fd`, then ``os._exit`` whatever happens: it never returns."""
    code = 2  # a report that cannot be sent: the exit code says it
    try:
        report, code = _outcome(work)
        with os.fdopen(write_fd, "wb") as pipe:
            pipe.write(pickle.dumps(report))
    except BaseException:  # noqa: BLE001 - the exit code says it
        pass
    finally:
        os._exit(code)


def _outcome(work: Callable[[dict], None]) -> tuple[dict, int]:
    """Run `work(report)` with SIGINT ignored (the parent answers Ctrl-C) and SIGTERM back
    to its default; return the report and the exit code (1: it failed)."""
    report: dict = {"warnings": []}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                work(report)
            finally:
                report["warnings"] = [(str(w.message), w.category) for w in caught]
    except BaseException as err:  # noqa: BLE001 - every failure goes back to the parent
        report["traceback"] = "".join(traceback.format_exception(err))
        report["message"] = f"{type(err).__name__}: {err}"
        with contextlib.suppress(Exception):  # an unpicklable one travels as its message
            report["error"] = pickle.loads(pickle.dumps(err))
        return report, 1
    return report, 0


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
    job = report.get("job", names)  # none: a zygote passing on its child's failure
    if err is None:
        raise ResultsError(f"{job}: {report['message']}")
    err.add_note(f"raised in the forked process drawing {job}:\n{report['traceback']}")
    raise err


def _end(pid: int) -> None:
    """Kill child `pid` (our own fork) if it still runs, and reap it."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(ChildProcessError):
        os.waitpid(pid, 0)


class _Stopped(BaseException):
    """SIGTERM reached a zygote: it ends its children (the `finally` of the groups) and leaves."""


def _stop(signum, frame) -> None:
    raise _Stopped


class Zygote:
    """A process forked now that runs `prepare()` at once, then the jobs :meth:`run` sends it.

    Use it as a context manager: leaving the block ends and reaps it (and its children) if
    it still runs. ``workers`` in :meth:`run` counts the zygote as one (it runs the first
    group itself, as :func:`run_forked` runs it in the calling process).
    """

    def __init__(self, prepare: Callable[[], None]) -> None:
        if not CAN_FORK:
            raise RuntimeError("a zygote needs os.fork")
        job_read, self._job_fd = os.pipe()
        self._report_fd, report_write = os.pipe()
        pid = _fork_quietly()
        if pid == 0:  # the zygote: never returns
            os.close(self._job_fd)
            os.close(self._report_fd)
            _serve(report_write, functools.partial(_zygote, prepare, job_read))
        os.close(job_read)
        os.close(report_write)
        self._pid: int | None = pid

    def run(self, jobs: Sequence[Job], workers: int) -> None:
        """Run every job of `jobs` in the zygote and its children (`workers` processes in all),
        as :func:`run_forked` would; a failure there is raised here."""
        if self._pid is None:
            raise RuntimeError("this zygote has already run its jobs or was closed")
        try:
            with contextlib.suppress(BrokenPipeError):  # it ended early: its report says why
                _send(self._job_fd, (list(jobs), workers))
            os.close(self._job_fd)
            self._job_fd = -1
            raw = _read_all(self._report_fd)
            status = os.waitpid(self._pid, 0)[1]
            self._pid = None
        finally:
            self.close()
        _raise_from(raw, status, list(jobs))

    def close(self) -> None:
        """End the zygote if it still runs (SIGTERM: it kills and reaps its children), reap
        it, close the pipes."""
        if self._pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self._pid, signal.SIGTERM)
        for fd in (self._job_fd, self._report_fd):
            if fd >= 0:
                os.close(fd)
        self._job_fd = self._report_fd = -1
        if self._pid is not None:
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self._pid, 0)
            self._pid = None

    def __enter__(self) -> Zygote:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _zygote(prepare: Callable[[], None], job_fd: int, report: dict) -> None:
    """The zygote's work: prepare, wait for the jobs, run them (nothing if none came)."""
    signal.signal(signal.SIGTERM, _stop)
    prepare()
    received = _receive(job_fd)
    os.close(job_fd)
    if received is not None:
        jobs, workers = received
        _run_all(jobs, workers, report)


#: Header of a message on a pipe: the number of out-of-band buffers, then each size [bytes].
_COUNT = struct.Struct("<Q")


def _send(fd: int, obj: object) -> None:
    """Write `obj` to `fd`: pickle protocol 5, arrays as out-of-band buffers from their memory."""
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    views = [buffer.raw() for buffer in buffers]
    sizes = [len(head), *(view.nbytes for view in views)]
    with os.fdopen(fd, "wb", closefd=False) as pipe:
        pipe.write(_COUNT.pack(len(views)) + struct.pack(f"<{len(sizes)}Q", *sizes))
        pipe.write(head)
        for view in views:
            pipe.write(view)


def _receive(fd: int) -> object | None:
    """What :func:`_send` wrote on `fd`, or None if the pipe closed before all of it came."""
    with os.fdopen(fd, "rb", closefd=False) as pipe:
        count = pipe.read(_COUNT.size)
        if len(count) < _COUNT.size:
            return None
        (n,) = _COUNT.unpack(count)
        raw_sizes = pipe.read(8 * (n + 1))
        if len(raw_sizes) < 8 * (n + 1):
            return None
        sizes = struct.unpack(f"<{n + 1}Q", raw_sizes)
        parts = [bytearray(size) for size in sizes]
        for part in parts:
            if pipe.readinto(part) != len(part):
                return None
    return pickle.loads(parts[0], buffers=parts[1:])
