"""Several robots, one BS: precoders, the joint clock, the team planners and `hpfcan solve`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ConfigError
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.scenario.gallery import paper_like_room
from hpfcan.team.directions import channel_directions, grid_directions
from hpfcan.team.joint import joint_clock, run_jointly, team_sinr_db
from hpfcan.team.planners import coupled_conductivity_db, joint_objective
from hpfcan.team.precoding import mrt_precoder, power_split, precoder, sinr, zf_sinr
from hpfcan.team.solve import AGENT_COLUMNS, solve_team

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
#: round-off level of a zero-forced interference term, relative to the signal
ZF_LEAK = 1e-20
#: agreement of the one-robot team with the single-robot pipeline [dB]
SAME_DB = 1e-9


def _random_channels(rng, n_t=4, k=3):
    return rng.standard_normal((n_t, k)) + 1j * rng.standard_normal((n_t, k))


def test_zf_interference_vanishes_to_round_off(rng):
    H = _random_channels(rng)
    W = precoder("zf", H)
    coupling = np.abs(H.conj().T @ W) ** 2
    off_diagonal = coupling[~np.eye(3, dtype=bool)]
    assert off_diagonal.max() <= ZF_LEAK * np.diag(coupling).min()
    np.testing.assert_allclose(np.linalg.norm(W, axis=0), 1.0)
    # the closed form used along paths is the same SINR as the explicit beams give
    powers = np.array([0.2, 0.3, 0.5])
    np.testing.assert_allclose(zf_sinr(H, powers), sinr(H, W, powers), rtol=1e-10)


def test_mrt_sinr_matches_the_two_user_closed_form(rng):
    H = _random_channels(rng, k=2)
    powers = np.array([0.3, 0.7])
    gamma = sinr(H, mrt_precoder(H), powers)
    S = np.sum(np.abs(H) ** 2, axis=0)
    u = H / np.sqrt(S)
    rho2 = abs(np.vdot(u[:, 0], u[:, 1])) ** 2
    expected = [
        powers[0] * S[0] / (1 + powers[1] * S[0] * rho2),
        powers[1] * S[1] / (1 + powers[0] * S[1] * rho2),
    ]
    np.testing.assert_allclose(gamma, expected, rtol=1e-12)


def test_max_min_power_split_equalises_the_zf_sinr(rng):
    H = _random_channels(rng) * np.array([1.0, 0.2, 3.0])
    powers = power_split(H, "max_min")
    gamma = sinr(H, precoder("zf", H), powers)
    assert powers.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(gamma, gamma[0], rtol=1e-9)
    equal = sinr(H, precoder("zf", H), power_split(H, "equal"))
    assert gamma.min() > equal.min()


@pytest.fixture(scope="module")
def team_room():
    cfg = paper_like_room(resolution_m=0.1)
    return cfg, build_context(cfg)


def test_zf_gain_collapses_for_two_robots_on_one_bearing(team_room):
    cfg, ctx = team_room
    bs = np.array(cfg.base_station.position_m)
    near, far = bs + [0.0, 3.05], bs + [0.0, 6.05]  # the same bearing from the BS
    xy = np.array([[near], [far]])  # (K=2, T=1, 2)
    zf, mrt = team_sinr_db(cfg, ctx.channel, xy, "zf"), team_sinr_db(cfg, ctx.channel, xy, "mrt")
    alone = ctx.channel.sample_snr_db(xy[:, 0], "zf") + 10 * np.log10(0.5)
    assert (zf[:, 0] < alone - 60).all()  # ZF cannot null a user that shares the direction
    assert (mrt[:, 0] > zf[:, 0] + 50).all()  # MRT degrades to interference-limited, not to zero
    apart = np.array([[near], [bs + [4.0, 3.05]]])  # different bearings: ZF beats MRT
    zf_apart = team_sinr_db(cfg, ctx.channel, apart, "zf")
    assert (zf_apart > team_sinr_db(cfg, ctx.channel, apart, "mrt")).all()


def test_a_team_of_one_reproduces_the_single_robot_numbers(team_room):
    cfg, ctx = team_room
    agent = cfg.agent
    single = solve_pair(ctx, agent.start_m, agent.goal_m)
    team = solve_team(ctx, [("solo", agent)])
    for planner in ("blind", "aware"):
        expected = single.methods[f"{planner}_zf"]
        for kind in ("zf", "mrt"):
            run = team.runs[f"{planner}_{kind}"]
            np.testing.assert_allclose(run.s_m[0], expected.s_m, atol=1e-12)
            np.testing.assert_allclose(run.xy_m[0], expected.xy_m, atol=1e-9)
            np.testing.assert_allclose(run.sinr_db[0], expected.snr_db, atol=SAME_DB)
        row = team.agent_rows(cfg.planner.dcz_threshold_db)
        by_method = {r["method"]: r for r in row}
        for column, key in (("mean_sinr_db", "mean_snr_db"), ("dcz_fraction", "dcz_fraction")):
            assert by_method[f"{planner}_zf"][column] == pytest.approx(
                expected.metrics[key], abs=SAME_DB
            )
        # the robot's own plan reports its forks and route spread as the single-robot tables do
        alone = single.planners[planner]
        for kind in ("zf", "mrt"):
            assert by_method[f"{planner}_{kind}"]["branches"] == len(alone.branches)
            np.testing.assert_equal(
                by_method[f"{planner}_{kind}"]["route_spread_m"], alone.route_spread_m
            )
    # with nobody else there is nothing to respond to: coupled keeps the aware plan
    assert team.coupled.changed_by_round == [0]
    np.testing.assert_array_equal(
        team.planners["coupled"][0].trajectory.xy_m, team.planners["aware"][0].trajectory.xy_m
    )


def test_the_joint_clock_samples_every_robot_and_parks_arrived_ones(team_room):
    cfg, ctx = team_room
    speed, spacing = cfg.robot.max_speed_m_s, cfg.planner.sample_spacing_m
    t = joint_clock(np.array([1.0, 0.42]), speed, spacing)
    assert t[0] == 0 and t[-1] == pytest.approx(1.0 / speed)
    assert np.any(np.isclose(t, 0.42 / speed))
    short = np.array([[2.0, 8.0], [2.42, 8.0]])
    long = np.array([[6.0, 9.0], [7.0, 9.0]])
    run = run_jointly(cfg, ctx.channel, [long, short], "zf")
    np.testing.assert_allclose(run.arrival_s, [1.0 / speed, 0.42 / speed])
    parked = run.t_s > run.arrival_s[1]
    assert parked.any()
    np.testing.assert_allclose(run.xy_m[1, parked], np.broadcast_to(short[-1], (parked.sum(), 2)))
    np.testing.assert_allclose(run.s_m[0], np.minimum(speed * run.t_s, 1.0))


def test_the_coupled_conductivity_is_the_zf_sinr_given_the_other(team_room):
    cfg, ctx = team_room
    other = np.array([[7.0, 3.0], [7.0, 3.0 + 1e-9]])  # the other robot stands at (7, 3)
    mine = np.array([[1.0, 8.0], [9.0, 8.0]])
    robots = [("a", cfg.agent), ("b", cfg.agent)]
    directions = grid_directions(cfg, ctx.channel)
    snr_db = coupled_conductivity_db(ctx, 0, robots, [mine, other], directions)
    ws = ctx.workspace
    for x, y in [(3.05, 8.95), (6.95, 6.05), (5.05, 1.05)]:
        iy, ix = ws.cell_of(np.array([x, y]))
        cell = np.array([ws.x_m[ix], ws.y_m[iy]])
        u = channel_directions(cfg, ctx.channel, np.array([cell, other[0]]))
        S = 10 ** (ctx.channel.planning_snr_db("zf")[iy, ix] / 10)
        H = np.array([np.sqrt(S), 1.0]) * u.T  # columns: this cell, the other robot
        expected = sinr(H, precoder("zf", H), np.array([0.5, 0.5]))[0]
        assert snr_db[iy, ix] == pytest.approx(10 * np.log10(expected), abs=1e-6)


def test_config_takes_agent_or_agents_never_both():
    base = load_config(CONFIGS / "two-robots.yaml").to_dict()
    both = {**base, "agent": {"start_m": [1, 1], "goal_m": [2, 2]}}
    with pytest.raises(ConfigError, match="exactly one of agent"):
        parse_config(both)
    too_many = {**base, "agents": base["agents"] * 3}
    with pytest.raises(ConfigError, match="2 to base_station.antennas = 4"):
        parse_config(too_many)
    lonely = {**base, "agents": base["agents"][:1]}
    with pytest.raises(ConfigError, match="needs 2 to"):
        parse_config(lonely)
    twins = {**base, "agents": [base["agents"][0], base["agents"][0]]}
    with pytest.raises(ConfigError, match="names must be unique"):
        parse_config(twins)
    outside = {**base, "agents": [base["agents"][0], {"start_m": [1, 1], "goal_m": [20, 1]}]}
    with pytest.raises(ConfigError, match=r"agents\[1\].goal_m"):
        parse_config(outside)


@pytest.fixture(scope="module")
def shipped_team(tmp_path_factory):
    out = tmp_path_factory.mktemp("team") / "solve"
    result = CliRunner().invoke(app, ["solve", str(CONFIGS / "two-robots.yaml"), "--out", str(out)])
    return result, out


def test_solve_on_the_shipped_team_writes_agents_samples_and_the_figure(shipped_team):
    result, out = shipped_team
    assert result.exit_code == 0, result.output
    agents = pd.read_parquet(out / "agents.parquet")
    assert tuple(agents.columns) == AGENT_COLUMNS
    # robot "top" forks on this room (blind 2 branches, aware 3): the table and a note say so
    forks = agents.set_index(["agent", "method"])["branches"]
    assert forks["top", "aware_zf"] > 1 and forks["right", "aware_zf"] == 1
    assert "fork: robot top, planner aware" in " ".join(result.output.split())
    methods = {f"{p}_{k}" for p in ("blind", "aware", "coupled") for k in ("mrt", "zf")}
    assert set(agents["method"]) == methods
    assert set(agents["agent"]) == {"top", "right"}
    samples = pd.read_parquet(out / "samples.parquet")
    assert {"agent", "t_s", "snr_db", "in_dcz"} <= set(samples.columns)
    for (agent, method), group in samples.groupby(["agent", "method"]):
        row = agents[(agents.agent == agent) & (agents.method == method)].iloc[0]
        assert group["t_s"].max() == pytest.approx(row["arrival_s"])
        assert group["snr_db"].mean() == pytest.approx(row["mean_sinr_db"])
    assert (out / "figures" / "team.png").stat().st_size > 0  # PNG only by default
    assert not (out / "figures" / "team.pdf").exists()


def test_coupled_planning_converges_and_never_loses_to_the_independent_plans(shipped_team):
    result, out = shipped_team
    assert result.exit_code == 0, result.output
    rounds = pd.read_parquet(out / "coupled.parquet")
    assert rounds["objective"].iloc[0] >= rounds["objective"].min()
    assert rounds["changed"].iloc[-1] == 0  # the last round changed no plan: converged
    cfg = load_config(CONFIGS / "two-robots.yaml")
    ctx = build_context(cfg)
    samples = pd.read_parquet(out / "samples.parquet")
    paths = [
        samples[(samples.method == "coupled_zf") & (samples.agent == name)][
            ["x_m", "y_m"]
        ].to_numpy()
        for name, _ in cfg.robots
    ]
    # J of the written coupled plans is the smallest objective of all rounds
    # (rebuilt from the 5 cm samples: the polyline is 0.1 % shorter than the traced one)
    assert joint_objective(ctx, paths) == pytest.approx(rounds["objective"].min(), rel=5e-3)
    assert rounds["objective"].min() < rounds["objective"].iloc[0]


def _tiny_team(**montecarlo):
    from tests.montecarlo_scenarios import TINY_SCENARIO

    data = {key: value for key, value in TINY_SCENARIO.items() if key != "agent"}
    data["agents"] = [
        {"start_m": [0.3, 1.0], "goal_m": [2.7, 1.0]},
        {"start_m": [2.5, 0.3], "goal_m": [0.4, 1.7]},
        {"start_m": [2.0, 1.8], "goal_m": [0.5, 0.3]},
    ]
    data["montecarlo"] = {**data["montecarlo"], "trajectories": 6, "chunk_size": 2, **montecarlo}
    return parse_config(data, source="<tiny team>")


def test_team_montecarlo_is_the_same_whatever_the_workers(tmp_path):
    from hpfcan.study.montecarlo import run_montecarlo
    from tests.montecarlo_scenarios import tiny_config

    one = run_montecarlo(_tiny_team(workers=1), tmp_path / "one", progress=False)
    two = run_montecarlo(_tiny_team(workers=2), tmp_path / "two", progress=False)
    pd.testing.assert_frame_equal(one.trajectories, two.trajectories)
    table = one.trajectories
    assert set(table["agent"]) == {"robot1", "robot2", "robot3"}
    assert len(table) == 6 * 3 * 6  # draws x robots x methods
    assert one.manifest["team"] == ["robot1", "robot2", "robot3"]
    # robot 1's pairs are the single-robot study's pairs of the same seed
    single = run_montecarlo(tiny_config(trajectories=6), tmp_path / "single", progress=False)
    first = table[(table["agent"] == "robot1") & (table["method"] == "aware_zf")]
    lone = single.trajectories[single.trajectories["method"] == "aware_zf"]
    for column in ("start_x_m", "start_y_m", "goal_x_m", "goal_y_m"):
        np.testing.assert_array_equal(first[column].to_numpy(), lone[column].to_numpy())
    samples = pd.read_parquet(tmp_path / "one" / "samples.parquet")
    assert {"trajectory_id", "agent", "method", "t_s", "snr_db", "in_dcz"} <= set(samples.columns)


def test_team_plot_reports_rates_and_the_price_of_ignoring_the_others(tmp_path):
    from hpfcan.study.montecarlo import run_montecarlo

    run_montecarlo(_tiny_team(), tmp_path / "mc", progress=False)
    result = CliRunner().invoke(app, ["plot", str(tmp_path / "mc")])
    assert result.exit_code == 0, result.output
    assert "price of ignoring" in result.output
    report = (tmp_path / "mc" / "report.md").read_text()
    assert "sum rate" in report and "worst robot" in report
    for name in ("sinr_distribution", "team_rates"):
        assert (tmp_path / "mc" / "figures" / f"{name}.png").stat().st_size > 0
    from hpfcan.study.report import load_result_dir
    from hpfcan.study.team_report import per_draw_rates

    table = load_result_dir(tmp_path / "mc").trajectories
    rates = per_draw_rates(table)
    row = rates.iloc[0]
    robots = table[(table.trajectory_id == row.trajectory_id) & (table.method == row.method)]
    if row.all_reached:
        assert row.sum_rate_bps_hz == pytest.approx(robots["mean_rate_bps_hz"].sum())
        assert row.worst_rate_bps_hz == pytest.approx(robots["mean_rate_bps_hz"].min())


def test_mrt_and_zf_share_the_dcz_boundary_for_two_robots_at_0_db(team_room):
    """For K = 2 with equal powers, SINR_ZF <= 1 and SINR_MRT <= 1 both mean S (1 - rho^2) <= 2."""
    cfg, ctx = team_room
    rng = np.random.default_rng(5)
    xy = rng.uniform(0.5, 9.5, size=(2, 400, 2))
    zf = team_sinr_db(cfg, ctx.channel, xy, "zf")
    mrt = team_sinr_db(cfg, ctx.channel, xy, "mrt")
    np.testing.assert_array_equal(zf <= 0, mrt <= 0)
    assert np.abs(zf - mrt).max() > 3  # ... although the SINR themselves differ


def test_montecarlo_command_on_a_team_prints_the_shares(tmp_path):
    import yaml

    path = tmp_path / "team.yaml"
    path.write_text(yaml.safe_dump(_tiny_team(trajectories=4, chunk_size=2).to_dict()))
    result = CliRunner().invoke(
        app, ["montecarlo", str(path), "--out", str(tmp_path / "mc"), "--workers", "1"]
    )
    assert result.exit_code == 0, result.output
    table = pd.read_parquet(tmp_path / "mc" / "trajectories.parquet")
    assert (table.loc[table["status"] == "reached", "n_samples"] > 0).all()
    for method in ("aware_zf", "coupled_zf"):
        assert method in result.output
