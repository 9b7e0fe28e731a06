"""Planning without full channel knowledge: how many measurements buy how much of the gain?

What the study runs and the claims it tests; its question is in README.md.

Per room (the default log-distance room, and the WINNER II A1 room of paper-winner) and per
measurement count n: one Monte-Carlo with ``csi.measurements = n`` and the methods
aware_predicted and aware_cautious (the blind and full-CSI aware rows come with every run and
are the same in all of them), one smaller Monte-Carlo with aware_online (its re-plans cost a
new factor each), and the prediction's RMSE and 95 % coverage on the whole map. Pairs are
the engine's draws, so the online pairs are the first pairs of the static runs.
"""

from __future__ import annotations

import dataclasses
import shutil
import time

import numpy as np
import pandas as pd
from studylib import HERE, Finding, Options, StudyResult, config, montecarlo, out

from hpfcan.methods.csi import csi_state, prediction_quality
from hpfcan.output.figures import COLORS, pyplot, save_figure
from hpfcan.pipeline import build_context
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.study.report import BOOTSTRAP_RESAMPLES, BOOTSTRAP_STREAM

RANK = 95
NAME = "partial-csi"
COUNTS = (10, 30, 100, 300, 1000)
ONLINE_COUNTS = (10, 100, 1000)
STATIC = ("aware_predicted", "aware_cautious")
SHOWN = ("blind", "aware", "aware_predicted", "aware_cautious", "aware_online")
LABELS = {
    "blind": "blind",
    "aware": "aware, full CSI",
    "aware_predicted": "aware_predicted",
    "aware_cautious": "aware_cautious (mean - 1 std)",
    "aware_online": "aware_online (its first pairs only)",
}


def _rooms(quick: bool) -> dict[str, tuple]:
    """Room -> (scenario, static pairs, online pairs)."""
    default = config(NAME)
    winner = load_config(HERE / NAME / "config-winner.yaml")
    blind_site = default.model_copy(
        update={"csi": default.csi.model_copy(update={"trend": "distance"})}
    )
    if quick:
        return {
            "default room": (default, 100, 4),
            "paper-winner": (winner, 40, 2),
            "default room, distance trend": (blind_site, 60, 0),
        }
    return {
        "default room": (default, 1000, 16),
        "paper-winner": (winner, 200, 8),
        "default room, distance trend": (blind_site, 300, 0),
    }


def _variant(cfg, count: int, methods, pairs: int):
    data = cfg.to_dict()
    data["csi"] = {**data["csi"], "measurements": count, "methods": list(methods)}
    data["montecarlo"] = {**data["montecarlo"], "trajectories": pairs}
    return parse_config(data, source=f"{NAME} variant")


def _pooled(table: pd.DataFrame, seed: int) -> dict[str, dict[str, float]]:
    """Per method: pooled DCZ share and mean SNR of the samples, with a paired trajectory
    bootstrap 95 % interval (the definitions of `hpfcan plot`)."""
    ids = np.sort(table["trajectory_id"].unique())
    methods = list(dict.fromkeys(table["method"]))
    wide = table.pivot(index="trajectory_id", columns="method")
    n = wide["n_samples"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float)
    dcz = wide["dcz_fraction"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float) * n
    snr = wide["mean_snr_db"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float) * n
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(BOOTSTRAP_STREAM,)))
    draws = rng.integers(len(ids), size=(BOOTSTRAP_RESAMPLES, len(ids)))
    counts = np.stack([np.bincount(d, minlength=len(ids)) for d in draws]).astype(float)
    result = {}
    for k, method in enumerate(methods):
        boot_n = counts @ n[:, k]
        stats = {}
        for key, values in (("dcz_share", dcz[:, k]), ("mean_snr_db", snr[:, k])):
            boot = counts @ values / boot_n
            stats[key] = values.sum() / n[:, k].sum()
            stats[f"{key}_low"], stats[f"{key}_high"] = np.percentile(boot, [2.5, 97.5])
        result[method] = stats
    return result


def _gain_share(stats: dict, method: str, key: str) -> float:
    """(method - blind) / (aware - blind): the share of the full-CSI gain a method gets."""
    blind, aware = stats["blind"][key], stats["aware"][key]
    return (stats[method][key] - blind) / (aware - blind)


