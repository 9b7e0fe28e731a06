"""Independent A1 drops measured against the tables they were drawn from (`hpfcan calibrate`).

Each of N drops (one condition) draws xi ~ N(0, I_5) and a uniform LOS bearing, then the
large-scale parameters (Step 4) and the clusters and rays (Steps 5-10) of
:mod:`hpfcan.radio.models.winner.drop`. From the generated drop it measures:

- ``ds_s``: rms delay spread of the power-delay profile ``P_n / (K + 1)`` at the output
  delays plus ``K / (K + 1)`` at delay 0 (LOS),
- ``asd_deg``, ``asa_deg``: circular angle spread of 3GPP TR 25.996 Annex A over all rays
  (power ``P_n / (M (K + 1))``) and the LOS ray: ``min over Delta of sqrt(sum P_i
  theta_i,mu(Delta)^2 / sum P_i)`` with the bearings shifted by Delta, wrapped to
  [-180, 180), and centred (wrapped again) on their power-weighted mean. The spread is
  constant while no bearing crosses the wrap, so the minimum is taken exactly over one shift
  per gap between neighbouring bearings,
- ``k_db``: the K-factor measured from the powers by the moment method (Greenstein et al.
  1999): ``K = sqrt(1 - g) / (1 - sqrt(1 - g))`` with ``g = Var|h_0|^2 / (E|h_0|^2)^2`` the
  normalised variance of the received power over the random ray phases, which the generated
  ray powers p_i give exactly: ``E|h_0|^2 = sum p_i``, ``E|h_0|^4 = 2 (sum p_i)^2 - sum p_i^2``.
  It equals K when the LOS ray is the only strong path; in NLOS it measures how far the
  finite set of N M rays is from Rayleigh (about -10 dB).

:func:`draw_calibration` gives one row per drop (:data:`INPUT_COLUMNS` and
:data:`MEASURED_COLUMNS`), :func:`statistics_markdown` the measured statistics next to the table
values; :mod:`hpfcan.study.calibrate` writes them and the figure.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numba import njit

from hpfcan.radio.models.winner.drop import Drops, draw_small_scale, lsp_from_normals
from hpfcan.radio.models.winner.tables import A1_TABLES, LSP_NAMES, A1Table

__all__ = [
    "INPUT_COLUMNS",
    "MEASURED_COLUMNS",
    "draw_calibration",
    "rms_delay_spread_s",
    "circular_angle_spread_deg",
    "moment_k_factor",
    "ray_bearings_with_los",
    "ray_powers_with_los",
    "statistics_markdown",
]

INPUT_COLUMNS = ("ds_s_input", "asd_deg_input", "asa_deg_input", "sf_db_input", "k_db_input")
MEASURED_COLUMNS = ("ds_s", "asd_deg", "asa_deg", "k_db")
#: Reference behaviour of the drop-level outputs ([SIM] in sec. 7.6 of the spec): mean and std
#: of log10 output, and the input-output correlation.
_REFERENCE_OUTPUT = {
    "nlos": {
        "ds": "mean -7.62, std 0.21, corr about 0.9",
        "asd": "mean 1.71, std 0.19, corr about 0.9",
        "asa": "mean 1.70, std 0.14, corr about 0.9",
    },
    "los": {
        "ds": "mean -7.42, std 0.32 (reproduced by the D scaling)",
        "asd": "[SIM] mean 1.42, median 1.45, corr about 0.4, drawn with K independent of the "
        "spreads; with the table's ASD-K = -0.6 about 1.50, median 1.53, corr 0.7",
        "asa": "[SIM] mean 1.44, median 1.48, corr about 0.4, drawn with K independent of the "
        "spreads; with the table's ASA-K = -0.6 about 1.52, median 1.55, corr 0.7",
    },
}


def rms_delay_spread_s(drops: Drops) -> np.ndarray:
    """rms delay spread (B,) [s] of the clusters plus the LOS ray at delay 0."""
    k = drops.k_linear[:, None]
    power = np.concatenate([drops.power / (1.0 + k), k / (1.0 + k)], axis=1)
    delay = np.concatenate([drops.delay_s, np.zeros_like(k)], axis=1)
    total = power.sum(axis=1)
    mean = (power * delay).sum(axis=1) / total
    return np.sqrt(np.maximum((power * delay**2).sum(axis=1) / total - mean**2, 0.0))


@njit(cache=True)
def _range_moment(s0, s1, s2, lo, hi, centre):
    """sum p (a - centre)^2 over sorted indices [lo, hi) from prefix sums of p, p a, p a^2."""
    p = s0[hi] - s0[lo]
    m1 = s1[hi] - s1[lo]
    m2 = s2[hi] - s2[lo]
    return m2 - 2.0 * centre * m1 + centre * centre * p


@njit(cache=True)
def _min_circular_spread(angle_deg: np.ndarray, power: np.ndarray) -> np.ndarray:
    """Exact minimum over shifts, O(R log R) per row.

    With the bearings sorted on [0, 360) and doubled (a, a + 360), cutting the circle in the
    gap after sorted bearing g makes the shifted bearings ``y_j = a2_j - (c + 180)`` for
    j = g+1 .. g+R (c = the gap's midpoint). Their wrapped deviations from the mean mu are
    ``a2_j - T + s_j`` with ``T = c + 180 + mu`` and s_j = +360, 0 or -360 on three contiguous
    index ranges (a2 < mu + c, and a2 >= mu + c + 360), so prefix sums give each cut in O(log R).
    """
    rows, r = angle_deg.shape
    out = np.empty(rows)
    for row in range(rows):
        a = angle_deg[row] % 360.0
        order = np.argsort(a)
        a2 = np.concatenate((a[order], a[order] + 360.0))
        p2 = np.concatenate((power[row][order], power[row][order]))
        s0 = np.zeros(2 * r + 1)
        s1 = np.zeros(2 * r + 1)
        s2 = np.zeros(2 * r + 1)
        for j in range(2 * r):
            s0[j + 1] = s0[j] + p2[j]
            s1[j + 1] = s1[j] + p2[j] * a2[j]
            s2[j + 1] = s2[j] + p2[j] * a2[j] * a2[j]
        total = s0[r]
        best = np.inf
        for g in range(r):
            if a2[g + 1] == a2[g] and r > 1:
                continue
            c = 0.5 * (a2[g] + a2[g + 1])
            lo, hi = g + 1, g + 1 + r
            mu = (s1[hi] - s1[lo]) / total - (c + 180.0)
            t = c + 180.0 + mu
            low_end = min(max(np.searchsorted(a2, mu + c), lo), hi)
            high_start = min(max(np.searchsorted(a2, mu + c + 360.0), low_end), hi)
            acc = (
                _range_moment(s0, s1, s2, lo, low_end, t - 360.0)
                + _range_moment(s0, s1, s2, low_end, high_start, t)
                + _range_moment(s0, s1, s2, high_start, hi, t + 360.0)
            )
            best = min(best, acc / total)
        out[row] = np.sqrt(max(best, 0.0)) if r > 1 else 0.0
    return out


def circular_angle_spread_deg(angle_deg: np.ndarray, power: np.ndarray) -> np.ndarray:
    """TR 25.996 Annex A circular angle spread (B,) [deg] of bearings (B, R), powers (B, R)."""
    return _min_circular_spread(
        np.ascontiguousarray(angle_deg, dtype=float), np.ascontiguousarray(power, dtype=float)
    )


def moment_k_factor(power: np.ndarray) -> np.ndarray:
    """Moment-method K (linear) of a sum of random-phase paths with powers (..., R)."""
    total = power.sum(axis=-1)
    root = np.sqrt((power**2).sum(axis=-1)) / total
    with np.errstate(divide="ignore"):
        return root / (1.0 - root)


def draw_calibration(condition: str, drops: int, seed: int) -> pd.DataFrame:
    """N independent drops of `condition`: drawn inputs and measured spreads, one row per drop.

    Drop i uses ``SeedSequence(seed).spawn(drops)[i]`` alone, so any subset or batching of
    the drops gives the same rows.
    """
    table: A1Table = A1_TABLES[condition]
    children = np.random.SeedSequence(seed).spawn(drops)
    rows = []
    batches = []
    for child in children:
        rng = np.random.default_rng(child)
        xi = rng.standard_normal((1, len(LSP_NAMES)))
        bearing = rng.uniform(-180.0, 180.0, size=1)
        lsp = lsp_from_normals(table, xi)
        batches.append(draw_small_scale(table, lsp, bearing, rng))
        rows.append(lsp)
    ds = np.concatenate([rms_delay_spread_s(d) for d in batches])
    aod = np.concatenate([ray_bearings_with_los(d, departure=True) for d in batches])
    aoa = np.concatenate([ray_bearings_with_los(d, departure=False) for d in batches])
    power = np.concatenate([ray_powers_with_los(d) for d in batches])
    with np.errstate(divide="ignore"):
        k_db = 10.0 * np.log10(moment_k_factor(power))
    frame = pd.DataFrame(
        {
            "ds_s_input": np.concatenate([lsp.ds_s for lsp in rows]),
            "asd_deg_input": np.concatenate([lsp.asd_deg for lsp in rows]),
            "asa_deg_input": np.concatenate([lsp.asa_deg for lsp in rows]),
            "sf_db_input": np.concatenate([lsp.sf_db for lsp in rows]),
            "k_db_input": np.concatenate([lsp.k_db for lsp in rows]),
            "ds_s": ds,
            "asd_deg": circular_angle_spread_deg(aod, power),
            "asa_deg": circular_angle_spread_deg(aoa, power),
            "k_db": k_db,
        }
    )
    if not table.is_los:
        frame = frame.drop(columns="k_db_input")
    return frame


def ray_bearings_with_los(drops: Drops, departure: bool) -> np.ndarray:
    """Bearings (B, N M + 1) [deg] of every ray and the LOS ray, departure or arrival side."""
    angles = drops.aod_deg if departure else drops.aoa_deg
    los = drops.los_aod_deg if departure else drops.los_aoa_deg
    return np.concatenate([angles.reshape(len(angles), -1), los[:, None]], axis=1)


def ray_powers_with_los(drops: Drops) -> np.ndarray:
    """Powers (B, N M + 1) of every ray and the LOS ray; each row sums to 1."""
    return np.concatenate(
        [drops.ray_power.reshape(len(drops.power), -1), drops.los_power[:, None]], axis=1
    )


def statistics_markdown(frame: pd.DataFrame, condition: str, drops: int, seed: int) -> str:
    table = A1_TABLES[condition]
    lines = [
        f"# WINNER II A1 {condition.upper()} calibration: {drops} drops, seed {seed}",
        "",
        f"Command: `hpfcan calibrate --condition {condition} --drops {drops} --seed {seed}`. "
        "Table values: WINNER II D1.1.2 Table 4-5, listed in `docs/channel-models.md` with "
        "the expected behaviour of the outputs (in LOS the composite angle spreads of a drop "
        "fall below the table medians). Methods: `hpfcan/radio/models/winner/calibration.py`.",
        "",
        "## Drawn large-scale parameters against the table",
        "",
        "| quantity | table mean | measured mean | table std | measured std |",
        "|---|---|---|---|---|",
    ]
    inputs = {
        "ds": ("log10 DS/s", np.log10(frame["ds_s_input"])),
        "asd": ("log10 ASD/deg", np.log10(frame["asd_deg_input"])),
        "asa": ("log10 ASA/deg", np.log10(frame["asa_deg_input"])),
        "sf": ("SF [dB]", frame["sf_db_input"]),
    }
    if table.is_los:
        inputs["k"] = ("K [dB]", frame["k_db_input"])
    for index, key in enumerate(LSP_NAMES):
        if key not in inputs:
            continue
        label, values = inputs[key]
        lines.append(
            f"| {label} | {table.lsp_mu[index]:.2f} | {values.mean():.3f} | "
            f"{table.lsp_sigma[index]:.2f} | {values.std(ddof=1):.3f} |"
        )
    lines += [
        "",
        "## Cross-correlation of the drawn inputs (normalised, log10/dB)",
        "",
        "| pair | table | measured |",
        "|---|---|---|",
    ]
    keys = [k for k in LSP_NAMES if k in inputs]
    for i, a in enumerate(keys):
        for b in keys[i + 1 :]:
            measured = np.corrcoef(inputs[a][1], inputs[b][1])[0, 1]
            expected = table.correlation[LSP_NAMES.index(a), LSP_NAMES.index(b)]
            lines.append(f"| {a.upper()}-{b.upper()} | {expected:+.2f} | {measured:+.3f} |")
    lines += [
        "",
        "## Spreads measured from the generated clusters and rays",
        "",
        "| quantity | input mean | output mean | output median | output std | corr(input, output) "
        "| reference behaviour |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, column, label in (
        ("ds", "ds_s", "log10 DS/s"),
        ("asd", "asd_deg", "log10 ASD/deg"),
        ("asa", "asa_deg", "log10 ASA/deg"),
    ):
        output = np.log10(frame[column])
        source = inputs[key][1]
        corr = np.corrcoef(source, output)[0, 1]
        lines.append(
            f"| {label} | {source.mean():.3f} | {output.mean():.3f} | {np.median(output):.3f} | "
            f"{output.std(ddof=1):.3f} | {corr:.2f} | {_REFERENCE_OUTPUT[condition][key]} |"
        )
    k_out = frame["k_db"].to_numpy()
    finite = np.isfinite(k_out)
    lines += ["", "## K-factor measured from the powers (moment method)", ""]
    if table.is_los:
        k_in = frame["k_db_input"].to_numpy()
        error = k_out[finite] - k_in[finite]
        lines.append(
            f"Input K: mean {k_in.mean():.2f} dB, std {k_in.std(ddof=1):.2f} dB (table 7, 6). "
            f"Measured K: mean {k_out[finite].mean():.2f} dB, "
            f"std {k_out[finite].std(ddof=1):.2f} dB; "
            f"measured minus input: median {np.median(error):+.2f} dB, "
            f"90 % within {np.quantile(np.abs(error), 0.9):.2f} dB; "
            f"{100 * (1 - finite.mean()):.1f} % of the drops measured K = 0 (-inf dB)."
        )
    else:
        lines.append(
            f"NLOS has no LOS ray (table: n/a), so |h| should be Rayleigh and K near 0: "
            f"median measured K {np.median(np.where(finite, k_out, -np.inf)):.1f} dB, "
            f"{100 * np.mean(k_out < -10):.1f} % of the drops below -10 dB."
        )
    lines += ["", "![CDFs against the table log-normals](figures/calibration-cdf.png)", ""]
    return "\n".join(lines)
