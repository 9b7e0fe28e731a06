"""The Monte-Carlo engine: pair draws, same code path as solve, determinism, output layout."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.errors import ConfigError, ResultsError
from hpfcan.output.tables import samples_frame, summary_frame
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.config import load_config
from hpfcan.scenario.workspace import build_workspace
from hpfcan.study.chunkstore import ChunkStore
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.tasks import (
    SAMPLE_TABLE_COLUMNS,
    TRAJECTORY_COLUMNS,
    StudySpec,
    compute_chunk,
    draw_pair,
    map_key,
    study_fingerprint,
)
from tests.montecarlo_scenarios import tiny_config, write_tiny_config

#: Kolmogorov-Smirnov statistic allowed for 4000 uniform draws: the 0.1 % critical value
#: 1.95 / sqrt(n) = 0.031. The draws are seeded, so the test is deterministic; a biased
#: sampler (e.g. cell centres only, or a shifted cell) exceeds it many times over.
KS_MAX_4000 = 0.031


def _region(cfg):
    ws = build_workspace(cfg.workspace)
    label = int(ws.region_of(np.asarray(cfg.agent.start_m)))
    return ws, label, np.flatnonzero(ws.region.ravel() == label)


def _read(out_dir):
    return (
        pd.read_parquet(out_dir / "trajectories.parquet"),
        pd.read_parquet(out_dir / "samples.parquet"),
    )


def test_pairs_lie_in_the_region_apart_and_reproducibly():
    cfg = tiny_config()
    ws, label, free = _region(cfg)
    d = 0.8
    pairs = [draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, d) for i in range(300)]
    for start, goal in pairs:
        for point in (start, goal):
            assert ws.is_free(point) and ws.region_of(point) == label
        assert math.dist(start, goal) >= d
        assert ws.cell_of(start) != ws.cell_of(goal)
    again = draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, 17, d)
    assert np.array_equal(again[0], pairs[17][0]) and np.array_equal(again[1], pairs[17][1])
    other_seed = draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed + 1, 17, d)
    assert not np.array_equal(other_seed[0], pairs[17][0])
    assert len({tuple(s) for s, _ in pairs}) == len(pairs)


def test_pairs_are_uniform_over_the_free_area():
    """With no separation constraint the start is uniform over the free area: KS in x and y."""
    cfg = load_config()
    ws, label, free = _region(cfg)
    starts = np.array(
        [draw_pair(free, ws.shape[1], ws.resolution_m, cfg.seed, i, 0.0)[0] for i in range(4000)]
    )
    in_region = ws.region == label
    h = ws.resolution_m
    for axis, cells_along in ((0, in_region.sum(axis=0)), (1, in_region.sum(axis=1))):
        # exact CDF of a uniform point of the region projected on the axis: piecewise linear
        edges = np.arange(len(cells_along) + 1) * h
        cdf_at_edges = np.concatenate([[0.0], np.cumsum(cells_along)]) / cells_along.sum()
        values = np.sort(starts[:, axis])
        expected = np.interp(values, edges, cdf_at_edges)
        empirical_hi = np.arange(1, len(values) + 1) / len(values)
        ks = max(np.max(empirical_hi - expected), np.max(expected - empirical_hi + 1 / len(values)))
        assert ks < KS_MAX_4000, f"axis {axis}: KS {ks:.4f}"


def test_impossible_separation_is_a_config_error(tmp_path):
    cfg = tiny_config(min_separation_m=5.0)
    with pytest.raises(ConfigError, match="montecarlo.min_separation_m"):
        run_montecarlo(cfg, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_chunk_rows_are_exactly_what_solve_pair_gives():
    """Same code path as `hpfcan solve`: every row and sample equals a direct solve_pair."""
    cfg = tiny_config()
    ws, label, _ = _region(cfg)
    spec = StudySpec(cfg, label, map_key(cfg, label), 40, 8)
    chunk = compute_chunk(spec, 2)
    assert list(chunk.trajectories.columns[: len(TRAJECTORY_COLUMNS)]) == list(TRAJECTORY_COLUMNS)
    assert list(chunk.samples.columns) == list(SAMPLE_TABLE_COLUMNS)
    assert sorted(chunk.trajectories["trajectory_id"].unique()) == list(range(16, 24))
    ctx = build_context(cfg)
    for trajectory_id, rows in chunk.trajectories.groupby("trajectory_id"):
        first = rows.iloc[0]
        start = (first["start_x_m"], first["start_y_m"])
        goal = (first["goal_x_m"], first["goal_y_m"])
        pair = solve_pair(ctx, start, goal)
        expected = summary_frame(pair)
        got = rows[expected.columns].reset_index(drop=True)
        pd.testing.assert_frame_equal(got, expected, check_dtype=False, check_exact=True)
        expected_samples = samples_frame(pair)
        got_samples = chunk.samples[chunk.samples["trajectory_id"] == trajectory_id]
        pd.testing.assert_frame_equal(
            got_samples[expected_samples.columns].reset_index(drop=True),
            expected_samples,
            check_dtype=False,
            check_exact=True,
        )


def test_chunk_tables_do_not_depend_on_the_block_size(monkeypatch):
    """Pairs solved in blocks of 1, 3 or the default give the same tables, bit for bit."""
    from hpfcan.planning import potential

    cfg = tiny_config()
    _, label, _ = _region(cfg)
    spec = StudySpec(cfg, label, map_key(cfg, label), 40, 10)
    default = compute_chunk(spec, 1)
    for block_size in (1, 3):
        monkeypatch.setattr(potential, "BLOCK_SIZE", block_size)
        chunk = compute_chunk(spec, 1)
        pd.testing.assert_frame_equal(chunk.trajectories, default.trajectories, check_exact=True)
        pd.testing.assert_frame_equal(chunk.samples, default.samples, check_exact=True)


def test_zf_never_adds_dcz_samples_on_the_same_path(tmp_path):
    """||h||^2 >= |h_0|^2 at every cell, so along one path ZF has no more DCZ samples."""
    outcome = run_montecarlo(tiny_config(), tmp_path / "mc", progress=False)
    table = outcome.trajectories.set_index(["trajectory_id", "method"])["dcz_fraction"]
    for planner in ("blind", "aware"):
        ref = table.xs(planner, level="method")
        zf = table.xs(f"{planner}_zf", level="method")
        assert (zf <= ref).all()
    assert (table > 0).any(), "the tiny scenario must have DCZ samples for the test to bite"


def test_same_numbers_for_workers_chunking_and_n(tmp_path):
    """Workers 1 and 2, different chunk sizes, and N as a prefix: identical tables."""
    one = run_montecarlo(tiny_config(workers=1, chunk_size=8), tmp_path / "w1", progress=False)
    two = run_montecarlo(tiny_config(workers=2, chunk_size=3), tmp_path / "w2", progress=False)
    assert one.manifest["plan"]["chunk_size"] != two.manifest["plan"]["chunk_size"]
    traj1, samples1 = _read(tmp_path / "w1")
    traj2, samples2 = _read(tmp_path / "w2")
    pd.testing.assert_frame_equal(traj1, traj2, check_exact=True)
    pd.testing.assert_frame_equal(samples1, samples2, check_exact=True)
    assert len(list((tmp_path / "w2" / "samples.parquet").glob("part-*.parquet"))) > 1
    short = run_montecarlo(tiny_config(trajectories=15), tmp_path / "n15", progress=False)
    pd.testing.assert_frame_equal(
        short.trajectories, traj1[traj1["trajectory_id"] < 15], check_exact=True
    )
    reseeded = tiny_config(trajectories=15).model_copy(update={"seed": 12})
    assert study_fingerprint(reseeded) != study_fingerprint(tiny_config(trajectories=15))
    other = run_montecarlo(reseeded, tmp_path / "seed12", progress=False)
    assert not np.allclose(other.trajectories["start_x_m"], short.trajectories["start_x_m"])


def test_output_layout_and_metadata(tmp_path):
    out = tmp_path / "mc"
    outcome = run_montecarlo(tiny_config(), out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == [
        ".hpfcan",
        "chunks",
        "config.yaml",
        "manifest.json",
        "samples.parquet",
        "trajectories.parquet",
    ]
    traj, samples = _read(out)
    assert len(traj) == 40 * 4 and set(traj["method"]) == {"blind", "blind_zf", "aware", "aware_zf"}
    assert samples.groupby(["trajectory_id", "method"]).size().sum() == traj["n_samples"].sum()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 11 and manifest["backend"] == "loky" and manifest["workers"] == 1
    assert sum(manifest["counts_by_status"].values()) == len(traj)
    assert {"total_s", "compute_wall_s", "worker_cpu_s"} <= set(manifest["timings_s"])
    assert manifest["versions"]["hpfcan"] and manifest["peak_rss_mb"]["main"] > 0
    import pyarrow.parquet as pq

    for path in [out / "trajectories.parquet", *sorted((out / "samples.parquet").iterdir())]:
        meta = json.loads(pq.read_schema(path).metadata[b"hpfcan"])
        assert meta["scenario"] == "tiny" and meta["seed"] == 11
    assert outcome.computed_chunks == 5 and outcome.reused_chunks == 0


def test_non_empty_dir_is_refused(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ResultsError, match="is not empty; pass --resume"):
        run_montecarlo(tiny_config(), out, progress=False)
    with pytest.raises(ResultsError, match="holds no hpfcan Monte-Carlo run"):
        run_montecarlo(tiny_config(), out, resume=True, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]

    config = write_tiny_config(tmp_path / "tiny.yaml")
    result = CliRunner().invoke(app, ["montecarlo", str(config), "--out", str(out)])
    assert result.exit_code == 1
    assert "is not empty; pass --resume" in result.output
    assert "Traceback" not in result.output


def test_resume_checks_the_study_and_a_finished_run_is_kept(tmp_path):
    out = tmp_path / "mc"
    first = run_montecarlo(tiny_config(trajectories=16), out, progress=False)
    again = run_montecarlo(
        tiny_config(trajectories=16, workers=2), out, resume=True, progress=False
    )
    assert again.computed_chunks == 0
    pd.testing.assert_frame_equal(again.trajectories, first.trajectories, check_exact=True)
    with pytest.raises(ResultsError, match=r"montecarlo.trajectories: 16 in the directory, 20 now"):
        run_montecarlo(tiny_config(trajectories=20), out, resume=True, progress=False)


def test_cli_overrides_and_bad_options(tmp_path):
    config = write_tiny_config(tmp_path / "tiny.yaml")
    runner = CliRunner()
    result = runner.invoke(
        app,
        [
            "montecarlo",
            str(config),
            "--out",
            str(tmp_path / "a"),
            "--trajectories",
            "6",
            "--workers",
            "1",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "6 trajectories x 4 methods" in result.output
    assert len(pd.read_parquet(tmp_path / "a" / "trajectories.parquet")) == 24
    result = runner.invoke(
        app, ["montecarlo", str(config), "--out", str(tmp_path / "b"), "--backend", "spark"]
    )
    assert result.exit_code == 1 and "--backend" in result.output
    assert "Traceback" not in result.output
    result = runner.invoke(app, ["montecarlo", "--help"])
    assert result.exit_code == 0 and "--resume" in result.output


@pytest.mark.slow
def test_default_scenario_4000_trajectories(tmp_path):
    """The paper's Fig. 5 study on the shipped scenario (the full 4000, 2 workers)."""
    cfg = load_config()
    outcome = run_montecarlo(cfg, tmp_path / "mc", progress=False)
    table = outcome.trajectories
    assert len(table) == 4000 * 4
    reached = table.groupby("method")["status"].apply(lambda s: (s == "reached").mean())
    assert (reached > 0.9).all()
    weighted = (table["dcz_fraction"] * table["n_samples"]).groupby(table["method"]).sum()
    share = weighted / table.groupby("method")["n_samples"].sum()
    assert share["aware"] < share["blind"]
    assert share["aware_zf"] <= share["aware"] and share["blind_zf"] <= share["blind"]


