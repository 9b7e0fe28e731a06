"""Routes around obstacles: signatures tell the two sides of an obstacle apart, and a planner
whose near-best starts lead along both sides reports a fork with both branches."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.potential import build_operator
from hpfcan.planning.routes import FORK_MERIT, find_branches, route_signature
from hpfcan.planning.start_circle import sample_start_circle
from hpfcan.planning.trajectory import trace_from_best_start
from hpfcan.scenario.gallery import scenario
from hpfcan.study.solve import run_solve

SQUARE = {"shape": "rectangle", "min_m": [1.6, 1.6], "max_m": [2.4, 2.4], "loss_db": 12}


def _diagonal_room(**kwargs):
    """A square obstacle centred on the diagonal between start and goal: the grid, the
    obstacle, the source cells and the 76 directions of S (none on the diagonal) are symmetric
    under x <-> y, so the blind potential is, and both sides of the square are equally good."""
    kwargs.setdefault("goal_m", (3.175, 3.175))
    return scenario(
        size_m=(4.0, 4.0),
        resolution_m=0.05,
        obstacles=[SQUARE],
        start_m=(0.825, 0.825),
        bs_m=(2.0, 0.0),
        planner={"start_directions": 76},
        **kwargs,
    )


@pytest.fixture(scope="module")
def diagonal():
    cfg = _diagonal_room()
    ctx = build_context(cfg)
    return ctx, solve_pair(ctx, cfg.agent.start_m, cfg.agent.goal_m)


def test_signatures_tell_the_sides_of_an_obstacle_apart():
    anchors = np.array([[2.0, 2.0], [5.0, 5.0]])
    above = np.array([[1.0, 1.0], [1.0, 3.0], [3.0, 3.0]])
    below = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0]])
    wiggly_below = np.array([[1.0, 1.0], [1.5, 0.5], [2.5, 1.2], [3.5, 1.0], [3.0, 3.0]])
    assert route_signature(above, anchors) == (1, 0)
    assert route_signature(below, anchors) == (0, 0)
    assert route_signature(wiggly_below, anchors) == route_signature(below, anchors)
    # a loop once around the anchor: the difference of the two routes' counts
    loop = np.vstack([above, below[::-1]])
    assert route_signature(loop, anchors)[0] == 1
    # NaN anchors (obstacles the grid does not see) count nothing
    assert route_signature(above, np.array([[np.nan, np.nan]])) == (0,)


def test_signature_of_a_closed_loop_is_its_winding_number():
    """On random closed loops the signed ray crossings equal the winding number about each
    anchor, computed independently by summing the turning angle."""
    rng = np.random.default_rng(7)
    anchors = rng.uniform(-1.0, 1.0, (5, 2))
    for _ in range(40):
        turns = int(rng.integers(-2, 3))
        angle = np.linspace(0.0, 2 * np.pi * turns, 200) + 0.3 * np.sin(np.arange(200) / 7)
        angle[-1] = 2 * np.pi * turns
        radius = rng.uniform(0.3, 2.0) * (1 + 0.3 * np.cos(3 * angle))
        loop = rng.uniform(-0.5, 0.5, 2) + radius[:, None] * np.column_stack(
            [np.cos(angle), np.sin(angle)]
        )
        loop[-1] = loop[0]
        rel = loop[None, :, :] - anchors[:, None, :]
        theta = np.unwrap(np.arctan2(rel[..., 1], rel[..., 0]), axis=1)
        winding = np.rint((theta[:, -1] - theta[:, 0]) / (2 * np.pi)).astype(int)
        assert route_signature(loop, anchors) == tuple(-winding)


def test_a_symmetric_obstacle_forks_the_blind_route_into_two_mirror_branches(diagonal):
    ctx, pair = diagonal
    blind = pair.planners["blind"]
    assert blind.fork and len(blind.branches) == 2
    first, second = blind.branches
    assert first.index == blind.circle.best and first.trajectory is blind.trajectory
    assert first.signature != second.signature
    # mirror images: equal rho (to round-off), equal length, the second is the first mirrored
    assert second.rho_share == pytest.approx(1.0, abs=1e-9)
    assert second.merit == pytest.approx(1.0, abs=1e-6)
    assert second.trajectory.length_m == pytest.approx(first.trajectory.length_m, abs=1e-6)
    mirrored = first.trajectory.xy_m[:, ::-1]
    assert np.abs(mirrored - second.trajectory.xy_m).max() < 1e-6
    # the methods of the blind planner carry the branch count
    assert pair.methods["blind"].branches == 2


def test_an_asymmetric_goal_gives_one_route(diagonal):
    ctx, _ = diagonal
    pair = solve_pair(ctx, (0.825, 0.825), (3.175, 1.0))  # clearly below-right of the square
    blind = pair.planners["blind"]
    assert blind.trajectory.reached and not blind.fork
    assert [b.signature for b in blind.branches] == [(0,)]
    assert pair.methods["blind"].branches == 1


def test_branches_come_from_the_near_best_starts_only(diagonal):
    ctx, pair = diagonal
    blind = pair.planners["blind"]
    trace = {
        "step_m": ctx.step_m,
        "goal_tolerance_m": ctx.goal_tolerance_m,
        "max_length_m": ctx.max_length_m,
    }
    every = find_branches(
        blind.field,
        pair.start_m,
        pair.goal_m,
        blind.circle,
        ctx.anchors,
        chosen=blind.trajectory,
        merit=0.0,
        **trace,
    )
    near = sum(b.starts for b in blind.branches)
    rho = blind.circle.rho
    lo, hi = np.nanmin(rho), np.nanmax(rho)
    assert near == int(np.sum((rho - lo) >= FORK_MERIT * (hi - lo)))
    assert sum(b.starts for b in every) <= int(np.isfinite(rho).sum())
    assert {b.signature for b in blind.branches} <= {b.signature for b in every}


def test_solve_writes_both_branches_and_a_fork_note(tmp_path):
    outcome = run_solve(_diagonal_room(), tmp_path / "out", figures=False)
    branches = pd.read_parquet(tmp_path / "out" / "branches.parquet")
    blind = branches[branches["planner"] == "blind"]
    assert blind["branch"].tolist() == [0, 1] and blind["chosen"].tolist() == [True, False]
    assert set(blind["signature"]) == {"1", "0"}
    for column in ("length_m", "upsilon", "dcz_fraction", "clearance_m", "merit"):
        assert np.isfinite(blind[column].astype(float)).all()
    notes = json.loads((tmp_path / "out" / "manifest.json").read_text())["notes"]
    assert any(note.startswith("fork: the blind route forks") for note in notes)
    assert outcome.summary.set_index("method").loc["blind", "branches"] == 2


def _dead_zone_branches(centre_m, resolution_m=0.05):
    """Branches of the aware planner in a 4 m x 4 m room without obstacles whose conductivity
    drops by 30 dB in a disc of radius 0.6 m (a dead zone: a soft obstacle, no hole)."""
    n = round(4.0 / resolution_m)
    centres = (np.arange(n) + 0.5) * resolution_m
    xx, yy = np.meshgrid(centres, centres)
    gamma = np.where(np.hypot(xx - centre_m[0], yy - centre_m[1]) < 0.6, 1e-3, 1.0)
    op = build_operator(gamma, np.ones((n, n), dtype=bool), resolution_m, "aware")
    start, goal = (0.825, 0.825), (3.175, 3.175)
    field = op.solve(start, goal)
    circle = sample_start_circle(field, start, 0.1, 76)  # no direction on the diagonal
    trace = {
        "step_m": resolution_m / 4,
        "goal_tolerance_m": 1.5 * resolution_m,
        "max_length_m": 16.0,
    }
    chosen = trace_from_best_start(field, start, goal, circle, **trace)
    no_holes = np.empty((0, 2))
    branches = find_branches(field, start, goal, circle, no_holes, chosen=chosen, **trace)
    return branches, chosen, (field, start, goal, circle, trace)


def test_the_mirror_branches_are_told_apart_without_signatures(diagonal):
    """The square's two sides are split by the stagnation point at its corner: the path is
    discontinuous there, so the branches part even when no anchor marks the square (the case
    of routes with one signature: the two sides of a wall's stagnation point where the wall
    or the room's border closes the loop)."""
    ctx, pair = diagonal
    blind = pair.planners["blind"]
    trace = {
        "step_m": ctx.step_m,
        "goal_tolerance_m": ctx.goal_tolerance_m,
        "max_length_m": ctx.max_length_m,
    }
    unseen = np.full((1, 2), np.nan)
    branches = find_branches(
        blind.field,
        pair.start_m,
        pair.goal_m,
        blind.circle,
        unseen,
        chosen=blind.trajectory,
        **trace,
    )
    assert len(branches) == 2 and branches[0].signature == branches[1].signature == (0,)
    assert [b.index for b in branches] == [b.index for b in blind.branches]
    assert [b.starts for b in branches] == [b.starts for b in blind.branches]


def test_a_fan_of_streamlines_is_one_branch():
    """A uniform room and a dead zone (a soft obstacle: the streamlines cross it, refracted,
    so even on the diagonal it splits nothing) give one branch, though the near-best starts'
    paths fan out many cells apart."""
    for centre in ((-9.0, -9.0), (2.6, 1.6), (2.0, 2.0)):  # outside; below the diagonal; on it
        branches, chosen, (field, start, goal, circle, trace) = _dead_zone_branches(centre)
        assert len(branches) == 1 and branches[0].trajectory is chosen
        rho = circle.rho
        near = np.flatnonzero(rho - rho.min() >= FORK_MERIT * (rho.max() - rho.min()))
        assert branches[0].starts == len(near) >= 5
        first, last = (
            trace_from_best_start(field, start, goal, circle, index=k, **trace)
            for k in (near.min(), near.max())
        )
        assert hausdorff_m(first.xy_m, last.xy_m) > 0.1  # > 2 cells


def _distance(a, b):
    """Symmetric Hausdorff distance of two point sets from scipy's exact directed ones."""
    from scipy.spatial.distance import directed_hausdorff

    return max(directed_hausdorff(a, b)[0], directed_hausdorff(b, a)[0])


def _plain_jumps(path_at, distance, a, b, tol):
    """:func:`hpfcan.planning.routes._jumps` written out with every distance in full."""
    from hpfcan.planning.routes import _SHRINK, JUMP_BISECTIONS

    (ta, pa), (tb, pb) = a, b
    d = distance(pa, pb)
    for _ in range(JUMP_BISECTIONS):
        if d <= tol:
            return False
        tm = 0.5 * (ta + tb)
        pm = path_at(tm)
        if pm is None:
            return True
        da, db = distance(pa, pm), distance(pm, pb)
        if max(da, db) <= _SHRINK * d:
            return False
        ta, pa, tb, pb, d = (ta, pa, tm, pm, da) if da >= db else (tm, pm, tb, pb, db)
    return d > tol


def _reference_branches(planner, ctx, start, goal):
    """The fork check written out plainly: every near-best start traced, every distance a full
    Hausdorff distance of numpy-resampled paths (scipy's exact directed distances), every
    bisection traced; groups of neighbours by union, best first. Returns what a Branch holds."""
    from hpfcan.planning.routes import CONTINUITY_CELLS
    from hpfcan.planning.trajectory import segment_is_free, trace_streamline

    def coarse(xy):
        s_vertices = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        s = np.arange(int(np.floor(s_vertices[-1] / (tol / 4) + 1e-9)) + 1) * (tol / 4)
        if s_vertices[-1] - s[-1] > 1e-9:
            s = np.append(s, s_vertices[-1])
        keep = np.concatenate([[True], np.diff(s_vertices) > 0])
        return np.column_stack([np.interp(s, s_vertices[keep], xy[keep, c]) for c in range(2)])

    def path_at(angle):
        theta = np.deg2rad(angle)
        point = start + radius * np.array([np.cos(theta), np.sin(theta)])
        if not segment_is_free(field.operator.in_region, h, start, point):
            return None
        xy, status = trace_streamline(
            field, point, goal, ctx.step_m, ctx.goal_tolerance_m, ctx.max_length_m
        )
        return coarse(np.vstack([start, xy])) if status == "reached" else None

    field, circle = planner.field, planner.circle
    h = field.operator.resolution_m
    tol = CONTINUITY_CELLS * h
    rho = circle.rho
    radius = float(np.hypot(*(circle.points_m[circle.best] - start)))
    merits = (rho - np.nanmin(rho)) / (rho[circle.best] - np.nanmin(rho))
    trace = dict(
        step_m=ctx.step_m, goal_tolerance_m=ctx.goal_tolerance_m, max_length_m=ctx.max_length_m
    )
    paths = {}
    for k in np.flatnonzero(np.nan_to_num(merits, nan=-np.inf) >= FORK_MERIT):
        path = trace_from_best_start(field, start, goal, circle, index=k, **trace)
        if path.reached:
            paths[int(k)] = path
    group = {k: k for k in paths}
    n = len(rho)
    for k in paths:
        nxt = (k + 1) % n
        if nxt in paths and nxt != k:
            same = route_signature(paths[k].xy_m, ctx.anchors) == route_signature(
                paths[nxt].xy_m, ctx.anchors
            )
            angle = float(circle.angles_deg[k])
            a = (angle, coarse(paths[k].xy_m))
            b = (angle + 360 / n, coarse(paths[nxt].xy_m))
            if same and not _plain_jumps(path_at, _distance, a, b, tol):
                old, new = group[nxt], group[k]
                group = {j: new if g == old else g for j, g in group.items()}
    members = {}
    for k in sorted(paths, key=lambda k: (-rho[k], k)):
        members.setdefault(group[k], []).append(k)
    return [
        (
            route_signature(paths[ks[0]].xy_m, ctx.anchors),
            ks[0],
            len(ks),
            float(rho[ks[0]] / rho[circle.best]),
            float(merits[ks[0]]),
            paths[ks[0]].xy_m,
        )
        for ks in members.values()
    ]


def test_branches_are_the_plain_fork_check_bit_for_bit(monkeypatch):
    """The fork check's shortcuts (the sandwich: starts between two paths that bound an open
    region of smooth conductivity are not traced; compiled resampling; distances computed
    only above the threshold they are compared with) change no branch: on Monte-Carlo pairs
    of the default room, forks among them, every field of every branch equals the plain
    check's, which traces every near-best start. Pair 485's aware field has a cut in open
    space across a shadow edge (paths 0.25 deg apart, 0.14 m apart) that the sandwich must not
    hide."""
    from hpfcan.pipeline import solve_pairs
    from hpfcan.planning import routes
    from hpfcan.scenario.config import load_config
    from hpfcan.study.tasks import draw_pair

    cfg = load_config()
    ctx = build_context(cfg)
    ws = ctx.workspace
    free = np.flatnonzero(ws.region.ravel() == ctx.region_label)
    pairs = [
        draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, cfg.montecarlo.min_separation_m)
        for i in [*range(24), 485]
    ]
    traced = []

    def counted(*args, **kwargs):
        traced.append(kwargs["index"])
        return trace_from_best_start(*args, **kwargs)

    monkeypatch.setattr(routes, "trace_from_best_start", counted)
    results = list(solve_pairs(ctx, pairs))
    monkeypatch.undo()
    near = sum(b.starts for pair in results for p in pair.planners.values() for b in p.branches)
    chosen = sum(p.trajectory.reached for pair in results for p in pair.planners.values())
    assert len(traced) < 0.8 * (near - chosen)  # the sandwich skipped starts
    forks = 0
    for (start, goal), pair in zip(pairs, results, strict=True):
        for planner in pair.planners.values():
            expected = _reference_branches(planner, ctx, start, goal)
            got = planner.branches
            assert len(got) == len(expected)
            for branch, (signature, index, starts, rho_share, merit, xy) in zip(
                got, expected, strict=True
            ):
                assert (branch.signature, branch.index, branch.starts) == (signature, index, starts)
                assert (branch.rho_share, branch.merit) == (rho_share, merit)
                assert np.array_equal(branch.trajectory.xy_m, xy)
            forks += len(got) > 1
    assert forks >= 1  # the sample holds a fork, so the jump test is exercised


