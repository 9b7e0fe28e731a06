"""Exceptions that reach the user as one clear message (caught only in :mod:`hpfcan.cli`)."""

__all__ = [
    "HpfcanError",
    "ConfigError",
    "WorkspaceError",
    "SolverError",
    "ResultsError",
    "MissingDependencyError",
    "BackendError",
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
