"""hpfcan: communication-aware navigation with harmonic potential fields.

The data flow is one module per stage::

    config -> workspace -> channel -> potential -> trajectory -> metrics -> results / plots

`pipeline.run_scenario` wires the stages for `hpfcan solve`; the Monte-Carlo engine reuses
`pipeline.solve_pair` for every start/goal pair.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hpfcan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
