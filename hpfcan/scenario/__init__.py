"""What the user describes: the scenario file, the room it makes and the grid over it.

- :mod:`.config`: the YAML scenario schema (pydantic) and :func:`~.config.load_config`.
- :mod:`.compose`: a scenario from layers: `extends` bases and KEY=VALUE overrides.
- :mod:`.files`: input files: only regular files of a sane size are read.
- :mod:`.geometry`: obstacle shapes: containment and ray crossings.
- :mod:`.grid`: cell indexing and bilinear interpolation on the cell-centred grid.
- :mod:`.occupancy`: robot maps in the ROS map_server format (``workspace.map``).
- :mod:`.raster`: a map's cells as obstacles: blocking, inflation, BS-ray walls, clearance.
- :mod:`.workspace`: the blocked-cell mask, free regions and agent placement.
- :mod:`.gallery`: small scenarios for tests, docstrings and benchmarks.

May import: hpfcan.errors
"""
