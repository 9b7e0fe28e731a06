"""Several robots, one base station: multi-user precoding and coupled communication-aware plans.

- :mod:`.precoding`: MRT and ZF precoders for K users, the power split, the SINR of each user.
- :mod:`.directions`: the unit channel direction h / ||h|| of the BS array at any point.
- :mod:`.joint`: robots moving together in time along their paths; every robot's SINR at every
  instant from every robot's position at that instant; per-robot metrics.
- :mod:`.planners`: ``blind`` and ``aware`` (each robot alone, :func:`~hpfcan.pipeline.solve_pair`)
  and ``coupled`` (best responses on each robot's ZF SINR given the others' plans).
- :mod:`.solve`: one multi-robot scenario through every planner and precoder.

May import: hpfcan.errors, hpfcan.scenario, hpfcan.radio, hpfcan.planning, hpfcan.pipeline
"""
