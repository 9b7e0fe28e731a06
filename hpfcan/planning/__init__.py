"""Harmonic potential fields and the paths they give.

- :mod:`.potential`: ``div(gamma grad phi) = 0`` by finite volumes, factored once per map,
  one sparse solve per start/goal pair, with an a-posteriori accuracy check.
- :mod:`.preconditioned`: a changed map solved by conjugate gradients on the factor of a
  nearby map (re-planning without a new factor).
- :mod:`.lattice_green`: the lattice Green's function of the 5-point Laplacian.
- :mod:`.start_circle`: rho on the start circle S, with the source's singular part exact.
- :mod:`.trajectory`: streamlines of ``-grad phi``, resampling.
- :mod:`.fast_marching`: ``|grad T| = c`` by fast marching in double-double (any cost range).
- :mod:`.geodesic`: the fast-marching minimiser of ``integral ds / eta`` (the Upsilon optimum).
- :mod:`.routes`: homotopy classes of paths around the obstacles, forks of the chosen route.
- :mod:`.analysis`: rho and phi along paths, the Upsilon identity, path distances.

May import: hpfcan.errors, hpfcan.scenario
"""
