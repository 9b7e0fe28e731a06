"""WINNER II indoor office (A1) channel model, small-scale fading included.

- :mod:`.tables`: the A1 parameter tables (D1.1.2 Tables 4-1, 4-2, 4-5) and P_LOS(d).
- :mod:`.random_field`: spatially correlated Gaussian fields of the large-scale parameters.
- :mod:`.drop`: one WINNER drop: large-scale parameters, delays, powers, angles, phases.
- :mod:`.model`: the map over the grid (spatially consistent drops), registered as
  ``winner2_a1``.
- :mod:`.calibration`: ``hpfcan calibrate``: measured statistics of many drops against the tables.

May import: hpfcan.errors, hpfcan._version, hpfcan.scenario, hpfcan.radio, hpfcan.output
"""
