"""Input files: only regular files of a sane size are read.

A scenario or map path that names a device (``/dev/zero`` would be read until memory runs
out), a FIFO (reading blocks until someone writes), a socket or a directory is refused before
it is opened, and so is a file larger than the caller's limit. Symbolic links are followed:
what counts is the file they point to.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from hpfcan.errors import ConfigError

__all__ = ["check_input_file", "read_input_text"]


def _size(n_bytes: int) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes} B"


def check_input_file(path: str | Path, max_bytes: int, field: str | None = None) -> os.stat_result:
    """Raise ConfigError unless `path` is a readable regular file of at most `max_bytes`.

    Messages start with the path, preceded by `field` when given (e.g.
    ``"scenario.yaml: channel.path"``). Returns the file's status.
    """
    what = f"{field}: {path}" if field else str(path)
    try:
        status = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(f"{what}: no such file") from None
    except NotADirectoryError:
        raise ConfigError(f"{what}: a parent of the path is not a directory") from None
    except OSError as err:
        raise ConfigError(f"{what}: cannot read it ({err.strerror})") from None
    mode = status.st_mode
    if stat.S_ISDIR(mode):
        raise ConfigError(f"{what}: is a directory, expected a file")
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO (named pipe)"
            if stat.S_ISFIFO(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "not a regular file"
        )
        raise ConfigError(f"{what}: is {kind}; give the path of a regular file")
    if status.st_size > max_bytes:
        raise ConfigError(
            f"{what}: is {_size(status.st_size)}, more than the {_size(max_bytes)} "
            "accepted; is it the right file?"
        )
    return status


def read_input_text(path: str | Path, max_bytes: int) -> str:
    """The UTF-8 text of the regular file `path`, refused as for :func:`check_input_file`.

    The file is opened without blocking and read up to `max_bytes` + 1 bytes, so a file that
    is swapped for a FIFO or grows after the check still cannot hang or flood the reader.
    """
    check_input_file(path, max_bytes)
    what = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                raise ConfigError(f"{what}: is no longer a regular file")
            data = handle.read(max_bytes + 1)
    except OSError as err:
        raise ConfigError(f"{what}: cannot read it ({err.strerror})") from None
    if len(data) > max_bytes:
        raise ConfigError(f"{what}: is larger than the {_size(max_bytes)} accepted")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{what}: cannot read it as UTF-8 text (invalid byte at offset {err.start})"
        ) from None
