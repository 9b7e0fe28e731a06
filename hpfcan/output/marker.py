"""Which directories hpfcan wrote, what is in them, and who is writing into them now.

The marker. Every output directory of `solve`, `montecarlo` and `calibrate` carries a hidden
JSON file ``.hpfcan``::

    {"kind": "solve" | "montecarlo" | "calibrate", "format": 1, "hpfcan": "0.x",
     "files": {"samples.parquet": {"sha256": "...", "bytes": 1234}, ...}}

``files`` is the seal: every file the job (and `hpfcan plot` after it) wrote, relative to the
directory, with its SHA-256 and size, recorded once the file is complete. hpfcan deletes or
replaces a directory only when it carries this marker, a ``manifest.json`` and nothing that
is not sealed (:func:`check_replaceable`), and `hpfcan plot` reads only what verifies against
the seal (:func:`verify_seal`).

The lock. A job that writes into a directory over a long time (`montecarlo`) holds an
exclusive ``flock`` on ``DIR/.hpfcan.lock`` (:func:`directory_lock`); every other command that
would write into or replace the directory takes the same lock first and is refused while it
is held. The kernel drops the lock with its process, even on SIGKILL.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hpfcan._version import __version__
from hpfcan.errors import ResultsError
from hpfcan.output.atomic import write_json_atomic

__all__ = [
    "MARKER",
    "MARKER_FORMAT",
    "LOCK",
    "file_digest",
    "write_marker",
    "read_marker",
    "seal",
    "add_to_seal",
    "verify_seal",
    "check_replaceable",
    "directory_lock",
    "lock_holder",
]

MARKER = ".hpfcan"
MARKER_FORMAT = 1
LOCK = ".hpfcan.lock"
_BLOCK = 1 << 20


def file_digest(path: str | Path) -> dict[str, Any]:
    """``{"sha256": hex digest, "bytes": size}`` of a file, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    size = 0
    with open(path, "rb") as handle:
        while block := handle.read(_BLOCK):
            digest.update(block)
            size += len(block)
    return {"sha256": digest.hexdigest(), "bytes": size}


def write_marker(directory: str | Path, kind: str, files: dict[str, Any] | None = None) -> None:
    """Mark `directory` as an hpfcan `kind` output whose sealed files are `files`."""
    data = {"kind": kind, "format": MARKER_FORMAT, "hpfcan": __version__, "files": files or {}}
    write_json_atomic(data, Path(directory) / MARKER)


def read_marker(directory: str | Path) -> dict[str, Any] | None:
    """The marker of `directory`, or None when it has none (or one hpfcan cannot read)."""
    path = Path(directory) / MARKER
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != MARKER_FORMAT:
        return None
    if not isinstance(data.get("kind"), str) or not isinstance(data.get("files"), dict):
        return None
    return data


def _visible_files(root: Path) -> list[str]:
    """Every regular file below `root` whose path has no hidden component, relative, sorted."""
    found = []
    for path in root.rglob("*"):
        relative = path.relative_to(root)
        if any(part.startswith(".") for part in relative.parts):
            continue
        if path.is_file() or path.is_symlink():
            found.append(relative.as_posix())
    return sorted(found)


def seal(directory: str | Path, kind: str, names: Iterable[str] | None = None) -> dict[str, Any]:
    """Record the files `names` (default: every visible file) of `directory` in its marker.

    Only files this job wrote may be sealed: a job that writes into a directory others may
    also use passes its own `names`.
    """
    root = Path(directory)
    names = _visible_files(root) if names is None else sorted(names)
    files = {name: file_digest(root / name) for name in names}
    write_marker(root, kind, files)
    return files


def add_to_seal(directory: str | Path, paths: Iterable[str | Path]) -> None:
    """Add files this process just wrote into a sealed `directory` (e.g. figures) to its seal."""
    root = Path(directory)
    marker = read_marker(root)
    if marker is None:
        raise ResultsError(f"{root}: carries no hpfcan marker ({MARKER}); not written by hpfcan")
    for path in paths:
        name = Path(path).resolve().relative_to(root.resolve()).as_posix()
        marker["files"][name] = file_digest(root / name)
    write_marker(root, marker["kind"], marker["files"])


def verify_seal(directory: str | Path, strict_folders: tuple[str, ...] = ()) -> list[str]:
    """Problems of a sealed directory, one line each (empty when every sealed file verifies).

    A sealed file that is missing, of another size or another SHA-256 is a problem; so is any
    visible file inside one of `strict_folders` that is not sealed (e.g. a stray part in
    ``samples.parquet/``, which a reader of the folder would merge).
    """
    root = Path(directory)
    marker = read_marker(root)
    if marker is None:
        return [f"{root}: carries no readable hpfcan marker ({MARKER})"]
    problems = []
    for name, expected in sorted(marker["files"].items()):
        path = root / name
        if not path.is_file():
            problems.append(f"{path}: missing")
            continue
        actual = file_digest(path)
        if actual["bytes"] != expected.get("bytes"):
            problems.append(
                f"{path}: truncated or changed ({actual['bytes']} bytes, "
                f"{expected.get('bytes')} written)"
            )
        elif actual["sha256"] != expected.get("sha256"):
            problems.append(f"{path}: corrupt (its SHA-256 differs from the one written)")
    for folder in strict_folders:
        for name in _visible_files(root / folder) if (root / folder).is_dir() else []:
            if f"{folder}/{name}" not in marker["files"]:
                problems.append(f"{root / folder / name}: not written by this run")
    return problems


def check_replaceable(directory: str | Path) -> None:
    """Raise unless `directory` is empty or an hpfcan output holding only its own files."""
    root = Path(directory)
    if not any(root.iterdir()):
        return
    marker = read_marker(root)
    if marker is None:
        raise ResultsError(
            f"{root}: was not written by hpfcan (no {MARKER} marker), so --overwrite will not "
            "delete it; move its contents away or choose another --out"
        )
    if not (root / "manifest.json").is_file():
        raise ResultsError(
            f"{root}: holds an unfinished hpfcan {marker['kind']} run (no manifest.json), so "
            "--overwrite will not delete it; finish it, move it away or choose another --out"
        )
    foreign = [name for name in _visible_files(root) if name not in marker["files"]]
    if foreign:
        listed = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" * (len(foreign) > 5))
        raise ResultsError(
            f"{root}: holds files hpfcan did not write ({listed}), so --overwrite will not "
            "delete it; move them away or choose another --out"
        )


@contextmanager
def directory_lock(directory: str | Path, purpose: str, remove: bool = False) -> Iterator[None]:
    """Hold the exclusive lock of `directory` for the block; refuse if another process holds it.

    `purpose` names what the holder does (shown to a second process that is refused); with
    `remove` the lock file is deleted at the end of the block (while still held).
    """
    import fcntl

    root = Path(directory)
    path = root / LOCK
    with open(path, "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "hpfcan process"
            raise ResultsError(
                f"{root}: another {holder} is writing into it; wait for it to finish or choose "
                "another --out"
            ) from None
        handle.seek(0)
        handle.truncate(0)
        handle.write(f"hpfcan {purpose} (pid {os.getpid()})\n")
        handle.flush()
        try:
            yield
        finally:
            if remove:
                path.unlink(missing_ok=True)


def lock_holder(directory: str | Path) -> str | None:
    """Who holds the lock of `directory` (None when nobody does or there is no lock file)."""
    import fcntl

    path = Path(directory) / LOCK
    if not path.is_file():
        return None
    with open(path, encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return handle.read().strip() or "hpfcan process"
        return None
