"""Pair-by-pair statistics of `hpfcan plot`: hand-made tables, intervals, worst pairs, re-solve."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.paired import (
    comparisons,
    paired_statistics,
    paired_table,
    worst_pairs,
)
from hpfcan.study.report import load_result_dir, resolve_command
from hpfcan.study.solve import run_solve
from tests.montecarlo_scenarios import tiny_config


def _rows(method, status, length, dcz, snr, upsilon):
    n = len(status)
    return pd.DataFrame(
        {
            "trajectory_id": np.arange(n),
            "method": method,
            "status": status,
            "length_m": length,
            "dcz_fraction": dcz,
            "mean_snr_db": snr,
            "upsilon": upsilon,
        }
    )


def _hand_made() -> pd.DataFrame:
    """Five pairs; pair 4's aware path stagnated (NaN metrics), pair 3 has a NaN Upsilon."""
    blind = _rows(
        "blind",
        ["reached"] * 5,
        [2.0, 4.0, 5.0, 3.0, 6.0],
        [0.5, 0.0, 0.2, 0.4, 0.3],
        [1.0, 9.0, 4.0, 2.0, 3.0],
        [10.0, 3.0, 8.0, 6.0, 7.0],
    )
    aware = _rows(
        "aware",
        ["reached", "reached", "reached", "reached", "stagnated"],
        [3.0, 4.0, 20.0, 3.3, np.nan],
        #  better,  tie,  worse, better
        [0.1, 0.0, 0.4, 0.1, np.nan],
        [5.0, 9.0, 3.0, 6.0, np.nan],
        [4.0, 3.0, 9.0, np.nan, np.nan],
    )
    return pd.concat([blind, aware], ignore_index=True)


def test_comparisons_pair_each_method_with_its_blind_baseline():
    methods = ["blind", "blind_zf", "aware", "aware_zf", "aware_robot", "geodesic"]
    assert comparisons(methods) == [
        ("aware", "blind"),
        ("aware_zf", "blind_zf"),
        ("aware_robot", "blind"),
        ("geodesic", "blind"),
    ]
    assert comparisons(["aware", "aware_zf"]) == []


def test_paired_shares_by_hand():
    table = _hand_made()
    pairs = paired_table(table, "aware", "blind")
    # pair 3 (NaN Upsilon) and pair 4 (stagnated) are not compared
    assert pairs["compared"].tolist() == [True, True, True, False, False]
    row = paired_statistics(table, seed=1).set_index("method").loc["aware"]
    assert row["pairs"] == 5 and row["compared"] == 3
    assert row["not_compared"] == "reached / reached 1, stagnated / reached 1"
    assert row["better_dcz"] == pytest.approx(1 / 3)  # pair 0
    assert row["tied_dcz"] == pytest.approx(1 / 3)  # pair 1
    assert row["worse_dcz"] == pytest.approx(1 / 3)  # pair 2
    assert row["better_snr"] == pytest.approx(1 / 3)  # pair 0 only (pair 1 equal, 2 lower)
    assert row["better_upsilon"] == pytest.approx(1 / 3)  # pair 0 (pair 1 equal, 2 higher)
    ratios = np.array([1.5, 1.0, 4.0])
    assert row["length_ratio_median"] == pytest.approx(1.5)
    assert row["length_ratio_p90"] == pytest.approx(np.percentile(ratios, 90))
    assert row["length_ratio_p99"] == pytest.approx(np.percentile(ratios, 99))
    assert row["length_ratio_max"] == pytest.approx(4.0) and row["length_ratio_argmax"] == 2


def _random_table(n=60, seed=4) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    status = np.where(rng.random(n) < 0.1, "max_steps", "reached")
    blind = _rows(
        "blind",
        ["reached"] * n,
        rng.uniform(1, 9, n),
        rng.random(n),
        rng.normal(0, 5, n),
        rng.uniform(5, 50, n),
    )
    aware = _rows(
        "aware",
        status,
        rng.uniform(1, 20, n),
        rng.random(n) * 0.6,
        rng.normal(3, 5, n),
        rng.uniform(3, 40, n),
    )
    return pd.concat([blind, aware], ignore_index=True)


def test_intervals_contain_the_point_estimate_and_are_reproducible():
    table = _random_table()
    stats = paired_statistics(table, seed=9)
    row = stats.iloc[0]
    for name in ("better_dcz", "tied_dcz", "worse_dcz", "better_snr", "better_upsilon"):
        assert row[f"{name}_low"] <= row[name] <= row[f"{name}_high"], name
        assert row[f"{name}_high"] - row[f"{name}_low"] < 0.5
    assert row["better_dcz"] + row["tied_dcz"] + row["worse_dcz"] == pytest.approx(1.0)
    pd.testing.assert_frame_equal(stats, paired_statistics(table, seed=9))


def test_one_pair_has_no_interval():
    table = _hand_made()
    one = table[table["trajectory_id"] == 0]
    row = paired_statistics(one, seed=1).iloc[0]
    assert row["compared"] == 1 and row["better_dcz"] == 1.0
    assert np.isnan(row["better_dcz_low"]) and np.isnan(row["better_dcz_high"])


def test_worst_pairs_are_ordered_and_only_compared():
    table = _random_table()
    pairs = paired_table(table, "aware", "blind")
    worst = worst_pairs(table, "aware", "blind", count=5)
    by_ratio = worst["length_ratio"]
    assert len(by_ratio) == 5
    assert by_ratio["length_ratio"].is_monotonic_decreasing
    done = pairs[pairs["compared"]]
    assert by_ratio["length_ratio"].iloc[0] == pytest.approx(done["length_ratio"].max())
    assert set(by_ratio["trajectory_id"]) <= set(done["trajectory_id"])
    excess = worst["dcz_excess"]
    assert excess["dcz_excess"].is_monotonic_decreasing and (excess["dcz_excess"] > 0).all()
    expected = done.nlargest(5, "dcz_excess")["trajectory_id"].tolist()
    assert excess["trajectory_id"].tolist() == expected


def test_worst_pair_ties_break_by_id():
    table = _hand_made()
    table.loc[(table["method"] == "aware") & (table["trajectory_id"] == 2), "length_m"] = 7.5
    worst = worst_pairs(table, "aware", "blind", count=3)["length_ratio"]
    assert worst["trajectory_id"].tolist() == [0, 2, 1]  # ratios 1.5, 1.5, 1.0


def test_resolving_a_pair_reproduces_its_monte_carlo_rows(tmp_path):
    mc_dir = tmp_path / "mc"
    run_montecarlo(tiny_config(trajectories=12), mc_dir, progress=False)
    result = load_result_dir(mc_dir)
    trajectory_id = 7
    command = resolve_command(result, trajectory_id)
    assert f"--trajectory {trajectory_id}" in command and str(mc_dir / "config.yaml") in command
    outcome = run_solve(
        tiny_config(trajectories=12), tmp_path / "pair", figures=False, trajectory_id=trajectory_id
    )
    rows = result.trajectories[result.trajectories["trajectory_id"] == trajectory_id]
    rows = rows.set_index("method")
    assert outcome.pair.start_m == pytest.approx(
        (rows["start_x_m"].iloc[0], rows["start_y_m"].iloc[0])
    )
    summary = outcome.summary.set_index("method")
    for method in ("blind", "aware", "blind_zf", "aware_zf"):
        assert summary.loc[method, "status"] == rows.loc[method, "status"]
        for column in ("length_m", "dcz_fraction", "upsilon"):
            assert summary.loc[method, column] == pytest.approx(
                rows.loc[method, column], rel=1e-12
            ), (method, column)
