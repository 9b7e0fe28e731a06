"""The jobs behind the commands: one scenario, many random pairs, their reports.

- :mod:`.solve`: `hpfcan solve`: one start/goal pair, every method, tables and figures.
- :mod:`.montecarlo`: `hpfcan montecarlo`: the engine that runs many pairs in chunks.
- :mod:`.tasks`: what a worker computes: pair draws, the map cache, one chunk.
- :mod:`.chunkstore`: the on-disk chunk store that makes studies resumable.
- :mod:`.backend`: the parallel backends (loky processes, Dask).
- :mod:`.workers`: worker processes that stop with their study and ignore Ctrl-C.
- :mod:`.report`: `hpfcan plot`: statistics, intervals, figures and ``report.md``.
- :mod:`.calibrate`: `hpfcan calibrate`: WINNER II A1 drops against their tables.
- :mod:`.team_solve`: `hpfcan solve` for a multi-robot scenario (``agents:``).
- :mod:`.resources`: the memory and worker estimate every command checks first.
- :mod:`.sweep`: `hpfcan sweep`: one Monte-Carlo study per value of a key, one table and figure.

May import: hpfcan.errors, hpfcan._version, hpfcan.scenario, hpfcan.radio, hpfcan.planning,
hpfcan.robot, hpfcan.pipeline, hpfcan.methods, hpfcan.team, hpfcan.output
"""
