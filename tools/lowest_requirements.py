"""Print the lowest declared version of every dependency as pip pins (for `make test-lowest`).

Reads ``pyproject.toml``: the runtime dependencies and the ``dev`` extra, each ``name>=X``
becomes ``name==X`` (extras such as ``dask[distributed]`` kept). A dependency without a
``>=`` floor is an error: every dependency must declare the oldest version it works with.
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"
FLOOR = re.compile(r"^\s*([A-Za-z0-9_.\-]+(?:\[[A-Za-z0-9_,.\-]+\])?)\s*>=\s*([0-9][^,;\s]*)")


def lowest_pins(pyproject: Path = PYPROJECT) -> list[str]:
    """``name==floor`` for every runtime and dev dependency of `pyproject`."""
    project = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]
    pins = []
    for requirement in [*project["dependencies"], *project["optional-dependencies"]["dev"]]:
        match = FLOOR.match(requirement)
        if not match:
            raise SystemExit(f"pyproject.toml: {requirement!r} declares no '>=' floor")
        pins.append(f"{match[1]}=={match[2]}")
    return pins


if __name__ == "__main__":
    sys.stdout.write("".join(f"{pin}\n" for pin in lowest_pins()))
