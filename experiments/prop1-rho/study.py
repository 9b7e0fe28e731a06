"""Proposition 1: is |rho| constant along an aware path?.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import numpy as np
from studylib import (
    Finding,
    Options,
    StudyResult,
    config,
    random_pairs,
)

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import rho_variation, upsilon_phi_integral

RANK = 60


def run(opts: Options) -> StudyResult:
    name = "prop1-rho"
    cfg = config(name)
    ctx = build_context(cfg)
    count = 60 if opts.quick else 300
    ratios, spreads, identity, one_over_rho = [], [], [], []
    for start, goal in random_pairs(ctx, count):
        pair = solve_pair(ctx, start, goal)
        result = pair.planners["aware"]
        if not result.trajectory.reached:
            continue
        variation = rho_variation(result.field, result.trajectory.xy_m)
        ratios.append(variation.ratio_max_min)
        spreads.append(variation.relative_std)
        by_length, by_potential = upsilon_phi_integral(result.field, result.trajectory.xy_m)
        identity.append(abs(by_potential / by_length - 1))
        one_over_rho.append(by_length * result.trajectory.rho_start)
    ratios, spreads = np.array(ratios), np.array(spreads)
    identity, one_over_rho = np.array(identity), np.array(one_over_rho)
    findings = [
        Finding(
            "Proposition 1: |rho| is constant along every aware path.",
            f"{len(ratios)} aware paths: rho_max / rho_min (phi in [0.05, 0.95]) median "
            f"{np.median(ratios):.1f}, 10th pct {np.percentile(ratios, 10):.1f}; relative std "
            f"median {np.median(spreads):.2f}",
            "refuted" if np.median(ratios) > 1.5 else "reproduced",
        ),
        Finding(
            "Upsilon = 1/|rho(p'_S)| (eq. 19, a consequence of Proposition 1).",
            f"Upsilon_gamma x rho on S: median {np.median(one_over_rho):.2f}, range "
            f"{one_over_rho.min():.2g} .. {one_over_rho.max():.2g}",
            "refuted" if np.median(abs(one_over_rho - 1)) > 0.1 else "reproduced",
        ),
        Finding(
            "(our check) integral ds/gamma = integral dphi/rho along each streamline.",
            f"relative difference median {np.median(identity):.1e}, 95th pct "
            f"{np.percentile(identity, 95):.1e}, max {identity.max():.1e}",
            "holds" if np.median(identity) < 1e-2 else "differs",
        ),
    ]
    return StudyResult(name, "Proposition 1: is rho constant along a path?", findings)

