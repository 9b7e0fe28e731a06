"""`hpfcan montecarlo` with held chunks: the signal tests signal a moment they saw, not a time.

``python -m tests.held_chunks HELD_DIR FIRST_HELD GUARDED montecarlo CONFIG --out DIR ...``
is the ``hpfcan`` command line with one change, made in the main process before the run: the
chunk function it sends to its workers. Chunks numbered below FIRST_HELD are computed as
always. A worker given a later chunk writes the empty file ``HELD_DIR/chunk-K.pid-P`` and then
computes nothing and waits until it is killed. So once a test has seen FIRST_HELD chunk files
and one such file per worker, the study can neither write another chunk nor finish before the
test's signal, however loaded the machine is.

GUARDED (``1`` or ``0``): whether the held chunk first calls
:func:`~hpfcan.study.workers.guard_worker`, as every real chunk does at its start (parent-death
watchdog on, SIGINT ignored). ``0`` stands for a worker that is still importing: nothing but
the signal mask it inherited keeps a Ctrl-C from it.

A held worker still alive after :data:`HOLD_LIMIT_S` exits (a test that failed to signal it
leaves no process behind for long); the study then fails instead of finishing.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from pathlib import Path

from hpfcan.study.tasks import StudySpec, compute_chunk
from hpfcan.study.workers import guard_worker

#: A held chunk gives up waiting for its test's signal after this long [s].
HOLD_LIMIT_S = 600.0
#: Exit status of a worker whose hold ran out.
HOLD_EXPIRED_EXIT_CODE = 76


def held_command(held_dir: Path, first_held: int, guarded: bool, *cli_args: str) -> list[str]:
    """The command line of an ``hpfcan`` run whose chunks from `first_held` on hold."""
    flags = [str(held_dir), str(first_held), "1" if guarded else "0"]
    return [sys.executable, "-m", "tests.held_chunks", *flags, *cli_args]


def held_files(held_dir: Path) -> list[Path]:
    """The announcements of the chunks held so far (one per worker that took one)."""
    return sorted(held_dir.glob("chunk-*.pid-*"))


def compute_or_hold(held_dir: str, first_held: int, guarded: bool, spec: StudySpec, chunk: int):
    """:func:`~hpfcan.study.tasks.compute_chunk` below `first_held`; from there on, hold."""
    if chunk < first_held:
        return compute_chunk(spec, chunk)
    if guarded:
        guard_worker(spec.owner)
    Path(held_dir, f"chunk-{chunk}.pid-{os.getpid()}").touch()
    deadline = time.monotonic() + HOLD_LIMIT_S
    while time.monotonic() < deadline:
        time.sleep(0.05)
    os._exit(HOLD_EXPIRED_EXIT_CODE)


def main(argv: list[str]) -> None:
    held_dir, first_held, guarded, *cli_args = argv
    import hpfcan.study.montecarlo as montecarlo
    from hpfcan.cli import main as hpfcan_main

    montecarlo.compute_chunk = functools.partial(
        compute_or_hold, held_dir, int(first_held), guarded == "1"
    )
    sys.argv = ["hpfcan", *cli_args]
    hpfcan_main()


if __name__ == "__main__":
    main(sys.argv[1:])
