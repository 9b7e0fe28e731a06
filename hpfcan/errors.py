"""Exceptions that reach the user as one clear message (caught only in :mod:`hpfcan.cli`)."""

import errno

__all__ = [
    "HpfcanError",
    "ConfigError",
    "WorkspaceError",
    "SolverError",
    "ResultsError",
    "MissingDependencyError",
    "BackendError",
    "os_error_message",
]


class HpfcanError(Exception):
    """Base class: a problem with the user's input or data, never a bug."""


class ConfigError(HpfcanError):
    """The scenario file is missing, unreadable, malformed or inconsistent."""


class WorkspaceError(HpfcanError):
    """The workspace cannot be built or the agent cannot be placed in it."""


class SolverError(HpfcanError):
    """A numerical stage failed (singular system, maximum principle violated, ...)."""


class ResultsError(HpfcanError):
    """An output directory or result file is missing, foreign or inconsistent."""


class MissingDependencyError(HpfcanError):
    """An optional dependency that the requested feature needs is not installed."""


class BackendError(HpfcanError):
    """The parallel backend (e.g. a Dask scheduler) cannot be started or reached."""


#: What to do about an operating-system error, by errno.
_OS_ADVICE = {
    errno.ENOSPC: "the disk is full; free some space and run the command again",
    errno.EDQUOT: "the disk quota is used up; free some space and run the command again",
    errno.EACCES: "permission denied; choose a location you can write to or fix its permissions",
    errno.EPERM: "operation not permitted; choose a location you can write to",
    errno.EROFS: "the file system is read-only; choose a location on a writable one",
    errno.ENAMETOOLONG: "the name is too long for the file system; choose a shorter one",
    errno.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
    errno.EEXIST: "a file is in the way of a folder hpfcan writes; move it away",
    errno.EISDIR: "a folder is where hpfcan writes a file; move it away",
    errno.ELOOP: "too many levels of symbolic links; fix the link",
    errno.ENOENT: "no such file or folder; check the path",
    errno.EIO: "input/output error of the device; check the disk",
    errno.EMFILE: "too many open files; raise the limit (ulimit -n) or use fewer workers",
}


def os_error_message(err: OSError) -> str:
    """One line for an :class:`OSError`: the path(s), the system's reason and what to do."""
    where = ": ".join(str(name) for name in (err.filename, err.filename2) if name is not None)
    reason = err.strerror or str(err)
    advice = _OS_ADVICE.get(err.errno or -1, "check the path and its file system")
    return f"{where or 'a file operation'}: {reason} ({advice})"
