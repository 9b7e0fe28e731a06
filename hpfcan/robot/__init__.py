"""The differential-drive robot (eq. 21) that realises a planned path on the HPF field.

- :mod:`.plant`: the plant ``(x, y, theta, v)`` and its exact zero-order-hold step.
- :mod:`.controller`: Law A, the velocity-attractor tracking law, and the desired speed.
- :mod:`.safety`: the braking caps that keep the body out of obstacles.
- :mod:`.simulate`: the sampled-data loop, statuses, :class:`~.simulate.RobotRun`.

The method that drives it inside the pipeline is :mod:`hpfcan.methods.aware_robot`.

May import: hpfcan.errors, hpfcan.scenario, hpfcan.planning
"""
