"""Fig. 3: communication-aware versus blind in the cluttered room.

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

from hpfcan.planning.analysis import dcz_exit

RANK = 10


def run(opts: Options) -> StudyResult:
    name = "fig3-cluttered"
    outcome = solve(name)
    m = outcome.pair.methods
    ws = outcome.context.workspace
    aware, blind = m["aware"].metrics, m["blind"].metrics
    candidates = outcome.pair.planners["aware"].candidates
    traced = [c for c in candidates if c.status != "start_blocked"]
    reached = sum(c.reached for c in traced)
    clean = sum(bool(ws.is_free(c.xy_m).all()) for c in traced)
    threshold = outcome.context.cfg.planner.dcz_threshold_db
    channel = outcome.context.channel
    in_dcz = [channel.sample_snr_db(c.xy_m) <= threshold for c in traced]
    never = sum(not bool(flags.any()) for flags in in_dcz)
    no_reentry = sum(dcz_exit(np.arange(len(flags)), flags)["reentries"] == 0 for flags in in_dcz)
    findings = [
        Finding(
            "The communication-aware trajectory has a higher mean SNR than the blind one.",
            f"mean SNR {aware['mean_snr_db']:.1f} dB aware vs {blind['mean_snr_db']:.1f} dB "
            f"blind (+{aware['mean_snr_db'] - blind['mean_snr_db']:.1f} dB); aware+ZF "
            f"{m['aware_zf'].metrics['mean_snr_db']:.1f} dB; lengths {aware['length_m']:.2f} m "
            f"vs {blind['length_m']:.2f} m",
            verdict(aware["mean_snr_db"] > blind["mean_snr_db"]),
        ),
        Finding(
            "The aware trajectory avoids the dead zones caused by shadowing.",
            f"DCZ share {pct(aware['dcz_fraction'])} aware vs {pct(blind['dcz_fraction'])} "
            f"blind; the start itself lies at {m['aware'].snr_db[0]:.1f} dB, inside a DCZ",
            "reproduced" if aware["dcz_fraction"] < blind["dcz_fraction"] else "refuted",
        ),
        Finding(
            "Trajectories from every point of S avoid the hard obstacles and the DCZ.",
            f"{clean}/{len(traced)} paths stay in free space and {reached}/{len(traced)} reach "
            f"the goal; {never}/{len(traced)} never touch a DCZ (the start lies in one) and "
            f"{no_reentry}/{len(traced)} never re-enter one after leaving the start's; the "
            f"goal itself lies at {m['aware'].snr_db[-1]:.1f} dB",
            "reproduced"
            if never == len(traced) and clean == len(traced)
            else (
                "differs"
                if clean == len(traced)
                and (no_reentry > len(traced) / 2 or m["aware"].snr_db[-1] <= threshold)
                else "refuted"
            ),
        ),
    ]
    figures = [outcome.out_dir / "figures" / "solve.png"]
    return StudyResult(name, "Fig. 3: aware vs blind in the cluttered room", findings, figures)

