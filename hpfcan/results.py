"""Result tables, provenance and safe output directories.

Tables are parquet files whose schema metadata carries, under the key ``hpfcan``, a JSON
object with the resolved scenario, its seed and the versions that made it (:func:`provenance`).
Output directories are filled atomically: everything is written into a hidden staging folder
beside the target and moved into place only when complete, so an interrupted run never leaves
a folder that looks finished (``manifest.json`` is the completion marker).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from hpfcan import __version__
from hpfcan.config import ScenarioConfig
from hpfcan.errors import ResultsError
from hpfcan.metrics import METRIC_COLUMNS

__all__ = [
    "SAMPLE_COLUMNS",
    "SUMMARY_COLUMNS",
    "provenance",
    "samples_frame",
    "sample_columns",
    "summary_frame",
    "summary_rows",
    "candidates_frame",
    "write_table",
    "read_table_metadata",
    "write_config",
    "write_json_atomic",
    "staged_output",
]

SAMPLE_COLUMNS = ("method", "s_m", "x_m", "y_m", "snr_db", "in_dcz")
SUMMARY_COLUMNS = (
    "method",
    "status",
    *METRIC_COLUMNS,
    "rho_start",
    "start_angle_deg",
    "planner",
    "snr_kind",
    "n_samples",
)


def _versions() -> dict[str, str]:
    import numba
    import pyarrow
    import scipy

    return {
        "hpfcan": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "pandas": pd.__version__,
        "pyarrow": pyarrow.__version__,
    }


def provenance(cfg: ScenarioConfig) -> dict[str, Any]:
    """Scenario, seed, config hash and library versions: stored with every output."""
    config = cfg.to_dict()
    text = json.dumps(config, sort_keys=True)
    return {
        "scenario": cfg.name,
        "seed": cfg.seed,
        "config_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "config": config,
        "versions": _versions(),
        "platform": platform.platform(),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def sample_columns(pair, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The columns of :func:`samples_frame` as arrays (the `extra` values stay scalars)."""
    results = list(pair.methods.values())
    xy = np.concatenate([result.xy_m for result in results])
    columns: dict[str, Any] = dict(extra or {})
    columns.update(
        {
            "method": np.repeat(
                [result.method for result in results], [len(result.s_m) for result in results]
            ),
            "s_m": np.concatenate([result.s_m for result in results]),
            "x_m": xy[:, 0],
            "y_m": xy[:, 1],
            "snr_db": np.concatenate([result.snr_db for result in results]),
            "in_dcz": np.concatenate([result.in_dcz for result in results]),
        }
    )
    return columns


def samples_frame(pair, extra: dict[str, Any] | None = None) -> pd.DataFrame:
    """One row per SNR sample of every method of a :class:`~hpfcan.pipeline.PairResult`.

    Columns: the `extra` keys (constants, in their order), then :data:`SAMPLE_COLUMNS`.
    """
    return pd.DataFrame(sample_columns(pair, extra))


def summary_rows(pair, extra: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """The rows of :func:`summary_frame` as dicts."""
    rows = []
    for result in pair.methods.values():
        rows.append(
            {
                **(extra or {}),
                "method": result.method,
                "status": result.status,
                **result.metrics,
                "rho_start": result.rho_start,
                "start_angle_deg": result.start_angle_deg,
                "planner": result.planner,
                "snr_kind": result.snr_kind,
                "n_samples": len(result.s_m),
            }
        )
    return rows


def summary_frame(pair, extra: dict[str, Any] | None = None) -> pd.DataFrame:
    """One row per method: status, metrics and the chosen point of S."""
    return pd.DataFrame(summary_rows(pair, extra))


def candidates_frame(ctx, pair) -> pd.DataFrame:
    """One row per planner and point of S: rho there and the metrics of the path it starts."""
    from hpfcan.pipeline import evaluate_path

    rows = []
    for planner, result in pair.planners.items():
        best = result.circle.best
        for index, path in enumerate(result.candidates):
            row = {
                "planner": planner,
                "start_angle_deg": float(result.circle.angles_deg[index]),
                "rho_start": float(result.circle.rho[index]),
                "chosen": index == best,
                "status": path.status,
            }
            if path.status != "start_blocked":
                row.update(evaluate_path(ctx, path.xy_m, "reference")[3])
            rows.append(row)
    return pd.DataFrame(rows)


def _metadata_bytes(meta: dict[str, Any]) -> bytes:
    return json.dumps(meta, sort_keys=True, default=str).encode()


def write_table(frame: pd.DataFrame, path: str | Path, meta: dict[str, Any]) -> None:
    """Write `frame` as parquet with `meta` under the schema metadata key ``hpfcan``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    merged = {**(table.schema.metadata or {}), b"hpfcan": _metadata_bytes(meta)}
    pq.write_table(table.replace_schema_metadata(merged), path)


def read_table_metadata(path: str | Path) -> dict[str, Any]:
    """The ``hpfcan`` metadata of a parquet file written by :func:`write_table`."""
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, ValueError) as err:
        raise ResultsError(f"{path}: not a readable parquet file ({err})") from None
    if b"hpfcan" not in meta:
        raise ResultsError(f"{path}: carries no hpfcan metadata; was it written by hpfcan?")
    return json.loads(meta[b"hpfcan"])


def write_config(cfg: ScenarioConfig, path: str | Path) -> None:
    """The resolved scenario (every default filled in) as YAML."""
    Path(path).write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False), encoding="utf-8")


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
