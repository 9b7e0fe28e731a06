"""Team planners: each robot alone (``blind``, ``aware``) or best responses (``coupled``).

``blind`` and ``aware`` are exactly the single-robot planners: robot k's path is the one
:func:`~hpfcan.pipeline.solve_pair` plans for its own start and goal on the scenario's map.

``coupled`` (better responses, Gauss-Seidel): starting from the aware plans, robots re-plan
in turn, robot k on the conductivity of its own ZF SINR given the others' current plans::

    gamma_k(p) = p_k S(p) eta_k(p, t_k(p)),   eta_k = 1 / [R^-1]_kk
               = 1 - r^H R_o^-1 r,            r_j = u_j^H u_k(p),  R_o = [u_i^H u_j] (others)

with S the single-user ZF SNR map the aware planner uses (``planning_snr_db("zf")``), p_k the
power share (1/K) and eta_k in [0, 1] the share of robot k's gain ZF keeps after nulling the
others (its Schur complement: the others' Gram R_o does not depend on p). The others stand
where their plans put them at ``t_k(p)``, the time robot k would reach p
(:func:`coupled_conductivity_db`). The same :func:`solve_pair` then plans on that
conductivity. Robot k adopts the new route only if it lowers the joint objective, evaluated
exactly on the joint trajectories (:mod:`hpfcan.team.joint`)::

    J = sum_k integral ds_k / log2(1 + SINR_k^ZF)     [m / (bit/s/Hz)], lower is better

(the paper's Upsilon of eq. 19, per robot, summed). J therefore never increases: round 0 is
the independent aware plan, so coupled is never worse on J, and the rounds stop (converged)
when no robot's response is adopted, or after ``team.max_iterations`` rounds. (Plain best
responses, adopted whatever J does, were measured to cycle on the shipped two-robot room.)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from hpfcan.pipeline import PlannerResult, PlanningContext, solve_pair
from hpfcan.planning.analysis import hausdorff_m
from hpfcan.planning.potential import aware_conductivity, build_operator
from hpfcan.planning.trajectory import arc_length_m, point_at_arc_length
from hpfcan.team.directions import channel_directions, grid_directions
from hpfcan.team.joint import agent_metrics, run_jointly
from hpfcan.team.precoding import ZF_RCOND

__all__ = [
    "TIME_WINDOW_S",
    "CoupledPlan",
    "coupled_conductivity_db",
    "joint_objective",
    "plan_alone",
    "plan_coupled",
    "travel_distance_m",
]

#: Half-width of the time window over which a cell's ZF share is averaged [s].
TIME_WINDOW_S = 1.0
#: A response is adopted only if it lowers J by more than this share (not by round-off).
IMPROVEMENT = 1e-9


@dataclass(frozen=True, eq=False)
class CoupledPlan:
    """The coupled planner's result: each robot's plan (its planner result: path, branches,
    route spread) and the objective J after every round."""

    planners: list[PlannerResult]
    objective_by_round: list[float]
    changed_by_round: list[int]
    converged: bool


def plan_alone(ctx: PlanningContext, robots) -> dict[str, list[PlannerResult]]:
    """Every robot's blind and aware plan, each planned alone by :func:`solve_pair`."""
    plans: dict[str, list[PlannerResult]] = {"blind": [], "aware": []}
    for _, agent in robots:
        pair = solve_pair(ctx, agent.start_m, agent.goal_m)
        for planner in plans:
            plans[planner].append(pair.planners[planner])
    return plans


def joint_objective(ctx: PlanningContext, paths: list[np.ndarray]) -> float:
    """J: the robots' summed Upsilon (eq. 19) of their ZF SINR along the joint trajectories."""
    run = run_jointly(ctx.cfg, ctx.channel, paths, "zf")
    threshold = ctx.cfg.planner.dcz_threshold_db
    return float(sum(agent_metrics(run, k, threshold)["upsilon"] for k in range(len(paths))))


def travel_distance_m(ctx: PlanningContext, start_m) -> np.ndarray:
    """Shortest free-space distance (ny, nx) [m] from `start_m` to every cell centre.

    Dijkstra on the 8-connected graph of the planning region's cells (diagonal steps only
    between cells whose two shared neighbours are free); cells outside the region are inf.
    """
    ws = ctx.workspace
    free = ws.region == ctx.region_label
    ny, nx = free.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    h = ws.resolution_m
    rows, cols, weights = [], [], []
    steps = [(0, 1, h), (1, 0, h), (1, 1, h * np.sqrt(2)), (1, -1, h * np.sqrt(2))]
    for dy, dx, length in steps:
        a = free[: ny - dy, max(0, -dx) : nx - max(0, dx)]
        b = free[dy:, max(0, dx) : nx - max(0, -dx) or None]
        ok = a & b
        if dy and dx:  # no corner cutting
            ok &= free[: ny - dy, max(0, dx) : nx - max(0, -dx) or None]
            ok &= free[dy:, max(0, -dx) : nx - max(0, dx)]
        src = index[: ny - dy, max(0, -dx) : nx - max(0, dx)][ok]
        dst = index[dy:, max(0, dx) : nx - max(0, -dx) or None][ok]
        rows.append(src)
        cols.append(dst)
        weights.append(np.full(src.size, length))
    graph = sp.csr_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(ny * nx, ny * nx),
    )
    iy, ix = ws.cell_of(np.asarray(start_m, dtype=float))
    distance = dijkstra(graph, directed=False, indices=int(iy * nx + ix))
    return distance.reshape(ny, nx)


