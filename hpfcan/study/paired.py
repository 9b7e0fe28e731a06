"""Paired comparison of two methods over the same start/goal pairs (per trajectory).

Pooled shares (:mod:`hpfcan.study.report`) weigh each path by its length and hide what happens
pair by pair. Here every trajectory id is one paired observation: method ``m`` and its
baseline ``b`` (``blind`` for the reference-antenna methods, ``blind_zf`` for ``aware_zf``)
both planned from the same start to the same goal. Only pairs where **both** paths reached
the goal with finite metrics are compared; the others are counted by status.

Per comparison ``m`` vs ``b`` over the n compared pairs:

- ``better_dcz``, ``better_snr``, ``better_upsilon``: share of pairs where ``m`` is strictly
  better than ``b``: a lower DCZ fraction, a higher mean SNR [dB], a lower Upsilon
  [m/(bit/s/Hz)]; ``tied_dcz`` and ``worse_dcz`` the shares with an equal (both 0 is common)
  and a higher DCZ fraction. Each share has a 95 % percentile-bootstrap interval
  (``*_low``, ``*_high``) over the pairs (resampled with replacement, :data:`RESAMPLES` times,
  all shares on the same resamples, drawn from ``SeedSequence(seed,
  spawn_key=(PAIRED_STREAM,))``); NaN with fewer than two pairs,
- ``length_ratio_*``: the distribution of ``length(m) / length(b)``: median, 90th and 99th
  percentile and maximum (with the trajectory id of the maximum),
- :func:`worst_pairs`: the pairs where ``m`` does worst, by length ratio and by DCZ excess
  ``dcz(m) - dcz(b)``, with their ids so that ``hpfcan solve CONFIG --trajectory ID``
  re-solves them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = [
    "PAIRED_STREAM",
    "RESAMPLES",
    "CONFIDENCE",
    "REACHED",
    "SHARES",
    "comparisons",
    "paired_table",
    "status_counts",
    "bootstrap_mean_interval",
    "paired_statistics",
    "worst_pairs",
]

#: Spawn key of the paired bootstrap under the scenario seed (1: pair draws, 2: pooled shares).
PAIRED_STREAM = 3
RESAMPLES = 2000
CONFIDENCE = 0.95
REACHED = "reached"
_BLOCK = 250  # resamples per vectorised block
_METRICS = ("length_m", "dcz_fraction", "mean_snr_db", "upsilon")
#: The shares of :func:`paired_statistics`, in their column order.
SHARES = ("better_dcz", "tied_dcz", "worse_dcz", "better_snr", "better_upsilon")


def comparisons(methods: list[str]) -> list[tuple[str, str]]:
    """(method, baseline) for every method that has a blind counterpart in `methods`."""
    pairs = []
    for method in methods:
        if method in ("blind", "blind_zf"):
            continue
        baseline = "blind_zf" if method.endswith("_zf") else "blind"
        if baseline in methods:
            pairs.append((method, baseline))
    return pairs


def paired_table(trajectories: pd.DataFrame, method: str, baseline: str) -> pd.DataFrame:
    """One row per trajectory id: the metrics of `method` and `baseline` side by side.

    Columns ``trajectory_id``, ``status_m``, ``status_b``, ``<metric>_m``, ``<metric>_b`` for
    :data:`_METRICS`, ``compared`` (both reached with finite metrics) and, where compared,
    ``length_ratio`` and ``dcz_excess``. Pair coordinates are kept when present.
    """
    keep = ["trajectory_id", "status", *[c for c in _METRICS if c in trajectories]]
    coords = [c for c in ("start_x_m", "start_y_m", "goal_x_m", "goal_y_m") if c in trajectories]
    ours = trajectories.loc[trajectories["method"] == method, keep + coords]
    base = trajectories.loc[trajectories["method"] == baseline, keep]
    table = ours.merge(base, on="trajectory_id", how="inner", suffixes=("_m", "_b"))
    finite = np.isfinite(table[[f"{c}_{s}" for c in _METRICS for s in "mb"]].to_numpy(float))
    table["compared"] = (
        (table["status_m"] == REACHED)
        & (table["status_b"] == REACHED)
        & finite.all(axis=1)
        & (table["length_m_b"] > 0)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        table["length_ratio"] = np.where(
            table["compared"], table["length_m_m"] / table["length_m_b"], np.nan
        )
    table["dcz_excess"] = np.where(
        table["compared"], table["dcz_fraction_m"] - table["dcz_fraction_b"], np.nan
    )
    return table.sort_values("trajectory_id", ignore_index=True)


def bootstrap_mean_interval(
    values: np.ndarray,
    rng: np.random.Generator,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> np.ndarray:
    """Percentile-bootstrap interval of the mean of each column of `values` (n, k).

    Rows (pairs) are resampled with replacement; all columns share the resamples. Returns
    (k, 2) bounds, NaN with fewer than two rows.
    """
    values = np.asarray(values, dtype=float)
    n, k = values.shape
    if n < 2:
        return np.full((k, 2), np.nan)
    means = np.empty((resamples, k))
    for first in range(0, resamples, _BLOCK):
        size = min(_BLOCK, resamples - first)
        index = rng.integers(n, size=(size, n))
        means[first : first + size] = values[index].mean(axis=1)
    tail = 50.0 * (1.0 - confidence)
    return np.percentile(means, [tail, 100.0 - tail], axis=0).T


def status_counts(statuses: pd.Series) -> str:
    """``"reached 38, stagnated 2"``: how many of each status, most frequent first."""
    counts = statuses.value_counts(sort=False).sort_index()
    counts = counts.sort_values(ascending=False, kind="stable")
    return ", ".join(f"{status} {count}" for status, count in counts.items())


def paired_statistics(trajectories: pd.DataFrame, seed: int) -> pd.DataFrame:
    """One row per comparison of :func:`comparisons` (columns in the module docstring)."""
    methods = list(dict.fromkeys(trajectories["method"]))
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PAIRED_STREAM,)))
    rows = []
    for method, baseline in comparisons(methods):
        table = paired_table(trajectories, method, baseline)
        done = table[table["compared"]]
        wins = np.column_stack(
            [
                done["dcz_fraction_m"] < done["dcz_fraction_b"],
                done["dcz_fraction_m"] == done["dcz_fraction_b"],
                done["dcz_fraction_m"] > done["dcz_fraction_b"],
                done["mean_snr_db_m"] > done["mean_snr_db_b"],
                done["upsilon_m"] < done["upsilon_b"],
            ]
        ).astype(float)
        shares = wins.mean(axis=0) if len(done) else np.full(len(SHARES), np.nan)
        bounds = bootstrap_mean_interval(wins, rng)
        ratio = done["length_ratio"].to_numpy()
        row = {
            "method": method,
            "baseline": baseline,
            "pairs": len(table),
            "compared": len(done),
            "not_compared": status_counts(
                table.loc[~table["compared"], "status_m"]
                + " / "
                + table.loc[~table["compared"], "status_b"]
            ),
        }
        for column, name in enumerate(SHARES):
            row[name] = float(shares[column])
            row[f"{name}_low"], row[f"{name}_high"] = (float(v) for v in bounds[column])
        if ratio.size:
            row.update(
                length_ratio_median=float(np.median(ratio)),
                length_ratio_p90=float(np.percentile(ratio, 90)),
                length_ratio_p99=float(np.percentile(ratio, 99)),
                length_ratio_max=float(ratio.max()),
                length_ratio_argmax=int(done["trajectory_id"].iloc[int(np.argmax(ratio))]),
            )
        else:
            row.update(
                length_ratio_median=np.nan,
                length_ratio_p90=np.nan,
                length_ratio_p99=np.nan,
                length_ratio_max=np.nan,
                length_ratio_argmax=-1,
            )
        rows.append(row)
    return pd.DataFrame(rows)


def worst_pairs(
    trajectories: pd.DataFrame, method: str, baseline: str, count: int = 5
) -> dict[str, pd.DataFrame]:
    """The `count` compared pairs where `method` does worst against `baseline`.

    ``"length_ratio"``: the largest ``length(m) / length(b)``; ``"dcz_excess"``: the largest
    positive ``dcz(m) - dcz(b)``. Ties are broken by the trajectory id (smallest first).
    """
    done = paired_table(trajectories, method, baseline)
    done = done[done["compared"]]
    by_ratio = done.sort_values(
        ["length_ratio", "trajectory_id"], ascending=[False, True], kind="stable"
    )
    worse = done[done["dcz_excess"] > 0]
    by_dcz = worse.sort_values(
        ["dcz_excess", "trajectory_id"], ascending=[False, True], kind="stable"
    )
    return {
        "length_ratio": by_ratio.head(count).reset_index(drop=True),
        "dcz_excess": by_dcz.head(count).reset_index(drop=True),
    }
