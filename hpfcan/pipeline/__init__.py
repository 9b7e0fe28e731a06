"""The pipeline: map-level context once, then one call per start/goal pair.

- :mod:`.context`: :func:`build_context` (workspace, channel map, factored aware and blind
  operators), the part that depends on the map only.
- :mod:`.pair`: :func:`solve_pairs`, start/goal pairs through every stage (potentials in
  blocks), and :func:`solve_pair`, its block of one.
- :mod:`.methods`: the methods a pair is scored by, their results, the extra-method registry.
- :mod:`.metrics`: the metrics of one path's SNR samples (DCZ share, Upsilon, ...).

`hpfcan solve` calls :func:`solve_pair` once; the Monte-Carlo engine calls :func:`solve_pairs`
with the pairs of each chunk.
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
from hpfcan.pipeline.pair import STAGES, PairResult, plan_path, solve_pair, solve_pairs

__all__ = [
    "EXTRA_METHODS",
    "METHODS",
    "METRIC_COLUMNS",
    "PLANNERS",
    "REACHED",
    "STAGES",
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
    "solve_pairs",
]
