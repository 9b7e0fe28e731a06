"""Output directories filled atomically, and JSON files replaced atomically.

Everything is written into a hidden staging folder beside the target and moved into place only
when complete, so an interrupted run never leaves a folder that looks finished
(``manifest.json`` is the completion marker).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hpfcan.errors import ResultsError

__all__ = ["staged_output", "write_json_atomic"]


def write_json_atomic(data: dict[str, Any], path: str | Path) -> None:
    """Write JSON to a temporary file beside `path`, then rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        json.dump(data, handle, indent=2, sort_keys=True, default=str)
        handle.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def _is_empty_dir(path: Path) -> bool:
    return path.is_dir() and not any(path.iterdir())


@contextmanager
def staged_output(out_dir: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging folder; on success it replaces `out_dir`, on error it is removed.

    An existing non-empty `out_dir` is refused unless `overwrite` is set, and then it is only
    replaced after the new results are complete.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ResultsError(f"{out_dir}: exists and is not a directory; choose another --out")
    if out_dir.exists() and not _is_empty_dir(out_dir) and not overwrite:
        raise ResultsError(
            f"{out_dir}: is not empty; choose another --out or pass --overwrite to replace it"
        )
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out_dir.parent, prefix=f".{out_dir.name}.partial-"))
    staging.chmod(0o755)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if out_dir.exists():
        retired = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        os.replace(out_dir, retired)
        os.replace(staging, out_dir)
        shutil.rmtree(retired, ignore_errors=True)
    else:
        os.replace(staging, out_dir)