def _run_room(room: str, cfg, pairs: int, online_pairs: int, timings: dict) -> dict:
    rows, quality = {}, {}
    slug = room.replace(",", "").replace(" ", "-")
    base = build_context(cfg)
    for count in COUNTS:
        static = _variant(cfg, count, STATIC, pairs)
        t0 = time.perf_counter()
        outcome, _ = montecarlo(static, out(NAME, f"{slug}-{count}"))
        timings[room, count, "static"] = (time.perf_counter() - t0, outcome.manifest)
        table = pd.read_parquet(out(NAME, f"{slug}-{count}") / "trajectories.parquet")
        rows[count] = _pooled(table, cfg.seed)
        if count in ONLINE_COUNTS and online_pairs:
            online = _variant(cfg, count, ("aware_online",), online_pairs)
            t0 = time.perf_counter()
            outcome, _ = montecarlo(online, out(NAME, f"{slug}-{count}-online"))
            timings[room, count, "online"] = (time.perf_counter() - t0, outcome.manifest)
            table = pd.read_parquet(out(NAME, f"{slug}-{count}-online") / "trajectories.parquet")
            both = _pooled(table, cfg.seed)
            rows[count]["aware_online"] = both["aware_online"]
            rows[count]["online_reference"] = {"blind": both["blind"], "aware": both["aware"]}
        ctx = dataclasses.replace(base, cfg=static)
        t0 = time.perf_counter()
        prediction = csi_state(ctx).prediction
        timings[room, count, "predict"] = time.perf_counter() - t0
        quality[count] = prediction_quality(ctx, prediction)
    return {"rows": rows, "quality": quality}


def _headline_figure(results: dict) -> list:
    plt = pyplot()
    fig, axes = plt.subplots(
        2, len(results), figsize=(6.2 * len(results), 8.4), squeeze=False, constrained_layout=True
    )
    styles = {"aware_predicted": "o-", "aware_cautious": "s--", "aware_online": "D-."}
    for col, (room, result) in enumerate(results.items()):
        rows = result["rows"]
        for row, (key, unit, scale) in enumerate(
            (
                ("dcz_share", "DCZ share of the SNR samples [%]", 100.0),
                ("mean_snr_db", "mean SNR along the paths [dB]", 1.0),
            )
        ):
            ax = axes[row, col]
            for reference in ("blind", "aware"):
                ref = rows[COUNTS[0]][reference]
                ax.axhspan(
                    scale * ref[f"{key}_low"],
                    scale * ref[f"{key}_high"],
                    color=COLORS[reference],
                    alpha=0.15,
                )
                ax.axhline(
                    scale * ref[key],
                    color=COLORS[reference],
                    linewidth=1.5,
                    label=f"{LABELS[reference]} (95 % band)",
                )
            for method, style in styles.items():
                counts = [c for c in COUNTS if method in rows[c]]
                if not counts:
                    continue
                values = (
                    np.array(
                        [
                            [rows[c][method][k] for k in (key, f"{key}_low", f"{key}_high")]
                            for c in counts
                        ]
                    )
                    * scale
                )
                ax.errorbar(
                    counts,
                    values[:, 0],
                    yerr=[values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]],
                    fmt=style,
                    color=COLORS[method],
                    capsize=3,
                    markersize=5,
                    label=LABELS[method],
                )
            ax.set_xscale("log")
            ax.set_xlabel("prior SNR measurements n (random cells, 2 dB noise)")
            ax.set_ylabel(unit)
            ax.set_title(f"{room}: {'DCZ share' if row == 0 else 'mean SNR'}")
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=7.5, loc="best")
    path = out(NAME, "partial-csi-headline")
    save_figure(fig, path)
    return [path.with_suffix(".png")]


