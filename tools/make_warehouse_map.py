"""Write the shipped warehouse robot map, ``configs/maps/warehouse.{yaml,png}``.

A 50 m x 50 m floor at 0.05 m (1000 x 1000 cells, ROS map_server format, trinary): an office
in the lower-left corner (walls 0.15 m, grey 60, with two doorways), a loading zone in the
lower-right corner that was never mapped (unknown, grey 205), a row of 0.4 m pillars
(grey 60) and two blocks of ten storage racks (1.2 m x 18 m, grey 0) with 2.4 m aisles,
a 6 m main aisle between the blocks and a 2 m aisle at each end. Free floor is grey 254.
Deterministic: run ``python tools/make_warehouse_map.py`` to rebuild the files bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

RESOLUTION_M = 0.05
SIZE_M = 50.0
FREE, RACK, WALL, UNKNOWN = 254, 0, 60, 205
OUT = Path(__file__).resolve().parents[1] / "configs" / "maps"


def _fill(grid: np.ndarray, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
    """Set the cells of the box [x0, x1] x [y0, y1] [m] (y up; image row 0 at the top)."""
    n = grid.shape[0]
    i0, i1 = round(x0 / RESOLUTION_M), round(x1 / RESOLUTION_M)
    j0, j1 = round(y0 / RESOLUTION_M), round(y1 / RESOLUTION_M)
    grid[n - j1 : n - j0, i0:i1] = value


def warehouse() -> np.ndarray:
    """The map's grey levels (1000, 1000), row 0 at the top (y = 50 m)."""
    n = round(SIZE_M / RESOLUTION_M)
    grid = np.full((n, n), FREE, dtype=np.uint8)
    # office 10 m x 7 m in the lower-left corner, doorways in its top and right walls
    _fill(grid, 0.0, 7.0, 10.0, 7.15, WALL)
    _fill(grid, 10.0, 0.0, 10.15, 7.15, WALL)
    _fill(grid, 4.0, 7.0, 5.2, 7.15, FREE)
    _fill(grid, 10.0, 2.0, 10.15, 3.2, FREE)
    # unmapped loading zone in the lower-right corner
    _fill(grid, 40.0, 0.0, 50.0, 5.0, UNKNOWN)
    # pillars along the open strip in front of the racks
    for x in np.arange(14.0, 40.0, 6.0):
        _fill(grid, x, 8.0, x + 0.4, 8.4, WALL)
    # two blocks of racks, 1.2 m deep, 2.4 m aisles
    for x0 in (2.0, 30.0):
        for k in range(10):
            y0 = 11.0 + 3.6 * k
            _fill(grid, x0, y0, x0 + 18.0, y0 + 1.2, RACK)
    return grid


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    Image.fromarray(warehouse(), mode="L").save(OUT / "warehouse.png", optimize=True)
    (OUT / "warehouse.yaml").write_text(
        "# made by tools/make_warehouse_map.py (ROS map_server format)\n"
        "image: warehouse.png\n"
        f"resolution: {RESOLUTION_M}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n",
        encoding="utf-8",
    )


if __name__ == "__main__":
    main()