#: 1000 Fig. 5 pairs: blind / aware / aware_zf DCZ shares with one wall counted twice (the rule
#: before) and with A1's rule (the NLOS fit holds the first wall). Issue 10 measured 0.470 /
#: 0.236 / 0.198 and 0.227 / 0.114 / 0.033 with the grid-snapped start circle; these are the
#: shares with the start direction of issue 9 (point sources, exact near field, and rho on S
#: next to walls from the wall images, which moved the blind shares from 0.469 / 0.195 to
#: 0.4654 / 0.2013: the blind paths of many pairs start next to a wall).
FIG5_SHARES = {
    "every_wall": {"blind": 0.4654, "aware": 0.2432, "aware_zf": 0.2013},
    "a1": {"blind": 0.2013, "aware": 0.1086, "aware_zf": 0.0319},
}


@pytest.mark.slow
@pytest.mark.parametrize("rule", ["a1", "every_wall"])
def test_fig5_shares_under_each_wall_rule(tmp_path, rule):
    cfg = load_config()
    cfg = cfg.model_copy(
        update={
            "channel": cfg.channel.model_copy(update={"wall_rule": rule}),
            "montecarlo": cfg.montecarlo.model_copy(update={"trajectories": 1000}),
        }
    )
    table = run_montecarlo(cfg, tmp_path / "mc", progress=False).trajectories
    weighted = (table["dcz_fraction"] * table["n_samples"]).groupby(table["method"]).sum()
    share = weighted / table.groupby("method")["n_samples"].sum()
    for method, expected in FIG5_SHARES[rule].items():
        assert share[method] == pytest.approx(expected, abs=6e-4)


