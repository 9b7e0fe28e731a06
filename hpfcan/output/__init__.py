"""What a run leaves behind: tables, their provenance, atomic output folders, figures.

- :mod:`.tables`: column contracts and the frames of a pair's results; parquet I/O.
- :mod:`.provenance`: the resolved scenario, its hash, seed, versions and command.
- :mod:`.staging`: output folders filled atomically, replacing only what hpfcan wrote.
- :mod:`.marker`: the ``.hpfcan`` marker, the seal (SHA-256 of every file) and the folder lock.
- :mod:`.atomic`: files replaced atomically (JSON).
- :mod:`.console`: tables for the terminal (80 columns, units under the names).
- :mod:`.figures`: every matplotlib figure (matplotlib is imported only here and in the
  figure modules beside it, and only when a figure is made).
- :mod:`.sheet`: fixed figure geometry: axes, colour bars and legends placed in inches.
- :mod:`.png`: PNG files written from a drawn figure's pixels.
- :mod:`.forked`: independent jobs (the solve figures) run in forked child processes, or in a
  zygote forked early that prepares (imports matplotlib) while the solve computes.

May import: hpfcan.errors, hpfcan._version, hpfcan.scenario, hpfcan.radio, hpfcan.planning,
hpfcan.robot, hpfcan.pipeline
"""
