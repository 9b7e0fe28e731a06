"""Fig. 4: rho on the start circle against the functional Upsilon, empty room.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from studylib import (
    Finding,
    Options,
    StudyResult,
    out,
    solve,
)

RANK = 20


def run(opts: Options) -> StudyResult:
    name = "fig4-empty-room"
    outcome = solve(name)
    candidates = pd.read_parquet(outcome.out_dir / "candidates.parquet")
    aware = candidates[(candidates["planner"] == "aware") & (candidates["status"] == "reached")]
    step_deg = 360.0 / outcome.context.cfg.planner.start_directions
    best_rho = aware.loc[aware["rho_start"].idxmax()]
    best_ups = aware.loc[aware["upsilon"].idxmin()]
    gap_deg = abs((best_rho["start_angle_deg"] - best_ups["start_angle_deg"] + 180) % 360 - 180)
    excess = best_rho["upsilon"] / best_ups["upsilon"] - 1
    product = aware["upsilon_gamma"] * aware["rho_start"]
    corr = float(np.corrcoef(aware["rho_start"], 1 / aware["upsilon"])[0, 1])
    findings = [
        Finding(
            "The maximum of rho on S corresponds to the minimum of Upsilon.",
            f"rho is largest at {best_rho['start_angle_deg']:.0f} deg, Upsilon smallest at "
            f"{best_ups['start_angle_deg']:.0f} deg ({gap_deg:.0f} deg apart, "
            f"{gap_deg / step_deg:.0f} direction steps); the rho-maximising path's Upsilon is "
            f"{100 * excess:.2f} % above the minimum; corr(rho, 1/Upsilon) = {corr:.2f}",
            "reproduced" if gap_deg <= 2 * step_deg and excess < 0.01 else "differs",
        ),
        Finding(
            "Upsilon = 1/|rho| (eq. 19).",
            f"Upsilon_gamma x rho on S ranges {product.min():.2f} .. {product.max():.2f} over "
            "the 72 paths (1 if the claim held)",
            "refuted" if abs(product - 1).max() > 0.1 else "reproduced",
        ),
    ]
    figure = _rho_upsilon_figure(aware, best_rho, best_ups, out(name))
    return StudyResult(
        name,
        "Fig. 4: rho on S against Upsilon, empty room",
        findings,
        [figure, outcome.out_dir / "figures" / "solve.png"],
    )


def _rho_upsilon_figure(aware: pd.DataFrame, best_rho, best_ups, out_dir: Path) -> Path:
    from hpfcan.output.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    ax.plot(
        aware["start_angle_deg"],
        aware["rho_start"],
        "o-",
        color="#d62728",
        markersize=3,
        label="|rho| at the point of S",
    )
    ax.axvline(best_rho["start_angle_deg"], color="#d62728", linestyle=":", linewidth=1)
    ax.set_xlabel("start angle on S [deg]")
    ax.set_ylabel("|rho| = gamma |grad phi| [1/m]", color="#d62728")
    twin = ax.twinx()
    twin.plot(
        aware["start_angle_deg"],
        aware["upsilon"],
        "s-",
        color="#1f77b4",
        markersize=3,
        label="Upsilon = integral ds / eta",
    )
    twin.axvline(best_ups["start_angle_deg"], color="#1f77b4", linestyle="--", linewidth=1)
    twin.set_ylabel("Upsilon = integral ds / eta [m / (bit/s/Hz)]", color="#1f77b4")
    lines = ax.get_lines()[:1] + twin.get_lines()[:1]
    ax.legend(lines, [line.get_label() for line in lines], loc="upper center")
    ax.set_xlim(0, 360)
    ax.grid(alpha=0.3)
    ax.set_title("Empty room: rho at the start against Upsilon of the path it starts")
    return save_figure(fig, out_dir / "rho_upsilon")[1]
