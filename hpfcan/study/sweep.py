"""`hpfcan sweep`: one Monte-Carlo study per value of one scenario key, one table and figure.

``hpfcan sweep CONFIG --param KEY=V1,V2,... --out DIR`` lays ``KEY=Vi`` over the scenario (an
override as on every command, :mod:`hpfcan.scenario.compose`) and runs the Monte-Carlo engine
(:func:`~hpfcan.study.montecarlo.run_montecarlo`) once per value into ``DIR/KEY=Vi/``. Every
study keeps the scenario's seed (unless KEY is ``seed``), so the start/goal pairs are the same
for every value whenever KEY does not change the room or the free region (common random
numbers): the differences between values are paired, not noise of fresh draws.

Outputs in DIR:

- ``sweep.json``: the key, the values (as written), the overrides and each study's fingerprint
  (written first; a resume must name the same key and values),
- ``sweep.parquet`` and ``sweep.csv``: one row per value and method (:data:`SWEEP_COLUMNS`),
- ``sweep.md``: the same as a markdown table,
- ``figures/sweep.{png,pdf}``: DCZ share [%] (95 % bootstrap interval) and mean SNR [dB]
  against the value, one line per method.

The DCZ share is the pooled share of the samples of the reached paths at or below the DCZ
threshold, with the percentile-bootstrap interval over whole trajectories of
:func:`hpfcan.study.report.method_statistics`; ``mean_upsilon`` is the mean over reached
paths of eq. 19's Upsilon = integral ds / eta [m / (b/s/Hz)].
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan.errors import ConfigError, ResultsError
from hpfcan.output.atomic import write_json_atomic
from hpfcan.output.staging import resolve_out_dir
from hpfcan.scenario.compose import split_values
from hpfcan.scenario.config import ScenarioConfig
from hpfcan.study.montecarlo import MonteCarloOutcome, run_montecarlo
from hpfcan.study.report import load_result_dir, method_statistics
from hpfcan.study.tasks import study_fingerprint

__all__ = [
    "SWEEP_COLUMNS",
    "SweepPoint",
    "SweepOutcome",
    "parse_param",
    "point_dir_name",
    "run_sweep",
    "sweep_table",
    "format_sweep_table",
]

#: Columns of ``sweep.parquet`` / ``sweep.csv`` (a public contract).
SWEEP_COLUMNS = (
    "key",
    "value",
    "value_numeric",
    "method",
    "trajectories",
    "reached",
    "stagnated",
    "max_steps",
    "blocked",
    "other_status",
    "dcz_share_pct",
    "dcz_low_pct",
    "dcz_high_pct",
    "mean_snr_db",
    "mean_upsilon",
    "directory",
)
_KNOWN_STATUSES = ("reached", "stagnated", "max_steps", "blocked")
_SAFE = re.compile(r"[^A-Za-z0-9._,=+\-\[\]]")


@dataclass(frozen=True)
class SweepPoint:
    """One value of the swept key: its text as given and the scenario it makes."""

    value: str
    cfg: ScenarioConfig


@dataclass(frozen=True, eq=False)
class SweepOutcome:
    """What `hpfcan sweep` wrote."""

    out_dir: Path
    table: pd.DataFrame
    studies: list[MonteCarloOutcome]
    files: list[Path]


def parse_param(text: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` as the key and the value texts (commas inside [] or quotes kept)."""
    key, sep, raw = text.partition("=")
    values = split_values(raw) if sep else []
    if not sep or not key.strip() or not all(values):
        raise ConfigError(
            f"--param {text!r}: write KEY=V1,V2,... with a dotted KEY and at least one value, "
            "e.g. --param radio.noise_power_dbm=-80,-70,-60"
        )
    duplicates = sorted({v for v in values if values.count(v) > 1})
    if duplicates:
        raise ConfigError(f"--param {text!r}: the value(s) {', '.join(duplicates)} are given twice")
    return key.strip(), values


def point_dir_name(key: str, value: str) -> str:
    """The folder of one value, ``KEY=VALUE`` (characters unsafe in file names become _)."""
    return _SAFE.sub("_", f"{key}={value}")


