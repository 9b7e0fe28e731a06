"""`hpfcan calibrate`: draw independent WINNER II A1 drops, measure them, write the results.

Outputs in the folder: ``calibration.parquet`` (one row per drop: the drawn inputs
``ds_s_input, asd_deg_input, asa_deg_input, sf_db_input, k_db_input`` and the measured
``ds_s, asd_deg, asa_deg, k_db``), ``calibration.md`` (measured statistics next to the table
values), ``figures/calibration-cdf.{pdf,png}`` (CDFs against the table log-normals) and
``manifest.json``. The measurements are :mod:`hpfcan.radio.models.winner.calibration`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from hpfcan._version import __version__
from hpfcan.output.atomic import write_json_atomic
from hpfcan.output.figures import save_figure
from hpfcan.output.staging import staged_output
from hpfcan.output.tables import write_table
from hpfcan.radio.models.winner.calibration import draw_calibration, statistics_markdown
from hpfcan.radio.models.winner.tables import A1_TABLES, LSP_NAMES

__all__ = ["CalibrationOutcome", "calibration_figure", "run_calibration"]


@dataclass(frozen=True, eq=False)
class CalibrationOutcome:
    """The drops' table and where it was written."""

    frame: pd.DataFrame
    out_dir: Path
    elapsed_s: float


def calibration_figure(frame: pd.DataFrame, condition: str):
    """CDFs of every drawn and measured quantity against the table's (log-)normal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
    from scipy.stats import norm

    table = A1_TABLES[condition]
    panels = [
        ("ds", "delay spread DS [s]", "ds_s_input", "ds_s", True),
        ("asd", "departure angle spread ASD [deg]", "asd_deg_input", "asd_deg", True),
        ("asa", "arrival angle spread ASA [deg]", "asa_deg_input", "asa_deg", True),
        ("sf", "shadow fading SF [dB]", "sf_db_input", None, False),
        ("k", "K-factor [dB]", "k_db_input" if table.is_los else None, "k_db", False),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.8), layout="constrained")
    for ax, (key, label, input_column, output_column, logarithmic) in zip(
        axes.flat, panels, strict=False
    ):
        index = LSP_NAMES.index(key)
        for column, style, name in (
            (input_column, "-", "drawn input"),
            (output_column, "--", "measured from the drop"),
        ):
            if column is None:
                continue
            values = np.sort(frame[column].to_numpy())
            values = values[np.isfinite(values)]
            ax.step(
                values,
                np.arange(1, len(values) + 1) / len(frame),
                style,
                where="post",
                linewidth=1.6,
                label=name,
            )
        if key == "k" and not table.is_los:
            ax.set_title("K: table n/a in NLOS (no LOS ray)")
        else:
            mu, sigma = table.lsp_mu[index], table.lsp_sigma[index]
            grid = np.linspace(mu - 4 * sigma, mu + 4 * sigma, 400)
            x = 10.0**grid if logarithmic else grid
            ax.plot(
                x,
                norm.cdf(grid, mu, sigma),
                ":",
                color="black",
                linewidth=1.8,
                label="table (log-)normal",
            )
        if logarithmic:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("CDF")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left")
    scatter = axes.flat[-1]
    for column, name in (("asd_deg", "ASD"), ("asa_deg", "ASA")):
        scatter.loglog(
            frame[f"{column}_input"], frame[column], ".", markersize=2.5, alpha=0.5, label=name
        )
    limits = [
        frame[["asd_deg", "asa_deg"]].to_numpy().min(),
        frame[["asd_deg_input", "asa_deg_input"]].to_numpy().max(),
    ]
    scatter.loglog(limits, limits, "k:", linewidth=1.2, label="output = input")
    scatter.set_xlabel("drawn angle spread [deg]")
    scatter.set_ylabel("measured angle spread [deg]")
    scatter.grid(alpha=0.3)
    scatter.legend(loc="upper left", markerscale=4)
    fig.suptitle(f"WINNER II A1 {condition.upper()}: {len(frame)} drops")
    return fig


def run_calibration(
    condition: str, drops: int, seed: int, out_dir: str | Path, overwrite: bool = False
) -> CalibrationOutcome:
    """Draw, measure and write every output of `hpfcan calibrate` into `out_dir`."""
    start = time.perf_counter()
    frame = draw_calibration(condition, drops, seed)
    meta = {
        "job": "calibrate",
        "condition": condition,
        "drops": drops,
        "seed": seed,
        "hpfcan": __version__,
        "numpy": np.__version__,
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    with staged_output(out_dir, "calibrate", overwrite=overwrite) as stage:
        write_table(frame, stage / "calibration.parquet", meta)
        (stage / "calibration.md").write_text(
            statistics_markdown(frame, condition, drops, seed), encoding="utf-8"
        )
        save_figure(calibration_figure(frame, condition), stage / "figures" / "calibration-cdf")
        elapsed = time.perf_counter() - start
        write_json_atomic({**meta, "elapsed_s": elapsed}, stage / "manifest.json")
    return CalibrationOutcome(frame, Path(out_dir), elapsed)