def test_a_second_run_on_the_same_dir_is_refused(tmp_path):
    out = tmp_path / "mc"
    busy = pytest.raises(ResultsError, match="another hpfcan montecarlo .* is writing")
    with ChunkStore(out).locked(), busy:
        run_montecarlo(tiny_config(trajectories=4), out, resume=True, progress=False)
    run_montecarlo(tiny_config(trajectories=4), out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == [
        ".hpfcan",
        "chunks",
        "config.yaml",
        "manifest.json",
        "samples.parquet",
        "trajectories.parquet",
    ]


def test_a_failed_solve_is_a_row_not_a_crash(tmp_path, monkeypatch):
    from hpfcan.errors import SolverError
    from hpfcan.study import tasks as study

    real = study.solve_pairs

    def failing_for_odd_starts(ctx, pairs, **options):
        pairs = list(pairs)
        for (start, _), result in zip(pairs, real(ctx, pairs, **options), strict=True):
            failed = SolverError("the aware potential violates the maximum principle")
            yield failed if int(start[0] * 1e6) % 2 else result

    monkeypatch.setattr(study, "solve_pairs", failing_for_odd_starts)
    outcome = run_montecarlo(tiny_config(trajectories=12), tmp_path / "mc", progress=False)
    table = outcome.trajectories
    failed = table[table["status"] == study.SOLVER_ERROR]
    assert 0 < failed["trajectory_id"].nunique() < 12
    assert (failed["error"] == "the aware potential violates the maximum principle").all()
    assert failed["n_samples"].eq(0).all() and failed["length_m"].isna().all()
    assert len(failed) == 4 * failed["trajectory_id"].nunique()
    samples = pd.read_parquet(tmp_path / "mc" / "samples.parquet")
    assert not samples["trajectory_id"].isin(failed["trajectory_id"]).any()
    assert outcome.manifest["counts_by_status"][study.SOLVER_ERROR] == len(failed)


def test_extra_methods_are_the_rows_solve_pair_gives():
    """`montecarlo.extra_methods` adds the robot and geodesic rows, computed as in solve."""
    cfg = tiny_config(extra_methods=["aware_robot", "geodesic"])
    ws, label, _ = _region(cfg)
    chunk = compute_chunk(StudySpec(cfg, label, map_key(cfg, label), 6, 3), 1)
    assert set(chunk.trajectories["method"]) >= {"aware_robot", "geodesic"}
    ctx = build_context(cfg)
    for _, rows in chunk.trajectories.groupby("trajectory_id"):
        first = rows.iloc[0]
        pair = solve_pair(
            ctx,
            (first["start_x_m"], first["start_y_m"]),
            (first["goal_x_m"], first["goal_y_m"]),
            extra_methods=("aware_robot", "geodesic"),
        )
        expected = summary_frame(pair)
        got = rows[expected.columns].reset_index(drop=True)
        pd.testing.assert_frame_equal(got, expected, check_dtype=False, check_exact=True)


def test_extra_methods_are_validated():
    with pytest.raises(ConfigError, match="listed once"):
        tiny_config(extra_methods=["geodesic", "geodesic"])
