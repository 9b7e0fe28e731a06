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
    # the robot realises the streamline when it stays within its own turning radius at full
    # speed, v_max / u_max, of it; a larger distance means another route (a branch of the fork)
    turning_radius_m = rcfg.max_speed_m_s / rcfg.max_turn_rate_rad_s
    branches = pair.planners["aware"].branches
    to_branch = [hausdorff_m(robot.xy_m, b.trajectory.xy_m) for b in branches]
    nearest = int(np.argmin(to_branch)) if to_branch else -1
    route = (
        f"; the planned route forks ({len(branches)} branches) and the robot follows branch "
        f"{nearest} ({to_branch[nearest]:.3f} m)"
        if len(branches) > 1
        else ""
    )
    free = bool(ctx.workspace.is_free(robot.xy_m).all())
    findings = [
        Finding(
            "A differential-drive robot (eq. 21) realises the aware path through the VVA.",
            f"status {robot.status} in {robot.duration_s:.1f} s; Hausdorff distance to the "
            f"planned streamline {deviation:.3f} m (turning radius {turning_radius_m:.2f} m)"
            f"{route}; min clearance {robot.min_clearance_m:.3f} m; "
            f"max |u| {np.abs(u).max():.2f} rad/s, max |a| {np.abs(a).max():.2f} m/s^2, "
            f"max v {v.max():.2f} m/s",
            verdict(
                robot.status == "reached" and within and free and deviation <= turning_radius_m
            ),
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