def test_jump_decisions_are_the_plain_ones_near_every_threshold():
    """_jumps on fans of straight paths whose offsets put the distances just above or below
    each threshold (tol, the shrink share of the distance, the larger half): the decisions
    of the plain check, whose every distance is computed in full."""
    from hpfcan.planning.routes import _SHRINK, _jumps

    x = np.linspace(0.0, 1.0, 41)
    tol = 0.1
    rng = np.random.default_rng(3)
    decisions = set()
    for _ in range(400):
        # offset y(t) of the path from start angle t in [0, 1]: a step at a random angle of a
        # height near a threshold, plus a linear part; some middle starts do not arrive
        kind = rng.integers(3)
        height = tol * (1 + rng.choice([-1, 1]) * rng.choice([1e-3, 1e-9, 0.3]))
        if kind == 1:
            height /= _SHRINK
        where, slope = rng.random(), rng.choice([0.0, tol * rng.random()])
        lost = rng.choice([0.25, 0.5, 0.75]) if rng.random() < 0.25 else -1.0  # a midpoint

        def offset(t, where=where, height=height, slope=slope):
            return (height if t >= where else 0.0) + slope * t

        def path_at(t, lost=lost, offset=offset):
            if t == lost:
                return None
            return np.column_stack([x, np.full_like(x, offset(t))])

        a, b = (0.0, path_at(0.0)), (1.0, path_at(1.0))
        if a[1] is None or b[1] is None:
            continue
        expected = _plain_jumps(path_at, _distance, a, b, tol)
        assert _jumps(path_at, a, b, tol) == expected
        decisions.add(expected)
    assert decisions == {True, False}


