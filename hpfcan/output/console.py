"""Tables for the terminal: aligned text that fits 80 columns.

A column is a name over its unit (two header lines), so the units do not widen it; text is
left-aligned, numbers (cells without letters: ``12.5``, ``20/20``, ``[1.0, 2.0]``) right-aligned,
NaN shown as ``n/a``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

__all__ = ["Column", "text_table"]

#: (key in the row, name, unit such as "[dB]" or "", format such as "{:.2f}")
Column = tuple[str, str, str, str]


_LETTER = re.compile(r"[A-Za-z]")


def _cell(value: Any, fmt: str) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    return fmt.format(value)


def text_table(rows: Sequence[dict[str, Any]], columns: Sequence[Column]) -> str:
    """`rows` as aligned text under a two-line header (names, then units)."""
    cells = [[_cell(row[key], fmt) for key, _, _, fmt in columns] for row in rows]
    numeric = [
        bool(cells) and all(line[k] == "n/a" or not _LETTER.search(line[k]) for line in cells)
        for k in range(len(columns))
    ]
    widths = [
        max([len(name), len(unit), *(len(line[k]) for line in cells)])
        for k, (_, name, unit, _) in enumerate(columns)
    ]

    def join(parts: Sequence[str]) -> str:
        return " ".join(
            part.rjust(width) if right else part.ljust(width)
            for part, width, right in zip(parts, widths, numeric, strict=True)
        ).rstrip()

    header = [join([c[1] for c in columns]), join([c[2] for c in columns])]
    if not any(c[2] for c in columns):
        header = header[:1]
    return "\n".join([*header, *(join(line) for line in cells)])