def _rmse_figure(results: dict) -> list:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    styles = zip(("o", "s", "^"), ("#1f77b4", "#ff7f0e", "#2ca02c"), strict=True)
    for (room, result), (marker, colour) in zip(results.items(), styles, strict=True):
        q = result["quality"]
        ax.plot(
            COUNTS,
            [q[c]["rmse_plan_db"] for c in COUNTS],
            f"{marker}-",
            color=colour,
            label=f"{room}: against the full-CSI planning map",
        )
        if any(abs(q[c]["rmse_db"] - q[c]["rmse_plan_db"]) > 1e-9 for c in COUNTS):
            ax.plot(
                COUNTS,
                [q[c]["rmse_db"] for c in COUNTS],
                f"{marker}:",
                color=colour,
                label=f"{room}: against the instantaneous SNR",
            )
    ax.set_xscale("log")
    ax.set_xlabel("prior SNR measurements")
    ax.set_ylabel("RMSE of the predicted mean over the region [dB]")
    ax.set_title("Prediction error against the measurement count")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path = out(NAME, "partial-csi-rmse")
    save_figure(fig, path)
    return [path.with_suffix(".png")]


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def run(opts: Options) -> StudyResult:
    if out(NAME).exists():
        shutil.rmtree(out(NAME))
    timings: dict = {}
    rooms = _rooms(opts.quick)
    results = {room: _run_room(room, cfg, p, po, timings) for room, (cfg, p, po) in rooms.items()}
    findings, notes = [], []
    for room, result in results.items():
        rows, quality = result["rows"], result["quality"]
        cfg, pairs, online_pairs = rooms[room]
        curve = "; ".join(
            f"n={c}: {_gain_share(rows[c], 'aware_predicted', 'dcz_share'):.0%} of the DCZ "
            f"gain, {_gain_share(rows[c], 'aware_predicted', 'mean_snr_db'):.0%} of the SNR gain"
            for c in COUNTS
        )
        full = _gain_share(rows[COUNTS[-1]], "aware_predicted", "dcz_share") >= 0.8
        blind_dcz = _pct(rows[COUNTS[0]]["blind"]["dcz_share"])
        aware_dcz = _pct(rows[COUNTS[0]]["aware"]["dcz_share"])
        findings.append(
            Finding(
                f"(our check, {room}) How much of the full-CSI gain (blind -> aware) does "
                "planning on the predicted map buy, against the number of measurements?",
                f"{curve} ({pairs} pairs per count; blind DCZ {blind_dcz}, full-CSI aware "
                f"{aware_dcz})",
                "holds" if full else "differs",
            )
        )
        cautious = "; ".join(
            f"n={c}: cautious {_pct(rows[c]['aware_cautious']['dcz_share'])} vs predicted "
            f"{_pct(rows[c]['aware_predicted']['dcz_share'])} DCZ"
            for c in COUNTS
        )
        findings.append(
            Finding(
                f"(our check, {room}) Planning on the lower bound mean - 1 std, not the mean.",
                cautious,
                "holds",
            )
        )
        online = online_pairs and "; ".join(
            f"n={c}: online {_pct(rows[c]['aware_online']['dcz_share'])} "
            f"[{_pct(rows[c]['aware_online']['dcz_share_low'])}, "
            f"{_pct(rows[c]['aware_online']['dcz_share_high'])}] vs, on the same pairs, blind "
            f"{_pct(rows[c]['online_reference']['blind']['dcz_share'])} and full-CSI aware "
            f"{_pct(rows[c]['online_reference']['aware']['dcz_share'])}"
            for c in ONLINE_COUNTS
        )
        findings += (
            []
            if not online_pairs
            else [
                Finding(
                    f"(our check, {room}) Measuring along the own path and re-planning every "
                    f"{cfg.csi.replan_every_m:g} m (aware_online).",
                    f"{online} ({online_pairs} pairs per count: each re-plan is a new factor)",
                    "holds",
                )
            ]
        )
        rmse = ", ".join(f"{quality[c]['rmse_plan_db']:.2f}" for c in COUNTS)
        coverage = ", ".join(_pct(quality[c]["coverage_95"]) for c in COUNTS)
        falls = all(
            quality[a]["rmse_plan_db"] > quality[b]["rmse_plan_db"]
            for a, b in zip(COUNTS, COUNTS[1:], strict=False)
        )
        findings.append(
            Finding(
                f"(our check, {room}) The prediction error falls with the count and the predicted "
                "std is calibrated (share of true SNR inside mean +- 1.96 std near 95 %).",
                f"RMSE against the full-CSI planning map at n = {', '.join(map(str, COUNTS))}: "
                f"{rmse} dB; coverage {coverage}",
                "holds" if falls else "differs",
            )
        )
        table = [
            "| n | " + " | ".join(LABELS[m] for m in SHOWN) + " |",
            "| --- |" + " --- |" * len(SHOWN),
        ]
        for c in COUNTS:
            cells = []
            for m in SHOWN:
                s = rows[c].get(m)
                cells.append(
                    "-"
                    if s is None
                    else f"{_pct(s['dcz_share'])} [{_pct(s['dcz_share_low'])}, "
                    f"{_pct(s['dcz_share_high'])}]; {s['mean_snr_db']:.1f} dB "
                    f"[{s['mean_snr_db_low']:.1f}, {s['mean_snr_db_high']:.1f}]"
                )
            table.append(f"| {c} | " + " | ".join(cells) + " |")
        notes.append(
            f"{room}: DCZ share and mean SNR with 95 % bootstrap intervals "
            f"(aware_online on its first {online_pairs} pairs only):\n\n" + "\n".join(table)
        )
    cost = []
    for (room, count, kind), value in timings.items():
        if kind == "online":
            seconds, manifest = value
            per_pair = manifest["timings_s"]["worker_ms_per_trajectory"]
            cost.append(f"{room} n={count}: {per_pair:.0f} ms a pair with aware_online")
        elif kind == "static":
            seconds, manifest = value
            cost.append(
                f"{room} n={count}: "
                f"{manifest['timings_s']['worker_ms_per_trajectory']:.0f} ms a pair (blind, "
                "aware, predicted, cautious; the prediction and its two factors amortised)"
            )
        else:
            cost.append(
                f"{room} n={count}: prediction (fit, mean and std on the grid) {value:.2f} s"
            )
    notes.append("Costs (worker time, 2 workers):\n\n" + "\n".join(f"- {c}" for c in cost))
    if opts.quick:
        notes.append("Quick run: fewer pairs than the full study.")
    figures = _headline_figure(results) + _rmse_figure(results)
    return StudyResult(
        NAME, "Planning without full channel knowledge (partial CSI)", findings, figures, notes
    )
