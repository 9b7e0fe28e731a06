"""The pipeline: map-level context once, then one call per start/goal pair.

- :mod:`.context`: :func:`build_context` (workspace, channel map, factored aware and blind
  operators), the part that depends on the map only.
- :mod:`.pair`: :func:`solve_pair`, one start/goal pair through every stage.
- :mod:`.methods`: the methods a pair is scored by, their results, the extra-method registry.
- :mod:`.metrics`: the metrics of one path's SNR samples (DCZ share, Upsilon, ...).

`hpfcan solve` calls :func:`solve_pair` once; the Monte-Carlo engine calls it for every pair.
Extra methods (:mod:`hpfcan.methods`) register themselves; the pipeline never imports them.

May import: hpfcan.errors, hpfcan.scenario, hpfcan.radio, hpfcan.planning
"""

from hpfcan.pipeline.context import PlanningContext, build_context
from hpfcan.pipeline.methods import (
    EXTRA_METHODS,
    METHODS,
    PLANNERS,
    REACHED,
    MethodResult,
    PlannerResult,
    available_extra_methods,
    evaluate_path,
    method_result,
    register_extra_method,
    scenario_extra_methods,
)
from hpfcan.pipeline.metrics import METRIC_COLUMNS, path_metrics
from hpfcan.pipeline.pair import PairResult, plan_path, solve_pair

__all__ = [
    "EXTRA_METHODS",
    "METHODS",
    "METRIC_COLUMNS",
    "PLANNERS",
    "REACHED",
    "MethodResult",
    "PairResult",
    "PlannerResult",
    "PlanningContext",
    "available_extra_methods",
    "build_context",
    "evaluate_path",
    "method_result",
    "path_metrics",
    "plan_path",
    "register_extra_method",
    "scenario_extra_methods",
    "solve_pair",
]
