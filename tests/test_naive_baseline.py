"""The benchmark's naive baseline computes the same potentials as the factored operator."""

from __future__ import annotations

import numpy as np

from hpfcan.pipeline import build_context, solve_pair
from tests.benchmarks.naive_baseline import naive_context
from tests.montecarlo_scenarios import tiny_config

#: Two direct solves of the same well-conditioned system differ by round-off only: a few
#: hundred ulps of the O(1) potential (a wrong boundary condition would be O(1e-1) off).
PHI_ATOL = 1e-10


def test_naive_baseline_matches_the_factored_solve(monkeypatch):
    from tests.benchmarks import naive_baseline

    calls = []
    spsolve = naive_baseline.spla.spsolve

    def counted(*args, **kwargs):
        calls.append(1)
        return spsolve(*args, **kwargs)

    monkeypatch.setattr(naive_baseline.spla, "spsolve", counted)
    ctx = build_context(tiny_config())
    naive = naive_context(ctx)
    pairs = [((0.3, 1.0), (2.7, 1.0)), ((2.5, 1.8), (0.5, 0.2))]
    for count, (start, goal) in enumerate(pairs, start=1):
        fast, slow = solve_pair(ctx, start, goal), solve_pair(naive, start, goal)
        assert len(calls) == 2 * count, "the baseline must re-solve both planners per pair"
        for planner in ("blind", "aware"):
            phi_fast = fast.planners[planner].field.phi
            phi_slow = slow.planners[planner].field.phi
            np.testing.assert_allclose(phi_slow, phi_fast, rtol=0, atol=PHI_ATOL)
            statuses = {r.planners[planner].trajectory.status for r in (fast, slow)}
            assert len(statuses) == 1
