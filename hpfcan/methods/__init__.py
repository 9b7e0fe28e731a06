"""Extra methods that plug into the pipeline; importing this package registers them.

=============  =========================================  =====================================
method         path                                       SNR along it
=============  =========================================  =====================================
aware_robot    the robot of :mod:`hpfcan.robot` driven    reference antenna
               by the aware field (realised trajectory)
geodesic       the minimiser of ``integral ds / eta`` (or  the aware planner's map (reference,
               ``/ gamma``), :mod:`hpfcan.planning.geodesic`  or ZF when ``plan_on: snr_zf``)
=============  =========================================  =====================================

Each module registers itself with :func:`hpfcan.pipeline.methods.register_extra_method`;
`hpfcan solve` asks :func:`~hpfcan.pipeline.pair.solve_pair` for all available ones, the
Monte-Carlo engine for those in ``montecarlo.extra_methods``.

May import: hpfcan.errors, hpfcan.scenario, hpfcan.radio, hpfcan.planning, hpfcan.robot,
hpfcan.pipeline
"""

from hpfcan.methods import aware_robot, geodesic
from hpfcan.pipeline.methods import EXTRA_METHODS, available_extra_methods

__all__ = ["EXTRA_METHODS", "available_extra_methods", "aware_robot", "geodesic"]
