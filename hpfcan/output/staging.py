"""Output directories filled atomically, replacing only what hpfcan wrote.

Everything is written into a hidden staging folder ``.NAME.partial-PID-<random suffix>`` beside the
target and moved into place only when complete and sealed (:mod:`hpfcan.output.marker`), so
an interrupted run never leaves a folder that looks finished. An existing target is replaced
only when hpfcan wrote it and nothing else is in it
(:func:`~hpfcan.output.marker.check_replaceable`) and no other hpfcan process holds its lock;
the old folder is renamed aside (``.NAME.old-PID``) and removed only after the new one is in
place. If that last step fails,
the old folder is put back and the staging folder removed, so nothing is stranded.
A process killed with SIGKILL cannot tidy up: the next run on the same target removes the
staging folders of dead processes and puts back an old folder whose replacement never arrived.

A symbolic link as the target is followed: the results replace the directory it points to and
the link stays. A link that points nowhere is refused.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from hpfcan.errors import ResultsError
from hpfcan.output.marker import (
    MARKER,
    check_replaceable,
    directory_lock,
    lock_holder,
    read_marker,
    seal,
)

__all__ = ["staged_output", "resolve_out_dir", "clean_stale", "remove_replaceable"]

#: Longest target name whose staging name still fits a 255-byte file name.
_STAGING_NAME_ROOM = 32


def resolve_out_dir(out_dir: str | Path) -> Path:
    """The directory an ``--out`` path stands for, or a :class:`ResultsError` saying why not.

    A symbolic link is followed (a dangling one refused); an existing non-directory, a
    regular file among the parents and a name longer than the file system allows are refused.
    """
    out_dir = Path(out_dir)
    if out_dir.is_symlink():
        target = out_dir.resolve()
        if not target.exists():
            raise ResultsError(
                f"{out_dir}: is a symbolic link to {target}, which does not exist; create that "
                "directory or remove the link"
            )
        out_dir = target
    if out_dir.exists() and not out_dir.is_dir():
        raise ResultsError(f"{out_dir}: exists and is not a directory; choose another --out")
    parent = out_dir.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ResultsError(
            f"{out_dir}: {parent} is a file, not a directory, so nothing can be written below "
            "it; choose another --out"
        )
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
    except OSError:
        name_max = 255
    too_long = [p for p in out_dir.parts if len(os.fsencode(p)) > name_max]
    if too_long or len(os.fsencode(out_dir.name)) + _STAGING_NAME_ROOM > name_max:
        raise ResultsError(
            f"{out_dir}: the name is too long for the file system (at most "
            f"{name_max - _STAGING_NAME_ROOM} bytes per folder name here); choose a shorter --out"
        )
    return out_dir


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return pid > 0


def _owner_pid(path: Path, tag: str) -> int | None:
    """PID in a name ``.NAME.TAG-PID[-<random suffix>]``, or None."""
    head = path.name.rsplit(f".{tag}-", 1)[-1].split("-", 1)[0]
    return int(head) if head.isdigit() else None


def clean_stale(out_dir: Path) -> None:
    """Remove staging folders of dead processes beside `out_dir`; put back a stranded old one.

    Only folders hpfcan made are touched: a staging folder is removed when it is empty or
    carries the marker, an old folder is restored or removed only when it carries the marker.
    """
    parent = out_dir.parent
    if not parent.is_dir():
        return
    for staging in parent.glob(f".{out_dir.name}.partial-*"):
        pid = _owner_pid(staging, "partial")
        if pid is None or _pid_alive(pid) or not staging.is_dir():
            continue
        if not any(staging.iterdir()) or (staging / MARKER).is_file():
            shutil.rmtree(staging, ignore_errors=True)
    for retired in parent.glob(f".{out_dir.name}.old-*"):
        pid = _owner_pid(retired, "old")
        if pid is None or _pid_alive(pid) or read_marker(retired) is None:
            continue
        if out_dir.exists():
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(retired, out_dir)


@contextmanager
def staged_output(out_dir: str | Path, kind: str, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging folder; on success it is sealed as a `kind` output and replaces `out_dir`.

    An existing non-empty `out_dir` is refused unless `overwrite` is set, and then only when
    hpfcan wrote it (see the module docstring); it is replaced only after the new results are
    complete. On error the staging folder is removed and `out_dir` is left as it was.
    """
    out_dir = resolve_out_dir(out_dir)
    clean_stale(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        if not overwrite:
            raise ResultsError(
                f"{out_dir}: is not empty; choose another --out or pass --overwrite to replace it"
            )
        _check_free_to_replace(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(
        tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.partial-{os.getpid()}-")
    )
    try:
        staging.chmod(0o755)
        yield staging
        seal(staging, kind)
        _move_into_place(staging, out_dir, kind)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _check_free_to_replace(out_dir: Path) -> None:
    """ResultsError unless `out_dir` is an hpfcan output (:func:`check_replaceable`) that no
    other process is writing into (its lock)."""
    check_replaceable(out_dir)
    holder = lock_holder(out_dir)
    if holder:
        raise ResultsError(
            f"{out_dir}: another {holder} is writing into it; wait for it to finish or choose "
            "another --out"
        )


def remove_replaceable(out_dir: Path, purpose: str) -> None:
    """Delete the hpfcan output `out_dir` after the checks of ``--overwrite``.

    Refused (ResultsError, nothing deleted) unless :func:`check_replaceable` passes and no
    other process holds its lock; the folder is first renamed to a hidden ``.old-PID`` sibling
    (restored by :func:`clean_stale` should this process die before it is gone).
    """
    _check_free_to_replace(out_dir)
    with directory_lock(out_dir, purpose, remove=True):
        check_replaceable(out_dir)
        retired = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, retired)
    shutil.rmtree(retired, ignore_errors=True)


def _move_into_place(staging: Path, out_dir: Path, kind: str) -> None:
    """Rename `staging` to `out_dir`, retiring (and at the end removing) an existing `out_dir`."""
    if not out_dir.exists():
        os.replace(staging, out_dir)
        return
    with ExitStack() as stack:
        if any(out_dir.iterdir()):
            stack.enter_context(directory_lock(out_dir, f"{kind} --overwrite", remove=True))
            check_replaceable(out_dir)  # again: files may have arrived while this job ran
        retired = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, retired)
        try:
            os.replace(staging, out_dir)
        except OSError as err:
            os.replace(retired, out_dir)
            if err.errno in (errno.ENOTEMPTY, errno.EEXIST):
                raise ResultsError(f"{out_dir}: appeared while this run was writing") from None
            raise
    shutil.rmtree(retired, ignore_errors=True)
