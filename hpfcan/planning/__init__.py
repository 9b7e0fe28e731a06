"""Harmonic potential fields and the paths they give.

- :mod:`.potential`: ``div(gamma grad phi) = 0`` by finite volumes, factored once per map,
  one dipole solve per start/goal pair.
- :mod:`.trajectory`: rho on the start circle S, streamlines of ``-grad phi``, resampling.
- :mod:`.geodesic`: the fast-marching minimiser of ``integral ds / eta`` (the Upsilon optimum).
- :mod:`.routes`: homotopy classes of paths around the obstacles, forks of the chosen route.
- :mod:`.analysis`: rho and phi along paths, the Upsilon identity, path distances.

May import: hpfcan.errors, hpfcan.scenario
"""