def _numeric(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return math.nan
    return float(value)


def _value_of(cfg: ScenarioConfig, key: str) -> Any:
    node: Any = cfg.to_dict()
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def _check_plan(out_dir: Path, plan: dict[str, Any], resume: bool) -> None:
    """Refuse a non-empty DIR without --resume, and a resume of another sweep."""
    path = out_dir / "sweep.json"
    if not out_dir.exists() or not any(p for p in out_dir.iterdir() if not p.name.startswith(".")):
        return
    if not resume:
        raise ResultsError(
            f"{out_dir}: is not empty; pass --resume to continue the sweep stored there, or "
            "choose another --out"
        )
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ResultsError(
            f"{out_dir}: holds no hpfcan sweep (sweep.json: {err}); choose another --out"
        ) from None
    for field in ("key", "values", "studies"):
        if stored.get(field) != plan[field]:
            raise ResultsError(
                f"{out_dir}: holds a sweep with other {field} ({stored.get(field)!r}, now "
                f"{plan[field]!r}); resume with the same CONFIG, overrides and --param, or "
                "choose another --out"
            )


def run_sweep(
    key: str,
    points: Sequence[SweepPoint],
    out_dir: str | Path,
    resume: bool = False,
    formats: Sequence[str] = ("png", "pdf"),
    progress: bool | None = None,
) -> SweepOutcome:
    """One Monte-Carlo study per point into ``out_dir/KEY=VALUE/``, then the combined outputs.

    With `resume` a finished study is reused as it is and an interrupted one is continued
    (:func:`~hpfcan.study.montecarlo.run_montecarlo`).
    """
    if any(point.cfg.is_team for point in points):
        raise ConfigError(
            "sweep runs single-robot studies; a multi-robot scenario (agents:) is not swept"
        )
    out_dir = resolve_out_dir(out_dir)
    names = [point_dir_name(key, point.value) for point in points]
    if len(set(names)) != len(names):
        raise ConfigError(f"--param {key}: two values give the same folder name ({names})")
    plan = {
        "job": "sweep",
        "key": key,
        "values": [point.value for point in points],
        "studies": [study_fingerprint(point.cfg) for point in points],
        "scenario": points[0].cfg.source,
        "overrides": list(points[0].cfg.overrides[:-1]),
    }
    _check_plan(out_dir, plan, resume)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(plan, out_dir / "sweep.json")
    studies = [
        run_montecarlo(point.cfg, out_dir / name, resume=resume, progress=progress)
        for point, name in zip(points, names, strict=True)
    ]
    table = sweep_table(key, points, [study.out_dir for study in studies])
    files = _write_outputs(out_dir, key, table, formats)
    return SweepOutcome(out_dir, table, studies, files)


def sweep_table(key: str, points: Sequence[SweepPoint], dirs: Sequence[Path]) -> pd.DataFrame:
    """One row per value and method (:data:`SWEEP_COLUMNS`) from the finished studies."""
    rows = []
    for point, directory in zip(points, dirs, strict=True):
        result = load_result_dir(directory)
        stats = method_statistics(result).set_index("method")
        traj = result.trajectories
        for method, paths in traj.groupby("method", sort=False):
            status = paths["status"].value_counts()
            reached = paths[paths["status"] == "reached"]
            row = stats.loc[method]
            rows.append(
                {
                    "key": key,
                    "value": point.value,
                    "value_numeric": _numeric(_value_of(point.cfg, key)),
                    "method": method,
                    "trajectories": len(paths),
                    **{name: int(status.get(name, 0)) for name in _KNOWN_STATUSES},
                    "other_status": int(
                        len(paths) - sum(status.get(s, 0) for s in _KNOWN_STATUSES)
                    ),
                    "dcz_share_pct": 100 * float(row["dcz_share"]),
                    "dcz_low_pct": 100 * float(row["dcz_low"]),
                    "dcz_high_pct": 100 * float(row["dcz_high"]),
                    "mean_snr_db": float(row["mean_snr_db"]),
                    "mean_upsilon": float(reached["upsilon"].mean()) if len(reached) else np.nan,
                    "directory": directory.name,
                }
            )
    return pd.DataFrame(rows, columns=list(SWEEP_COLUMNS))


def _cell(value: float, digits: int = 1) -> str:
    return "n/a" if not np.isfinite(value) else f"{value:.{digits}f}"


def _display(table: pd.DataFrame) -> pd.DataFrame:
    """The table as text columns, narrow enough for an 80-column terminal."""
    return pd.DataFrame(
        {
            "value": table["value"],
            "method": table["method"],
            "reached": [
                f"{r}/{n}" for r, n in zip(table["reached"], table["trajectories"], strict=True)
            ],
            "DCZ [%]": table["dcz_share_pct"].map(_cell),
            "95 % interval": [
                f"[{_cell(lo)}, {_cell(hi)}]"
                for lo, hi in zip(table["dcz_low_pct"], table["dcz_high_pct"], strict=True)
            ],
            "SNR [dB]": table["mean_snr_db"].map(lambda v: _cell(v, 2)),
            "Upsilon": table["mean_upsilon"].map(
                lambda v: "n/a" if not np.isfinite(v) else f"{v:.3g}"
            ),
        }
    )


def format_sweep_table(table: pd.DataFrame) -> str:
    """The combined table for the console (80 columns)."""
    return _display(table).to_string(index=False)


def _markdown(key: str, table: pd.DataFrame) -> str:
    shown = _display(table)
    shown.insert(3, "not reached", table["trajectories"] - table["reached"])
    shown.columns = [
        key
        if c == "value"
        else "mean SNR [dB]"
        if c == "SNR [dB]"
        else "mean Upsilon [m/(b/s/Hz)]"
        if c == "Upsilon"
        else c
        for c in shown.columns
    ]
    header = "| " + " | ".join(shown.columns) + " |"
    rule = "|" + "|".join("---" for _ in shown.columns) + "|"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in shown.itertuples(index=False)]
    return "\n".join(
        [
            f"# Sweep of {key}",
            "",
            "One Monte-Carlo study per value, the same seed (so the same start/goal pairs when "
            "the value does not change the room). DCZ: share of the SNR samples of the reached "
            "paths at or below the DCZ threshold, with its 95 % percentile-bootstrap interval "
            "over trajectories; mean SNR over the same samples; Upsilon (eq. 19) averaged over "
            "the reached paths.",
            "",
            header,
            rule,
            *body,
            "",
        ]
    )


def _write_outputs(
    out_dir: Path, key: str, table: pd.DataFrame, formats: Sequence[str]
) -> list[Path]:
    from hpfcan.output.figures import save_figure, sweep_figure

    files = [out_dir / "sweep.parquet", out_dir / "sweep.csv", out_dir / "sweep.md"]
    for path, write in zip(
        files,
        (
            lambda p: table.to_parquet(p, index=False),
            lambda p: table.to_csv(p, index=False),
            lambda p: p.write_text(_markdown(key, table), encoding="utf-8"),
        ),
        strict=True,
    ):
        tmp = path.with_name(f".{path.name}.tmp")
        write(tmp)
        tmp.replace(path)
    if formats:
        files += save_figure(sweep_figure(key, table), out_dir / "figures" / "sweep", formats)
    return files
