"""The memory model against fresh measurements (run by `make bench`).

The estimate every command checks before it starts (:mod:`hpfcan.study.resources`) must
cover the measured peak of the map-level work, without asking for much more than it needs.
"""

from __future__ import annotations

import pytest

from hpfcan.study.resources import MARGIN, map_bytes_per_cell
from tests.benchmarks.memory_model import measure


@pytest.mark.parametrize("resolution_m", [0.05, 0.025])
def test_bench_memory_model_covers_the_measured_peak(benchmark, resolution_m):
    row = benchmark.pedantic(measure, args=(resolution_m,), rounds=1, iterations=1)
    estimate = MARGIN * row["cells"] * map_bytes_per_cell(row["cells"])
    benchmark.extra_info.update(row | {"estimate_bytes": estimate})
    assert row["map_bytes"] <= estimate <= 1.6 * row["map_bytes"]
