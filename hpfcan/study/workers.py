"""Worker processes that never outlive their study and never answer Ctrl-C themselves.

- Parent-death watchdog: the first chunk a worker process computes starts a daemon thread
  (:func:`guard_worker`) that checks every :data:`WATCHDOG_PERIOD_S` whether the study's main
  process (its ``(host, pid)``, :func:`owner`) is still there, and ends the worker with
  ``os._exit`` when it is not, whatever the main process died of (SIGKILL included). A worker
  that is a child of the main process watches ``os.getppid()`` (it changes the moment the
  parent dies, even before the parent is reaped); any other worker on the same host (a Dask
  worker under a nanny) watches the pid itself. Workers on other hosts belong to their
  cluster, not to the study, and are left alone. The main process is the only writer of the
  output directory, so a worker that is gone writes nothing.
- Ctrl-C: a terminal sends SIGINT to the whole process group, so workers would print their
  own KeyboardInterrupt tracebacks. :func:`sigint_blocked` blocks SIGINT in the main process
  while the backend starts its workers: the signal mask is inherited through fork and exec,
  so the workers never receive it, and a Ctrl-C pressed meanwhile is delivered to the main
  process when the block ends. :func:`guard_worker` also ignores SIGINT in workers started
  otherwise.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["WATCHDOG_PERIOD_S", "ORPHAN_EXIT_CODE", "owner", "guard_worker", "sigint_blocked"]

#: How often a worker checks that the study's main process is alive [s].
WATCHDOG_PERIOD_S = 0.5
#: Exit status of a worker that stopped because its study's main process is gone.
ORPHAN_EXIT_CODE = 75

_GUARD_LOCK = threading.Lock()
_guarded_for: tuple[str, int] | None = None


def owner() -> tuple[str, int]:
    """``(host name, pid)`` of this process, the owner of the study it runs."""
    return socket.gethostname(), os.getpid()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a killed process stays a zombie until its parent reaps it
        with open(f"/proc/{pid}/stat", encoding="ascii") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _watch(pid: int, is_parent: bool) -> None:
    while True:
        time.sleep(WATCHDOG_PERIOD_S)
        if (os.getppid() != pid) if is_parent else not _alive(pid):
            os._exit(ORPHAN_EXIT_CODE)


def guard_worker(study_owner: tuple[str, int] | None) -> None:
    """In a worker process: start the watchdog of `study_owner` (once) and ignore SIGINT.

    Does nothing in the owner process itself (one worker runs the chunks in-process), on
    another host, or when `study_owner` is None.
    """
    global _guarded_for
    if study_owner is None:
        return
    host, pid = study_owner
    if pid == os.getpid() or host != socket.gethostname():
        return
    with _GUARD_LOCK:
        if _guarded_for == study_owner:
            return
        _guarded_for = study_owner
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        threading.Thread(
            target=_watch, args=(pid, os.getppid() == pid), daemon=True, name="hpfcan-watchdog"
        ).start()


#: ``-W`` option of the resource trackers: their cleanup reports are not the user's business.
TRACKER_WARNING_FILTER = "ignore:resource_tracker:UserWarning"


@contextmanager
def sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread for the block (workers started meanwhile inherit it).

    The resource trackers of multiprocessing and loky are started first: CPython 3.11's
    starts with ``SIG_UNBLOCK`` of SIGINT in the calling thread, which would undo the block.
    They start with their own ``resource_tracker: ...`` warnings ignored
    (:data:`TRACKER_WARNING_FILTER`): when a Ctrl-C or a signal ends the study before loky
    unregisters its queue's semaphore, the tracker unlinks it, as is its job, and would print
    two warnings about it (the second because the semaphore is already gone) after the one
    message that the interruption gives.
    """
    from multiprocessing import resource_tracker

    sys.warnoptions.append(TRACKER_WARNING_FILTER)  # read into the trackers' command lines
    try:
        resource_tracker.ensure_running()
        try:
            from joblib.externals.loky.backend import resource_tracker as loky_tracker

            loky_tracker.ensure_running()
        except ImportError:  # joblib without its vendored loky: nothing to start
            pass
    finally:
        sys.warnoptions.remove(TRACKER_WARNING_FILTER)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
