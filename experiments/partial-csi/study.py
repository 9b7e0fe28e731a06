"""Planning without full channel knowledge: how many measurements buy how much of the gain?

What the study runs and the claims it tests; its question is in README.md.

Per room (the default log-distance room, and the WINNER II A1 room of paper-winner) and per
measurement count n: one Monte-Carlo with ``csi.measurements = n`` and the methods
aware_predicted and aware_cautious (the blind and full-CSI aware rows come with every run and
are the same in all of them), one smaller Monte-Carlo with aware_online (each pair re-fits
and re-plans every 2 m), the prediction's RMSE and 95 % coverage on the whole map, and the
cost of a re-plan measured in this process on the first pairs, solved by conjugate gradients
on an earlier factor (the method's way) and with a new factor per re-plan (the reference).
Pairs are the engine's draws, so the online pairs are the first pairs of the static runs.

One measurement campaign per room and count: the prior measurements are drawn from the
scenario seed (``csi`` stream), not from the pair, so every pair of a count plans on the same
prediction (computed once per worker) and the bootstrap intervals are over pairs for that one
campaign; the spread between campaigns is not in them.
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from functools import partial

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from joblib.externals.loky import get_reusable_executor
from studylib import HERE, Finding, Options, StudyResult, config, montecarlo, out, random_pairs

from hpfcan.methods.csi import csi_state, prediction_quality
from hpfcan.methods.csi_online import solve_aware_online
from hpfcan.output.figures import COLORS, pyplot, save_figure
from hpfcan.pipeline import build_context
from hpfcan.scenario.config import load_config, parse_config
from hpfcan.study.report import BOOTSTRAP_RESAMPLES, BOOTSTRAP_STREAM

RANK = 95
NAME = "partial-csi"
COUNTS = (10, 30, 100, 300, 1000)
#: Counts at which aware_online runs (each online pair re-fits and re-plans 3 to 6 times).
ONLINE_COUNTS = COUNTS
#: Counts and pairs per count of the re-plan cost comparison (iteration vs a new factor).
COST_COUNTS = (10, 100, 1000)
COST_PAIRS = 2
STATIC = ("aware_predicted", "aware_cautious")
SHOWN = ("blind", "aware", "aware_predicted", "aware_cautious", "aware_online")
LABELS = {
    "blind": "blind",
    "aware": "aware, full CSI",
    "aware_predicted": "aware_predicted",
    "aware_cautious": "aware_cautious (mean - 1 std)",
    "aware_online": "aware_online",
}


def _rooms(quick: bool) -> dict[str, tuple]:
    """Room -> (scenario, static pairs, online pairs).

    The issue's full size: 1000 pairs a count on both rooms for every method, aware_online
    included (it then runs in the static Monte-Carlo, blind and aware solved once for all
    methods). A static pair costs about 0.05 s of CPU on the default room and 0.1 s on
    paper-winner (the exact fading evaluation along its paths), an online pair 0.5 to 1 s
    (three to six re-fits and re-plans): about 2 hours of CPU in all (README).
    """
    default = config(NAME)
    winner = load_config(HERE / NAME / "config-winner.yaml")
    blind_site = default.model_copy(
        update={"csi": default.csi.model_copy(update={"trend": "distance"})}
    )
    if quick:
        return {
            "default room": (default, 100, 4),
            "paper-winner": (winner, 20, 20),  # online in the static runs, as at full size
            "default room, distance trend": (blind_site, 60, 0),
        }
    return {
        "default room": (default, 1000, 1000),
        "paper-winner": (winner, 1000, 1000),
        "default room, distance trend": (blind_site, 300, 0),
    }


def _variant(cfg, count: int, methods, pairs: int):
    data = cfg.to_dict()
    data["csi"] = {**data["csi"], "measurements": count, "methods": list(methods)}
    data["montecarlo"] = {**data["montecarlo"], "trajectories": pairs}
    return parse_config(data, source=f"{NAME} variant")


def _pooled(table: pd.DataFrame, seed: int) -> tuple[dict, dict]:
    """Per method: pooled DCZ share and mean SNR of the samples, with a paired trajectory
    bootstrap 95 % interval (the definitions of `hpfcan plot`), and the bootstrap draws
    (method -> key -> (BOOTSTRAP_RESAMPLES,)) for intervals of derived quantities."""
    ids = np.sort(table["trajectory_id"].unique())
    methods = list(dict.fromkeys(table["method"]))
    wide = table.pivot(index="trajectory_id", columns="method")
    n = wide["n_samples"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float)
    dcz = wide["dcz_fraction"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float) * n
    snr = wide["mean_snr_db"].reindex(index=ids, columns=methods).fillna(0).to_numpy(float) * n
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(BOOTSTRAP_STREAM,)))
    draws = rng.integers(len(ids), size=(BOOTSTRAP_RESAMPLES, len(ids)))
    counts = np.stack([np.bincount(d, minlength=len(ids)) for d in draws]).astype(float)
    result, boots = {}, {}
    for k, method in enumerate(methods):
        boot_n = counts @ n[:, k]
        stats, boots[method] = {}, {}
        for key, values in (("dcz_share", dcz[:, k]), ("mean_snr_db", snr[:, k])):
            boot = counts @ values / boot_n
            stats[key] = values.sum() / n[:, k].sum()
            stats[f"{key}_low"], stats[f"{key}_high"] = np.percentile(boot, [2.5, 97.5])
            boots[method][key] = boot
        result[method] = stats
    return result, boots


def _same_path_share(table: pd.DataFrame, a: str, b: str) -> float:
    """Share of the pairs on which methods `a` and `b` drove practically the same path:
    lengths within one cell (5 cm) and DCZ shares within one point."""
    wide = table.pivot(index="trajectory_id", columns="method")
    length, dcz = wide["length_m"], wide["dcz_fraction"]
    same = (np.abs(length[a] - length[b]) <= 0.05) & (np.abs(dcz[a] - dcz[b]) <= 0.01)
    return float(np.mean(same))


def _gain_share(stats: dict, boots: dict, method: str, key: str) -> tuple[float, float, float]:
    """(method - blind) / (aware - blind), the share of the full-CSI gain a method gets, with
    its paired-bootstrap 95 % interval (blind and aware on the method's own pairs)."""
    point = (stats[method][key] - stats["blind"][key]) / (stats["aware"][key] - stats["blind"][key])
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = (boots[method][key] - boots["blind"][key]) / (
            boots["aware"][key] - boots["blind"][key]
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        low, high = np.nanpercentile(boot, [2.5, 97.5])  # NaN: a resample with no gain
    return float(point), float(low), float(high)


def _replan_costs(cfg, count: int, pairs: int) -> dict:
    """CPU per re-plan and the path difference, iteration vs a new factor, on the first pairs.

    Both ways run in one worker process (one BLAS thread, as the Monte-Carlo's) on the same
    pairs, the prior's prediction and factor made before the clocks start; ``predict_s``,
    ``solve_s`` are CPU seconds per re-plan.
    """
    ctx = build_context(_variant(cfg, count, ("aware_online",), pairs))
    csi_state(ctx).operator("aware_predicted")
    out_ = {}
    paths = {}
    for name, kappa in (("factor", 0.0), ("iterate", None)):
        solve = partial(solve_aware_online, ctx, None)
        if kappa is not None:
            solve = partial(solve, max_kappa=kappa)
        totals = np.zeros(5)  # predict_s, solve_s, replans, cg iterations, factors
        paths[name] = []
        for start, goal in random_pairs(ctx, pairs):
            result, run = solve(start, goal)
            totals += (run.predict_s, run.solve_s, run.replans, run.cg_iterations, run.factors)
            paths[name].append(result.xy_m)
        replans = max(totals[2], 1.0)
        out_[name] = {
            "predict_s": totals[0] / replans,
            "solve_s": totals[1] / replans,
            "replans": int(totals[2]),
            "cg_iterations_per_replan": totals[3] / replans,
            "factored_share": totals[4] / replans,
        }
    deviation = max(
        (np.max(np.abs(a - b)) if a.shape == b.shape else np.inf)
        for a, b in zip(paths["factor"], paths["iterate"], strict=True)
    )
    out_["max_path_deviation_m"] = float(deviation)
    return out_


def _std_spread(prediction, in_region: np.ndarray) -> dict[str, float]:
    """How much the predicted std varies over the region, against the predicted mean."""
    std = prediction.std_snr_db[in_region]
    mean = prediction.mean_snr_db[in_region]
    p = np.percentile
    return {
        "std_median_db": float(np.median(std)),
        "std_p5_db": float(p(std, 5)),
        "std_p95_db": float(p(std, 95)),
        "mean_p5_db": float(p(mean, 5)),
        "mean_p95_db": float(p(mean, 95)),
    }


def _online_with_static(count: int, pairs: int, online_pairs: int) -> bool:
    """aware_online runs in the static Monte-Carlo (blind and aware solved once for all
    methods) when it runs on all its pairs."""
    return count in ONLINE_COUNTS and online_pairs == pairs


def _run_room(room: str, cfg, pairs: int, online_pairs: int, timings: dict) -> dict:
    rows, boots, quality, same, spread, replan = {}, {}, {}, {}, {}, {}
    slug = room.replace(",", "").replace(" ", "-")
    base = build_context(cfg)
    in_region = base.workspace.region == base.region_label
    for count in COUNTS:
        methods = STATIC + (
            ("aware_online",) if _online_with_static(count, pairs, online_pairs) else ()
        )
        static = _variant(cfg, count, methods, pairs)
        outcome, _ = montecarlo(static, out(NAME, f"{slug}-{count}"))
        timings[room, count, "static"] = outcome.manifest
        table = pd.read_parquet(out(NAME, f"{slug}-{count}") / "trajectories.parquet")
        rows[count], boots[count] = _pooled(table, cfg.seed)
        same[count] = _same_path_share(table, "aware_cautious", "aware_predicted")
        if _online_with_static(count, pairs, online_pairs):
            stats, draws = dict(rows[count]), dict(boots[count])
        elif online_pairs and count in ONLINE_COUNTS:
            online = _variant(cfg, count, ("aware_online",), online_pairs)
            outcome, _ = montecarlo(online, out(NAME, f"{slug}-{count}-online"))
            timings[room, count, "online"] = outcome.manifest
            table = pd.read_parquet(out(NAME, f"{slug}-{count}-online") / "trajectories.parquet")
            stats, draws = _pooled(table, cfg.seed)
        if online_pairs and count in ONLINE_COUNTS:
            rows[count]["aware_online"] = stats["aware_online"]
            rows[count]["online_reference"] = {"blind": stats["blind"], "aware": stats["aware"]}
            boots[count]["online"] = draws
        ctx = dataclasses.replace(base, cfg=static)
        t0 = time.process_time()
        prediction = csi_state(ctx).prediction
        timings[room, count, "predict"] = time.process_time() - t0
        quality[count] = prediction_quality(ctx, prediction)
        spread[count] = _std_spread(prediction, in_region)
    if online_pairs:
        costs = Parallel(n_jobs=2, backend="loky")(
            delayed(_replan_costs)(cfg, count, min(COST_PAIRS, online_pairs))
            for count in COST_COUNTS
        )
        replan = dict(zip(COST_COUNTS, costs, strict=True))
        get_reusable_executor().shutdown(wait=True)
    return {
        "rows": rows,
        "boots": boots,
        "quality": quality,
        "same_path": same,
        "std_spread": spread,
        "replan": replan,
    }


def _gain(result: dict, count: int, method: str, key: str) -> tuple[float, float, float]:
    """:func:`_gain_share` of a method at a count (aware_online against its own pairs)."""
    rows, boots = result["rows"][count], result["boots"][count]
    if method == "aware_online":
        reference = rows["online_reference"]
        stats = {**reference, "aware_online": rows["aware_online"]}
        return _gain_share(stats, boots["online"], method, key)
    return _gain_share(rows, boots, method, key)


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
                    label=LABELS[method]
                    + (
                        f" (first {result['online_pairs']} pairs)"
                        if method == "aware_online" and result["online_pairs"] < result["pairs"]
                        else ""
                    ),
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


def _gain_figure(results: dict) -> list:
    """Share of the full-CSI gain against the count, per room and method, with intervals."""
    plt = pyplot()
    fig, axes = plt.subplots(
        2, len(results), figsize=(6.2 * len(results), 8.0), squeeze=False, constrained_layout=True
    )
    styles = {"aware_predicted": "o-", "aware_cautious": "s--", "aware_online": "D-."}
    for col, (room, result) in enumerate(results.items()):
        for row, (key, what) in enumerate(
            (("dcz_share", "DCZ-share reduction"), ("mean_snr_db", "mean-SNR gain"))
        ):
            ax = axes[row, col]
            ax.axhline(100, color=COLORS["aware"], linewidth=1.5, label="full CSI (aware)")
            ax.axhline(0, color=COLORS["blind"], linewidth=1.5, label="blind")
            for method, style in styles.items():
                counts = [c for c in COUNTS if method in result["rows"][c]]
                if not counts:
                    continue
                values = 100 * np.array([_gain(result, c, method, key) for c in counts])
                label = LABELS[method] + (
                    f" ({result['online_pairs']} pairs a count)"
                    if method == "aware_online"
                    else f" ({result['pairs']} pairs a count)"
                )
                ax.errorbar(
                    counts,
                    values[:, 0],
                    yerr=[values[:, 0] - values[:, 1], values[:, 2] - values[:, 0]],
                    fmt=style,
                    color=COLORS[method],
                    capsize=3,
                    markersize=5,
                    label=label,
                )
            ax.set_xscale("log")
            ax.set_xlabel("prior SNR measurements n (random cells, 2 dB noise)")
            ax.set_ylabel(f"share of the full-CSI {what} [%]")
            ax.set_title(f"{room}:\n{what} bought by n measurements")  # fits the panel
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=7.5, loc="best")
    path = out(NAME, "partial-csi-gain")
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


def _share(value: tuple[float, float, float]) -> str:
    return f"{value[0]:.0%} [{value[1]:.0%}, {value[2]:.0%}]"


def _curve(result: dict, method: str) -> str:
    return "; ".join(
        f"n={c}: {_share(_gain(result, c, method, 'dcz_share'))} of the DCZ gain, "
        f"{_share(_gain(result, c, method, 'mean_snr_db'))} of the SNR gain"
        for c in COUNTS
        if method in result["rows"][c]
    )


def _cost_notes(room: str, result: dict, timings: dict) -> list[str]:
    lines = []
    for count in COUNTS:
        static = timings[room, count, "static"]["timings_s"]
        merged = (room, count, "online") not in timings and "aware_online" in result["rows"][count]
        line = (
            f"{room} n={count}: prediction (fit, mean and std on the grid, in this process) "
            f"{timings[room, count, 'predict']:.2f} s CPU; a pair (blind, aware, predicted, "
            f"cautious{', online' if merged else ''}; the prediction and its two factors "
            f"shared) {static['worker_cpu_ms_per_trajectory']:.0f} ms CPU"
        )
        if (room, count, "online") in timings:
            online = timings[room, count, "online"]["timings_s"]
            line += (
                f"; an online pair (blind, aware, aware_online) "
                f"{online['worker_cpu_ms_per_trajectory']:.0f} ms CPU"
            )
        if count in result["replan"]:
            cost = result["replan"][count]
            before, after = cost["factor"], cost["iterate"]
            line += (
                f"; a re-plan (first "
                f"{COST_PAIRS} pairs, {after['replans']} re-plans): re-fit and re-predict "
                f"{1e3 * after['predict_s']:.0f} ms, operator and potential "
                f"{1e3 * after['solve_s']:.0f} ms by conjugate gradients "
                f"({after['cg_iterations_per_replan']:.0f} iterations a re-plan, "
                f"{after['factored_share']:.0%} of the re-plans factored) against "
                f"{1e3 * before['solve_s']:.0f} ms with a new factor each; paths differ by at "
                f"most {cost['max_path_deviation_m']:.1e} m"
            )
        lines.append(line)
    return lines


def run(opts: Options) -> StudyResult:
    if out(NAME).exists():
        shutil.rmtree(out(NAME))
    timings: dict = {}
    rooms = _rooms(opts.quick)
    results = {}
    for room, (cfg, pairs, online_pairs) in rooms.items():
        results[room] = _run_room(room, cfg, pairs, online_pairs, timings)
        results[room].update(pairs=pairs, online_pairs=online_pairs)
    findings, notes = [], []
    for room, result in results.items():
        rows, quality = result["rows"], result["quality"]
        cfg, pairs, online_pairs = rooms[room]
        last = _gain(result, COUNTS[-1], "aware_predicted", "dcz_share")
        blind_dcz = _pct(rows[COUNTS[0]]["blind"]["dcz_share"])
        aware_dcz = _pct(rows[COUNTS[0]]["aware"]["dcz_share"])
        findings.append(
            Finding(
                f"(our check, {room}) How much of the full-CSI gain (blind -> aware) does "
                "planning on the predicted map (aware_predicted) buy, against the number of "
                "measurements? (share of the gain, paired-bootstrap 95 % interval)",
                f"{_curve(result, 'aware_predicted')} ({pairs} pairs per count; blind DCZ "
                f"{blind_dcz}, full-CSI aware {aware_dcz})",
                "holds" if last[0] >= 0.8 else "differs",
            )
        )
        spread = result["std_spread"]
        cautious = "; ".join(
            f"n={c}: {_share(_gain(result, c, 'aware_cautious', 'dcz_share'))} of the DCZ gain "
            f"(predicted {_gain(result, c, 'aware_predicted', 'dcz_share')[0]:.0%}), the "
            f"same path as aware_predicted on {result['same_path'][c]:.0%} of the pairs, std "
            f"{spread[c]['std_p5_db']:.1f}..{spread[c]['std_p95_db']:.1f} dB (5-95 %) against "
            f"a mean map of {spread[c]['mean_p5_db']:.0f}..{spread[c]['mean_p95_db']:.0f} dB"
            for c in COUNTS
        )
        findings.append(
            Finding(
                f"(our check, {room}) Planning on the lower bound mean - 1 std "
                "(aware_cautious), not the mean. A uniform std only rescales the conductivity, "
                "which leaves the potential unchanged: caution acts through the variation of "
                "the std alone.",
                cautious,
                "holds",
            )
        )
        if online_pairs:
            findings.append(
                Finding(
                    f"(our check, {room}) Measuring along the own path every "
                    f"{cfg.csi.measure_every_m:g} m and re-planning every "
                    f"{cfg.csi.replan_every_m:g} m (aware_online): share of the full-CSI gain "
                    "on its own pairs.",
                    f"{_curve(result, 'aware_online')} ({online_pairs} pairs per count, "
                    + (
                        "the static runs' pairs)"
                        if online_pairs == pairs
                        else "the first pairs of the static runs)"
                    ),
                    "holds",
                )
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
                f"{rmse} dB; coverage {coverage} (one measurement campaign per count)",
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
                st = rows[c].get(m)
                cells.append(
                    "-"
                    if st is None
                    else f"{_pct(st['dcz_share'])} [{_pct(st['dcz_share_low'])}, "
                    f"{_pct(st['dcz_share_high'])}]; {st['mean_snr_db']:.1f} dB "
                    f"[{st['mean_snr_db_low']:.1f}, {st['mean_snr_db_high']:.1f}]"
                )
            table.append(f"| {c} | " + " | ".join(cells) + " |")
        if not online_pairs:
            online_note = ""
        elif online_pairs == pairs:
            online_note = " (aware_online on the same pairs)"
        else:
            reference = rows[COUNTS[0]]["online_reference"]
            online_note = (
                f" (aware_online on the first {online_pairs} pairs only; on those pairs blind "
                f"and full-CSI aware have DCZ {_pct(reference['blind']['dcz_share'])} and "
                f"{_pct(reference['aware']['dcz_share'])})"
            )
        notes.append(
            f"{room}: DCZ share and mean SNR with 95 % bootstrap intervals{online_note}:\n\n"
            + "\n".join(table)
        )
    cost = [line for room, result in results.items() for line in _cost_notes(room, result, timings)]
    notes.append(
        "Costs (CPU; Monte-Carlo workers: 2 processes, one BLAS thread each):\n\n"
        + "\n".join(f"- {c}" for c in cost)
    )
    if opts.quick:
        notes.append("Quick run: fewer pairs than the full study.")
    figures = _gain_figure(results) + _headline_figure(results) + _rmse_figure(results)
    return StudyResult(
        NAME, "Planning without full channel knowledge (partial CSI)", findings, figures, notes
    )
