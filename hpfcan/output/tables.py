"""Result tables: their columns, the frames built from a pair's results, parquet I/O.

Tables are parquet files whose schema metadata carries, under the key ``hpfcan``, a JSON
object with the resolved scenario, its seed and the versions that made it
(:func:`hpfcan.output.provenance.provenance`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from hpfcan.errors import ResultsError
from hpfcan.pipeline import METRIC_COLUMNS, REACHED, evaluate_path
from hpfcan.scenario.config import ScenarioConfig

__all__ = [
    "SAMPLE_COLUMNS",
    "SUMMARY_COLUMNS",
    "samples_frame",
    "sample_columns",
    "summary_frame",
    "summary_rows",
    "candidates_frame",
    "branches_frame",
    "fork_notes",
    "spread_notes",
    "grid_notes",
    "write_table",
    "read_table_metadata",
    "write_config",
]

SAMPLE_COLUMNS = ("method", "s_m", "x_m", "y_m", "snr_db", "in_dcz")
SUMMARY_COLUMNS = (
    "method",
    "status",
    *METRIC_COLUMNS,
    "clearance_m",
    "branches",
    "rho_start",
    "start_angle_deg",
    "planner",
    "snr_kind",
    "n_samples",
    "route_spread_m",
    "grid_error_m",
)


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
    """One row per SNR sample of every method of a :class:`~hpfcan.pipeline.pair.PairResult`.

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
                "clearance_m": result.clearance_m,
                "branches": result.branches,
                "rho_start": result.rho_start,
                "start_angle_deg": result.start_angle_deg,
                "planner": result.planner,
                "snr_kind": result.snr_kind,
                "n_samples": len(result.s_m),
                "route_spread_m": result.route_spread_m,
                "grid_error_m": result.grid_error_m,
            }
        )
    return rows


def summary_frame(pair, extra: dict[str, Any] | None = None) -> pd.DataFrame:
    """One row per method: status, metrics and the chosen point of S."""
    return pd.DataFrame(summary_rows(pair, extra))


def candidates_frame(ctx, pair) -> pd.DataFrame:
    """One row per planner and point of S: rho there and the metrics of the path it starts
    (NaN for a path that did not reach the goal)."""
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
            if path.status == REACHED:
                row.update(evaluate_path(ctx, path.xy_m, "reference")[3])
            else:
                row.update(dict.fromkeys(METRIC_COLUMNS, np.nan))
            rows.append(row)
    return pd.DataFrame(rows)


def branches_frame(ctx, pair) -> pd.DataFrame:
    """One row per planner and branch of its near-best starts (:mod:`hpfcan.planning.routes`).

    Columns: ``planner, branch`` (0: the chosen path's branch), ``chosen, signature`` (the
    signed ray crossings, one per obstacle, comma-separated), ``start_angle_deg, rho_start,
    rho_share, merit, starts, status``, the path metrics (reference SNR) and ``clearance_m``.
    """
    rows = []
    for planner, result in pair.planners.items():
        for number, branch in enumerate(result.branches):
            path = branch.trajectory
            rows.append(
                {
                    "planner": planner,
                    "branch": number,
                    "chosen": number == 0,
                    "signature": ",".join(str(c) for c in branch.signature),
                    "start_angle_deg": path.start_angle_deg,
                    "rho_start": path.rho_start,
                    "rho_share": branch.rho_share,
                    "merit": branch.merit,
                    "starts": branch.starts,
                    "status": path.status,
                    **evaluate_path(ctx, path.xy_m, "reference")[3],
                    "clearance_m": ctx.workspace.clearance_m(path.xy_m),
                }
            )
    return pd.DataFrame(rows)


