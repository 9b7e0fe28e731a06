"""Fig. 8: the differential-drive robot in the cluttered room.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import numpy as np
from studylib import (
    Finding,
    Options,
    StudyResult,
    pct,
    solve,
    verdict,
)

from hpfcan.planning.analysis import hausdorff_m

RANK = 50


def run(opts: Options) -> StudyResult:
    name = "fig8-robot"
    outcome = solve(name)
    ctx, pair = outcome.context, outcome.pair
    robot = pair.extras["aware_robot"]
    rcfg = ctx.cfg.robot
    u, a, v = robot.column("u_rad_s"), robot.column("a_m_s2"), robot.column("v_m_s")
    within = (
        np.abs(u).max() <= rcfg.max_turn_rate_rad_s + 1e-9
        and np.abs(a).max() <= rcfg.max_accel_m_s2 + 1e-9
        and v.max() <= rcfg.max_speed_m_s + 1e-9
    )
    deviation = hausdorff_m(robot.xy_m, pair.planners["aware"].trajectory.xy_m)
    free = bool(ctx.workspace.is_free(robot.xy_m).all())
    findings = [
        Finding(
            "A differential-drive robot (eq. 21) realises the aware path through the VVA.",
            f"status {robot.status} in {robot.duration_s:.1f} s; Hausdorff distance to the "
            f"planned streamline {deviation:.3f} m; min clearance {robot.min_clearance_m:.3f} m; "
            f"max |u| {np.abs(u).max():.2f} rad/s, max |a| {np.abs(a).max():.2f} m/s^2, "
            f"max v {v.max():.2f} m/s",
            verdict(robot.status == "reached" and within and free),
        ),
        Finding(
            "The realised path keeps the aware path's link quality.",
            f"mean SNR {pair.methods['aware_robot'].metrics['mean_snr_db']:.2f} dB realised vs "
            f"{pair.methods['aware'].metrics['mean_snr_db']:.2f} dB planned; DCZ share "
            f"{pct(pair.methods['aware_robot'].metrics['dcz_fraction'])} vs "
            f"{pct(pair.methods['aware'].metrics['dcz_fraction'])}",
            verdict(
                abs(
                    pair.methods["aware_robot"].metrics["mean_snr_db"]
                    - pair.methods["aware"].metrics["mean_snr_db"]
                )
                < 1.0
            ),
        ),
    ]
    return StudyResult(
        name,
        "Fig. 8: the differential-drive robot in the cluttered room",
        findings,
        [outcome.out_dir / "figures" / "robot.png"],
    )

