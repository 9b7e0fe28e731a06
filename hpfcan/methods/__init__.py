"""Extra methods that plug into the pipeline; importing this package registers them.

=============  =========================================  =====================================
method         path                                       SNR along it
=============  =========================================  =====================================
aware_robot    the robot of :mod:`hpfcan.robot` driven    reference antenna
               by the aware field (realised trajectory)
geodesic       the minimiser of ``integral ds / eta`` (or  the aware planner's map (reference,
               ``/ gamma``), :mod:`hpfcan.planning.geodesic`  or ZF when ``plan_on: snr_zf``)
aware_predicted the aware planner on the predicted mean    reference antenna (true channel)
               SNR map (:mod:`hpfcan.methods.csi`)
aware_cautious the aware planner on mean - caution x std  reference antenna (true channel)
aware_online   plans on the prediction, measures while    reference antenna (true channel)
               driving, re-predicts and re-plans
               (:mod:`hpfcan.methods.csi_online`)
=============  =========================================  =====================================

Each module registers itself with :func:`hpfcan.pipeline.methods.register_extra_method`;
`hpfcan solve` asks :func:`~hpfcan.pipeline.pair.solve_pair` for all available ones, the
Monte-Carlo engine for those in ``montecarlo.extra_methods``. The three partial-CSI methods
run exactly when the scenario's ``csi`` section lists them (their ``enabled_by`` rule).

May import: hpfcan.errors, hpfcan.scenario, hpfcan.radio, hpfcan.planning, hpfcan.robot,
hpfcan.pipeline
"""

from hpfcan.methods import aware_robot, csi, csi_online, geodesic
from hpfcan.pipeline.methods import (
    EXTRA_METHODS,
    available_extra_methods,
    scenario_extra_methods,
)

__all__ = [
    "EXTRA_METHODS",
    "available_extra_methods",
    "aware_robot",
    "csi",
    "csi_online",
    "geodesic",
    "scenario_extra_methods",
]
