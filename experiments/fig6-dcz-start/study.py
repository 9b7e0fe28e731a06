"""Figs. 6-7: a start inside a dead zone.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import math

import numpy as np
from studylib import (
    Finding,
    Options,
    StudyResult,
    pct,
    solve,
    verdict,
)

from hpfcan.planning.analysis import dcz_exit

RANK = 40


def run(opts: Options) -> StudyResult:
    name = "fig6-dcz-start"
    outcome = solve(name)
    ctx, pair = outcome.context, outcome.pair
    aware = pair.methods["aware"]
    exits = dcz_exit(aware.s_m, aware.in_dcz)
    robot = pair.extras["aware_robot"]
    threshold = ctx.cfg.planner.dcz_threshold_db
    robot_snr = ctx.channel.sample_snr_db(robot.xy_m)
    outside = np.flatnonzero(robot_snr > threshold)
    robot_exit_s = float(robot.t_s[outside[0]]) if outside.size else float("nan")
    stays = (
        exits["starts_in_dcz"] and exits["reentries"] == 0 and math.isfinite(exits["final_exit_m"])
    )
    snr_gain = aware.snr_db[aware.s_m <= exits["first_exit_m"] + 0.5].max() - aware.snr_db[0]
    blind = pair.methods["blind"].metrics
    findings = [
        Finding(
            "From a start inside a DCZ, the SNR crosses eps_D and stays above it until the goal.",
            f"start SNR {aware.snr_db[0]:.1f} dB; the aware path leaves the DCZ after "
            f"{exits['first_exit_m']:.2f} m and re-enters {exits['reentries']} time(s); "
            f"the robot leaves it after {robot_exit_s:.1f} s",
            verdict(stays),
        ),
        Finding(
            "The path first exits the DCZ towards better SNR, with no random motion.",
            f"within 0.5 m after the exit the SNR rises by {snr_gain:.1f} dB; path length "
            f"{aware.metrics['length_m']:.2f} m against {blind['length_m']:.2f} m blind; DCZ "
            f"share {pct(aware.metrics['dcz_fraction'])} aware vs "
            f"{pct(blind['dcz_fraction'])} blind",
            verdict(snr_gain > 0 and aware.metrics["dcz_fraction"] < blind["dcz_fraction"]),
        ),
    ]
    return StudyResult(
        name,
        "Figs. 6-7: a start inside a dead zone",
        findings,
        [outcome.out_dir / "figures" / "solve.png"],
    )

