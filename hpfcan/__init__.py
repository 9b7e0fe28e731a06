"""hpfcan: communication-aware navigation with harmonic potential fields.

The package follows the data flow, one subpackage per concept::

    scenario -> radio -> planning -> pipeline -> study -> cli
                            \\-> robot -> methods -/   output (tables, figures)

A notebook drives it through the names below (imported on first use, so ``import hpfcan``
stays cheap):

>>> import hpfcan
>>> cfg = hpfcan.parse_config(
...     {"name": "demo", "workspace": {"size_m": [4, 3], "resolution_m": 0.1},
...      "base_station": {"position_m": [2, 0]},
...      "agent": {"start_m": [0.5, 2.5], "goal_m": [3.5, 2.5]}})
>>> ctx = hpfcan.build_context(cfg)
>>> pair = hpfcan.solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
>>> sorted(pair.methods)
['aware', 'aware_zf', 'blind', 'blind_zf']
>>> pair.methods["blind"].status
'reached'
"""

from importlib import import_module

from hpfcan._version import __version__

#: public name -> module that defines it
_PUBLIC = {
    "ScenarioConfig": "hpfcan.scenario.config",
    "load_config": "hpfcan.scenario.config",
    "parse_config": "hpfcan.scenario.config",
    "ChannelMap": "hpfcan.radio.channel",
    "compute_channel_map": "hpfcan.radio.channel",
    "PlanningContext": "hpfcan.pipeline.context",
    "build_context": "hpfcan.pipeline.context",
    "PairResult": "hpfcan.pipeline.pair",
    "solve_pair": "hpfcan.pipeline.pair",
    "solve_pairs": "hpfcan.pipeline.pair",
    "run_solve": "hpfcan.study.solve",
    "run_montecarlo": "hpfcan.study.montecarlo",
    "run_plot": "hpfcan.study.report",
    "HpfcanError": "hpfcan.errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str):
    """Import a public name's module on first use (the extra methods are registered too)."""
    if name not in _PUBLIC:
        raise AttributeError(f"module 'hpfcan' has no attribute {name!r}")
    import_module("hpfcan.methods")  # registers aware_robot and geodesic with the pipeline
    value = getattr(import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
