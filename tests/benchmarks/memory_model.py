"""Measure the peak memory of the map-level work against the number of cells, and fit it.

The fit's constants are :data:`hpfcan.study.resources.MAP_BYTES_PER_CELL_A` and
``MAP_BYTES_PER_CELL_LN``: peak resident bytes per cell ``a + b ln(cells)`` (4 antennas) of
:func:`hpfcan.pipeline.build_context` plus one pair, on the shipped default room refined.
Each size runs in a fresh process (``ru_maxrss`` is a process's lifetime peak) that first
compiles the kernels on a coarse grid; the bytes it had before the measured work
(interpreter, imports, compiled code) are subtracted.

    python -m tests.benchmarks.memory_model            # 160 k .. 2.56 M cells, about 5 min
    python -m tests.benchmarks.memory_model 0.05 0.025 # chosen resolutions [m]

`make bench` runs two small sizes of it (tests/benchmarks/test_bench_memory.py).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
#: Resolutions of the 10 m room [m]: 160 k, 250 k, 640 k, 1 M, 1.56 M and 2.56 M cells.
DEFAULT_RESOLUTIONS = (0.025, 0.02, 0.0125, 0.01, 0.008, 0.00625)

_CHILD = """
import json, resource, sys
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import load_config, parse_config

data = load_config(sys.argv[1]).to_dict()
warm = parse_config({**data, "workspace": {**data["workspace"], "resolution_m": 0.25}})
solve_pair(build_context(warm), warm.agent.start_m, warm.agent.goal_m)  # compile the kernels
data["workspace"]["resolution_m"] = float(sys.argv[2])
cfg = parse_config(data)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
ctx = build_context(cfg)
solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
nx, ny = cfg.workspace.shape_xy
print(json.dumps({
    "cells": nx * ny,
    "factor_nnz": sum(op.factor_nnz for op in ctx.operators.values()),
    "map_bytes": (peak - before) * 1024,
}))
"""


def measure(resolution_m: float, config: Path = REPO / "configs" / "paper-cluttered.yaml"):
    """Cells, factor non-zeros and peak map-work bytes of one resolution (fresh process)."""
    result = subprocess.run(
        [sys.executable, "-c", _CHILD, str(config), repr(resolution_m)],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def fit(rows: list[dict]) -> tuple[float, float]:
    """Least-squares ``a + b ln(cells)`` of the bytes per cell."""
    cells = np.array([row["cells"] for row in rows], dtype=float)
    per_cell = np.array([row["map_bytes"] for row in rows]) / cells
    design = np.column_stack([np.ones_like(cells), np.log(cells)])
    (a, b), *_ = np.linalg.lstsq(design, per_cell, rcond=None)
    return float(a), float(b)


def main(resolutions) -> None:
    from hpfcan.study.resources import map_bytes_per_cell

    rows = []
    print(f"{'cells':>10} {'nnz/cell':>9} {'measured B/cell':>16} {'model B/cell':>13}")
    for resolution in resolutions:
        row = measure(resolution)
        rows.append(row)
        model = map_bytes_per_cell(row["cells"])
        print(
            f"{row['cells']:>10,} {row['factor_nnz'] / 2 / row['cells']:>9.1f} "
            f"{row['map_bytes'] / row['cells']:>16.0f} {model:>13.0f}"
        )
    if len(rows) >= 2:
        a, b = fit(rows)
        print(f"fit: {a:.1f} + {b:.1f} ln(cells) B per cell")
        at_limit = (a + b * math.log(4e6)) * 4e6
        print(f"4 M cells: {at_limit / 1e9:.1f} GB")


if __name__ == "__main__":
    main([float(arg) for arg in sys.argv[1:]] or DEFAULT_RESOLUTIONS)