def fork_notes(ctx, pair) -> list[str]:
    """One line per planner whose route forks: every branch with its metrics."""
    from hpfcan.planning.routes import FORK_MERIT

    notes = []
    for planner, result in pair.planners.items():
        if not result.fork:
            continue
        parts = []
        for number, branch in enumerate(result.branches):
            metrics = evaluate_path(ctx, branch.trajectory.xy_m, "reference")[3]
            parts.append(
                f"branch {number}{' (chosen)' if number == 0 else ''}: start "
                f"{branch.trajectory.start_angle_deg:g} deg, merit {branch.merit:.3f}, "
                f"length {metrics['length_m']:.2f} m, upsilon {metrics['upsilon']:.3g}, "
                f"DCZ {100 * metrics['dcz_fraction']:.0f} %"
            )
        notes.append(
            f"fork: the {planner} route forks, starts of S whose rho excess over its minimum "
            f"is within {100 * (1 - FORK_MERIT):.0f} % of the best lead along "
            f"{len(result.branches)} branches (other routes around the obstacles, or the "
            "other side of a split of the field); " + "; ".join(parts) + " (branches.parquet)"
        )
    return notes


def spread_notes(ctx, pair) -> list[str]:
    """One line per planner whose route spread (the paths from the two ends of the near-best
    arc of S, :func:`~hpfcan.planning.start_circle.route_spread`) exceeds two cells."""
    tolerance = 2 * ctx.workspace.resolution_m
    notes = []
    for planner, result in pair.planners.items():
        if not result.route_spread_m > tolerance:
            continue
        lo, hi = result.circle.arc_deg
        notes.append(
            f"spread: the {planner} start directions {lo % 360:.1f} to {hi % 360:.1f} deg on S "
            "are not told apart by rho (equal to its accuracy) and lead along paths up to "
            f"{result.route_spread_m:.2f} m apart (route_spread_m); the path is decided only "
            "to within this band"
        )
    return notes


def grid_notes(ctx, pair) -> list[str]:
    """One line per planner whose grid error (:mod:`hpfcan.pipeline.grid_error`) exceeds two
    cells, or that has none while it was asked for (with the reason)."""
    if not ctx.grid_error:
        return []
    h = ctx.workspace.resolution_m
    notes = []
    for planner, result in pair.planners.items():
        error = result.grid_error
        if not np.isfinite(error.distance_m):
            notes.append(f"grid: no grid error estimate for the {planner} path: {error.reason}")
        elif error.distance_m > 2 * h:
            notes.append(
                f"grid: the {planner} path moves up to {error.distance_m:.2f} m when the planner "
                f"runs again on a grid of twice the cell size ({2 * h:g} m; grid_error_m): by "
                "first-order convergence it lies about that far from the converged path; refine "
                "workspace.resolution_m to decide it finer"
            )
    return notes


def _metadata_bytes(meta: dict[str, Any]) -> bytes:
    return json.dumps(meta, sort_keys=True, default=str).encode()


def write_table(frame: pd.DataFrame, path: str | Path, meta: dict[str, Any]) -> None:
    """Write `frame` as parquet with `meta` under the schema metadata key ``hpfcan``.

    Floating-point columns are stored plain, the others dictionary-encoded: positions and SNR
    samples rarely repeat, and trying a dictionary on them took 60 % of the write of a
    Monte-Carlo chunk's samples (12.4 -> 4.9 ms for 55 k rows, and the file 4 % smaller).
    The encoding changes no value, type or metadata read back."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    merged = {**(table.schema.metadata or {}), b"hpfcan": _metadata_bytes(meta)}
    dictionary = [col.name for col in table.schema if not pa.types.is_floating(col.type)]
    try:
        pq.write_table(table.replace_schema_metadata(merged), path, use_dictionary=dictionary)
    except OSError as err:
        if err.filename is not None:
            raise
        raise _named_os_error(err, path) from None


def _named_os_error(err: OSError, path: str | Path) -> OSError:
    """Arrow's OSError (reason only in the text, e.g. ``[errno 28] No space left``) with `path`."""
    import errno
    import os
    import re

    found = re.search(r"\[errno (\d+)\]", str(err))
    code = err.errno or (int(found.group(1)) if found else errno.EIO)
    return OSError(code, os.strerror(code), str(path))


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