def coupled_conductivity_db(
    ctx: PlanningContext, k: int, robots, paths: list[np.ndarray], directions: np.ndarray
) -> np.ndarray:
    """Robot k's planning SNR map (ny, nx) [dB]: its ZF SINR given the others' `paths`.

    The others stand where their plans put them at the time robot k would reach each cell:
    ``t_k(p) = f d_k(p) / v`` with d_k the free-space distance from its start and f its
    current path length over the free-space distance to its goal (so that t_k(goal) is its
    planned arrival). ``eta_k`` is averaged over the `team.time_samples` instants within
    :data:`TIME_WINDOW_S` of ``t_k(p)`` (the nearest instant if none is that close).
    """
    cfg = ctx.cfg
    speed = cfg.robot.max_speed_m_s
    snr_db = ctx.channel.planning_snr_db("zf") + 10 * np.log10(1.0 / len(paths))
    others = [path for j, path in enumerate(paths) if j != k]
    if not others:
        return snr_db
    start, goal = robots[k][1].start_m, robots[k][1].goal_m
    distance = travel_distance_m(ctx, start)
    gy, gx = ctx.workspace.cell_of(np.asarray(goal, dtype=float))
    stretch = max(arc_length_m(paths[k])[-1] / max(distance[gy, gx], 1e-9), 1.0)
    arrival_s = np.where(np.isfinite(distance), stretch * distance / speed, 0.0)
    instants = np.linspace(0.0, arrival_s.max(), cfg.team.time_samples)
    free = np.isfinite(distance)
    u_cells = directions[free]  # (N, n_T)
    near = np.abs(arrival_s[free][:, None] - instants[None, :])  # (N, B)
    window = near <= TIME_WINDOW_S
    window[np.arange(len(window)), near.argmin(axis=1)] = True
    travelled = np.minimum(speed * instants[:, None], [arc_length_m(p)[-1] for p in others])
    xy = np.stack(
        [point_at_arc_length(path, s) for path, s in zip(others, travelled.T, strict=True)], axis=1
    )  # (B, K-1, 2)
    u_others = channel_directions(cfg, ctx.channel, xy)  # (B, K-1, n_T)
    gram = np.conj(u_others) @ np.swapaxes(u_others, -1, -2)  # R_o[b, i, j] = u_i^H u_j
    r = np.einsum("bjs,ns->bnj", np.conj(u_others), u_cells)  # r[b, n, j] = u_j^H u_k(p_n)
    solved = np.einsum("bij,bnj->bni", np.linalg.pinv(gram, rcond=ZF_RCOND), r)
    eta = np.clip(1.0 - np.real(np.sum(np.conj(r) * solved, axis=-1)), 0.0, 1.0)  # (B, N)
    eta_sum = np.sum(np.where(window.T, eta, 0.0), axis=0)
    weight_sum = window.sum(axis=1)
    eta_map = np.ones(ctx.workspace.shape)
    eta_map[free] = eta_sum / weight_sum
    with np.errstate(divide="ignore"):
        return snr_db + 10 * np.log10(eta_map)


def plan_coupled(ctx: PlanningContext, robots, aware: list[PlannerResult]) -> CoupledPlan:
    """Better-response rounds from the aware plans (see the module docstring)."""
    cfg = ctx.cfg
    directions = grid_directions(cfg, ctx.channel)
    in_region = ctx.workspace.region == ctx.region_label
    current = list(aware)
    value = joint_objective(ctx, [t.trajectory.xy_m for t in current])
    objective = [value]
    changed_by_round: list[int] = []
    converged = False
    for _ in range(cfg.team.max_iterations):
        changed = 0
        for k, (_, agent) in enumerate(robots):
            paths = [t.trajectory.xy_m for t in current]
            snr_db = coupled_conductivity_db(ctx, k, robots, paths, directions)
            gamma = aware_conductivity(snr_db, ctx.gamma_floor_db)
            operator = build_operator(gamma, in_region, ctx.workspace.resolution_m, "coupled")
            own = dataclasses.replace(ctx, operators={**ctx.operators, "aware": operator})
            response = solve_pair(own, agent.start_m, agent.goal_m).planners["aware"]
            moved = hausdorff_m(response.trajectory.xy_m, current[k].trajectory.xy_m)
            if moved <= ctx.workspace.resolution_m:
                continue  # the same route
            trial = [*current[:k], response, *current[k + 1 :]]
            trial_value = joint_objective(ctx, [t.trajectory.xy_m for t in trial])
            if trial_value < value * (1 - IMPROVEMENT):  # it lowers J: robot k takes it
                current, value, changed = trial, trial_value, changed + 1
        objective.append(value)
        changed_by_round.append(changed)
        if changed == 0:
            converged = True
            break
    return CoupledPlan(current, objective, changed_by_round, converged)