def test_the_sandwich_joins_starts_whose_paths_run_along_a_wall(monkeypatch):
    """A start and goal next to the room's border: near-best points of S lie in its first row
    of cells. The region between the run's two end paths touches the wall but holds none, so
    the starts between them are joined untraced, and the branches are the plain check's (every
    near-best start traced)."""
    from hpfcan.planning import routes

    h = 0.05
    op = build_operator(np.ones((40, 80)), np.ones((40, 80), dtype=bool), h, "blind")
    start, goal = np.array([0.5, 0.075]), np.array([3.5, 0.075])
    field = op.solve(start, goal)
    circle = sample_start_circle(field, start, 0.1, 72)
    trace = {"step_m": h / 4, "goal_tolerance_m": 1.5 * h, "max_length_m": 24.0}
    chosen = trace_from_best_start(field, start, goal, circle, **trace)
    no_holes = np.empty((0, 2))
    traced = []

    def counted(*args, **kwargs):
        traced.append(kwargs["index"])
        return trace_from_best_start(*args, **kwargs)

    monkeypatch.setattr(routes, "trace_from_best_start", counted)
    branches = find_branches(field, start, goal, circle, no_holes, chosen=chosen, **trace)
    sandwich_traces = len(traced)
    monkeypatch.setattr(routes, "_near_run", lambda *args: None)  # the plain check
    plain = find_branches(field, start, goal, circle, no_holes, chosen=chosen, **trace)
    near = sum(b.starts for b in plain)
    assert near >= 8 and len(plain) == 1
    # some near-best points lie in cells without a 3 x 3 block of free cells around them
    rho = circle.rho
    near_points = circle.points_m[
        (rho - np.nanmin(rho)) >= FORK_MERIT * np.nanmax(rho - np.nanmin(rho))
    ]
    rows, cols = (near_points[:, ::-1] // h).astype(int).T
    assert not op.interior[rows, cols].all()
    assert sandwich_traces <= 2  # the run's two ends, nothing in between (before: 7)
    assert [(b.signature, b.index, b.starts, b.rho_share, b.merit) for b in branches] == [
        (b.signature, b.index, b.starts, b.rho_share, b.merit) for b in plain
    ]
