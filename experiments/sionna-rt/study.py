"""Planning on a ray-traced map against planning on the 2-D channel models, scored on the rays.

What the study runs and the claims it tests; its question is in README.md.

The room of ``config.yaml`` is ray-traced once (``channel.model: sionna_rt``, diffraction
on): that map is the truth every path is scored on. The aware planner then plans the same
random pairs three times, on the conductivity of each planning map (the ray-traced one,
``log_distance`` and the ``winner2_a1`` local mean of the same room), each time through
:func:`hpfcan.pipeline.solve_pairs` with a channel map whose planning map is the model's and
whose every other array (what is read along the paths) is the ray-traced one (a
``plan_map: local_mean`` map, the mechanism ``winner2_a1`` plans with). Blind paths do not
depend on the map. It also times the tracer on this machine (maps with and without
diffraction, the path solver per point) and checks the radio map's cell means against exact
path-solver coefficients at random points.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import time

import numpy as np
from studylib import Finding, Options, StudyResult, config, out, pct, random_pairs

from hpfcan.output.figures import COLORS, draw_obstacles, pyplot, save_figure
from hpfcan.pipeline import build_context, solve_pairs
from hpfcan.radio.channel import compute_channel_map
from hpfcan.radio.models import sionna_rt
from hpfcan.scenario.config import parse_config
from hpfcan.scenario.workspace import build_workspace

RANK = 97
NAME = "sionna-rt"
PLANNING_MODELS = ("sionna_rt", "log_distance", "winner2_a1")
LABELS = {
    "sionna_rt": "ray-traced (Sionna RT)",
    "log_distance": "log_distance",
    "winner2_a1": "winner2_a1 (local mean)",
}
SCORED = ("blind", "aware", "aware_zf")
#: Spawn key of the pair bootstrap and of the path-solver check points.
BOOTSTRAP_STREAM = 5
BOOTSTRAP_RESAMPLES = 2000
CHECK_POINTS = 60
#: Rays per element of the path solver in that check (the map's own count costs seconds a point).
CHECK_RAYS = 1_000_000


def _log(t0: float, what: str) -> None:
    print(f"    [{NAME}] {time.perf_counter() - t0:6.0f} s  {what}", flush=True)


def _model(cfg, model: str):
    data = cfg.to_dict()
    data["channel"] = {"model": model}
    return parse_config(data, source=f"experiments/{NAME}/config.yaml, channel.model {model}")


def _clock(task):
    wall, cpu = time.perf_counter(), time.process_time()
    value = task()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def _traced_truth(cfg, ws) -> tuple[object, dict, list[str]]:
    """The ray-traced map (traced afresh into an empty cache, timed) and a fresh trace
    without diffraction for comparison."""
    timings = {}
    no_diffraction = cfg.model_copy(
        update={"channel": cfg.channel.model_copy(update={"diffraction": False})}
    )
    _, wall, cpu = _clock(lambda: sionna_rt.per_antenna_power(no_diffraction, ws))
    timings["radio_map_without_diffraction"] = {"wall_s": wall, "cpu_s": cpu}
    saved = os.environ.get("HPFCAN_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="hpfcan-study-cache-") as cache:
        os.environ["HPFCAN_CACHE_DIR"] = cache
        try:
            truth, wall, cpu = _clock(lambda: compute_channel_map(cfg, ws))
        finally:
            os.environ.pop("HPFCAN_CACHE_DIR")
            if saved is not None:
                os.environ["HPFCAN_CACHE_DIR"] = saved
    timings["radio_map_with_diffraction"] = {"wall_s": wall, "cpu_s": cpu}
    load = os.getloadavg()
    timings["load_average_1min"] = load[0]
    n_t = cfg.base_station.antennas
    notes = [
        f"Radio map {ws.shape[1]} x {ws.shape[0]} cells, {n_t} per-antenna maps in one call "
        f"({cfg.channel.rays:,} rays per element, max depth {cfg.channel.max_depth}): without "
        f"diffraction {timings['radio_map_without_diffraction']['wall_s']:.1f} s wall / "
        f"{timings['radio_map_without_diffraction']['cpu_s']:.1f} s CPU, with diffraction "
        f"{wall:.1f} s wall / {cpu:.1f} s CPU (load average {load[0]:.1f} on "
        f"{os.cpu_count()} cores)."
    ]
    return truth, timings, notes


def _exact_check(cfg, ws, truth) -> tuple[dict, str]:
    """Path-solver coefficients at random free points against the map's cell means."""
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(BOOTSTRAP_STREAM, 1)))
    free = np.flatnonzero(~ws.blocked.ravel())
    cells = rng.choice(free, CHECK_POINTS, replace=False)
    iy, ix = np.unravel_index(cells, ws.shape)
    points = np.column_stack([ws.x_m[ix], ws.y_m[iy]])
    solver_cfg = cfg.model_copy(
        update={"channel": cfg.channel.model_copy(update={"rays": CHECK_RAYS})}
    )
    h, wall, cpu = _clock(lambda: sionna_rt.exact_channel_at(solver_cfg, points))
    exact_zf = np.sum(np.abs(h) ** 2, axis=-1)
    mean_zf = np.sum(np.abs(truth.h[iy, ix]) ** 2, axis=-1)
    ratio_db = 10 * np.log10(exact_zf / mean_zf)
    bias_db = 10 * np.log10(exact_zf.mean() / mean_zf.mean())
    check = {
        "points": CHECK_POINTS,
        "path_solver_wall_s_per_point": wall / CHECK_POINTS,
        "path_solver_cpu_s_per_point": cpu / CHECK_POINTS,
        "zf_power_bias_db": float(bias_db),
        "zf_point_minus_mean_db_median": float(np.median(ratio_db)),
        "zf_point_minus_mean_db_p10_p90": [float(v) for v in np.percentile(ratio_db, [10, 90])],
    }
    note = (
        f"Exact coefficients (path solver, {CHECK_RAYS:,} rays per element) at {CHECK_POINTS} "
        "random free cell centres: "
        f"{1000 * wall / CHECK_POINTS:.0f} ms wall / {1000 * cpu / CHECK_POINTS:.0f} ms CPU a "
        f"point; their ZF power ||h||^2 averaged over the points is {bias_db:+.2f} dB from the "
        f"radio map's cell means there, a point's own value {np.percentile(ratio_db, 10):+.1f} "
        f"to {np.percentile(ratio_db, 90):+.1f} dB from its cell mean (10th to 90th "
        "percentile: the coherent multipath fading that a cell mean averages out)."
    )
    return check, note


def _sums(results, method: str) -> np.ndarray:
    """Per pair: samples in the DCZ, sum of the SNR samples [dB], number of samples (3, P)."""
    rows = [r.methods[method] for r in results]
    return np.array([[m.in_dcz.sum(), m.snr_db.sum(), m.in_dcz.size] for m in rows], float).T


def _pooled(sums: np.ndarray, picks: np.ndarray) -> dict:
    """Pooled DCZ share and mean SNR over every sample of every pair, with a pair-bootstrap
    95 % interval (`picks`: the resampled pair indices, shared by all rows: paired)."""
    dcz, snr, n = sums
    boot_dcz = dcz[picks].sum(1) / n[picks].sum(1)
    boot_snr = snr[picks].sum(1) / n[picks].sum(1)
    return {
        "dcz_share": float(dcz.sum() / n.sum()),
        "dcz_share_ci": [float(v) for v in np.percentile(boot_dcz, [2.5, 97.5])],
        "mean_snr_db": float(snr.sum() / n.sum()),
        "mean_snr_db_ci": [float(v) for v in np.percentile(boot_snr, [2.5, 97.5])],
    }


def _paired_difference(a: np.ndarray, b: np.ndarray, picks: np.ndarray) -> dict:
    """DCZ share of `a` minus that of `b` (same pairs), with its paired 95 % interval."""
    share = [s[0][picks].sum(1) / s[2][picks].sum(1) for s in (a, b)]
    diff = share[0] - share[1]
    return {
        "difference": float(a[0].sum() / a[2].sum() - b[0].sum() / b[2].sum()),
        "ci": [float(v) for v in np.percentile(diff, [2.5, 97.5])],
    }


def run(opts: Options) -> StudyResult:
    t0 = time.perf_counter()
    cfg = config(NAME)
    pairs_count = 40 if opts.quick else cfg.montecarlo.trajectories
    ws = build_workspace(cfg.workspace, cfg.inflation_m)
    truth, timings, notes = _traced_truth(cfg, ws)
    _log(t0, "ray-traced the truth (and once without diffraction)")
    check, check_note = _exact_check(cfg, ws, truth)
    notes.append(check_note)
    _log(t0, "path-solver check")
    maps = {"sionna_rt": truth}
    for model in PLANNING_MODELS[1:]:
        maps[model] = compute_channel_map(_model(cfg, model), ws)
    truth_ctx = build_context(cfg, channel=truth)
    pairs = random_pairs(truth_ctx, pairs_count)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=(BOOTSTRAP_STREAM,)))
    sums: dict[str, np.ndarray] = {}
    failed: dict[str, int] = {}
    for model, channel in maps.items():
        planning = dataclasses.replace(
            truth,
            plan_map="local_mean",
            snr_mean_db=channel.planning_snr_db("reference"),
            snr_zf_mean_db=channel.planning_snr_db("zf"),
        )
        ctx = build_context(cfg, channel=planning, region_label=truth_ctx.region_label)
        outcomes = list(solve_pairs(ctx, pairs))
        results = [r for r in outcomes if not isinstance(r, Exception)]
        failed[model] = len(outcomes) - len(results)
        if failed[model]:
            raise RuntimeError(f"{failed[model]} pair(s) could not be solved on {model}")
        _log(t0, f"{len(pairs)} pairs planned on {model}")
        methods = SCORED if model == "sionna_rt" else SCORED[1:]
        for method in methods:
            key = method if method == "blind" else f"{method} on {model}"
            sums[key] = _sums(results, method)
    picks = rng.integers(0, len(pairs), size=(BOOTSTRAP_RESAMPLES, len(pairs)))
    scores = {key: _pooled(value, picks) for key, value in sums.items()}
    against_traced = {
        f"{method} on {model}": _paired_difference(
            sums[f"{method} on {model}"], sums[f"{method} on sionna_rt"], picks
        )
        for method in SCORED[1:]
        for model in PLANNING_MODELS[1:]
    }
    free = ~ws.blocked
    differences = {
        model: float(np.median(maps[model].planning_snr_db("reference")[free] - truth.snr_db[free]))
        for model in PLANNING_MODELS[1:]
    }
    figures = [_maps_figure(truth_ctx, maps), _scores_figure(scores, pairs_count)]
    out_dir = out(NAME)
    (out_dir / "scores.json").write_text(
        json.dumps(
            {
                "pairs": pairs_count,
                "scores": scores,
                "timings": timings,
                "exact_check": check,
                "median_planning_map_minus_traced_db": differences,
                "dcz_share_minus_planned_on_traced": against_traced,
            },
            indent=2,
        )
        + "\n",
        encoding="utf-8",
    )
    blind = scores["blind"]
    own = scores["aware on sionna_rt"]
    findings = [
        Finding(
            "Planning on the ray-traced map lowers the DCZ share against blind paths, scored on "
            "the ray-traced channel (our check).",
            f"{pairs_count} pairs: DCZ share blind {pct(blind['dcz_share'])}, aware on the "
            f"ray-traced map {pct(own['dcz_share'])} (95 % CI "
            f"{pct(own['dcz_share_ci'][0])} .. {pct(own['dcz_share_ci'][1])}); mean SNR "
            f"{blind['mean_snr_db']:.1f} -> {own['mean_snr_db']:.1f} dB",
            "holds" if own["dcz_share"] < blind["dcz_share"] else "refuted",
        ),
        Finding(
            "Planning on a 2-D model of the room costs DCZ share on the ray-traced channel, "
            "against planning on the ray-traced map itself (our check; paired over the pairs).",
            "; ".join(
                f"{key}: DCZ {pct(scores[key]['dcz_share'])} ("
                f"{100 * d['difference']:+.1f} points, 95 % CI {100 * d['ci'][0]:+.1f} .. "
                f"{100 * d['ci'][1]:+.1f})"
                for key, d in against_traced.items()
            )
            + "; their planning maps are a median "
            + ", ".join(f"{d:+.1f} dB" for d in differences.values())
            + " off the traced one",
            _verdict(against_traced),
        ),
        Finding(
            "The radio map's cell means are unbiased for the exact ZF power ||h||^2 (our check).",
            f"path-solver ||h||^2 at {CHECK_POINTS} points averages "
            f"{check['zf_power_bias_db']:+.2f} dB from the cell means",
            "holds" if abs(check["zf_power_bias_db"]) < 1.5 else "refuted",
        ),
    ]
    return StudyResult(
        NAME,
        "Ray-traced channels: planning on Sionna RT vs the 2-D models",
        findings,
        figures,
        notes,
    )


def _verdict(differences: dict) -> str:
    """holds: every 2-D planning map is worse beyond its interval; refuted: one is better."""
    if all(d["ci"][0] > 0 for d in differences.values()):
        return "holds"
    if any(d["ci"][1] < 0 for d in differences.values()):
        return "refuted"
    return "differs"


def _maps_figure(ctx, maps) -> object:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12.5, 4.4), layout="constrained")
    free = ~ctx.workspace.blocked
    shown = {m: maps[m].planning_snr_db("reference") for m in PLANNING_MODELS}
    low = min(np.percentile(v[free], 1) for v in shown.values())
    high = max(np.percentile(v[free], 99.5) for v in shown.values())
    width, height = ctx.workspace.size_m
    for ax, (model, snr) in zip(axes, shown.items(), strict=True):
        image = ax.imshow(
            np.where(free, snr, np.nan),
            origin="lower",
            extent=(0, width, 0, height),
            cmap="viridis",
            vmin=low,
            vmax=high,
            interpolation="nearest",
        )
        ax.contour(
            ctx.workspace.x_m,
            ctx.workspace.y_m,
            np.where(free, snr, np.nan),
            levels=[ctx.cfg.planner.dcz_threshold_db],
            colors="white",
            linewidths=1.2,
            linestyles="--",
        )
        draw_obstacles(ax, ctx.cfg)
        ax.plot(*ctx.cfg.base_station.position_m, "r^", markersize=9, label="BS")
        ax.set_title(LABELS[model])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_xlim(0, width)
        ax.set_ylim(0, height)
    axes[0].legend(loc="upper right", fontsize=8)
    fig.colorbar(
        image,
        ax=axes,
        shrink=0.85,
        label="SNR, reference antenna [dB] (dashed: DCZ boundary, 0 dB)",
    )
    fig.suptitle("What each planner plans on: the same room, three channel maps")
    return save_figure(fig, out(NAME) / "maps")[1]


def _scores_figure(scores, pairs: int) -> object:
    plt = pyplot()
    fig, (ax_dcz, ax_snr) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    names = list(scores)
    colors = [COLORS.get(name.split(" on ")[0], "#555555") for name in names]
    hatches = [
        "" if " on " not in n or n.endswith("sionna_rt") else "//" if "log" in n else ".."
        for n in names
    ]
    y = np.arange(len(names))
    for ax, key, scale, unit in (
        (ax_dcz, "dcz_share", 100, "DCZ share of path samples [%]"),
        (ax_snr, "mean_snr_db", 1, "mean SNR along the paths [dB]"),
    ):
        values = np.array([scores[n][key] for n in names]) * scale
        ci = np.array([scores[n][f"{key}_ci"] for n in names]) * scale
        bars = ax.barh(y, values, color=colors, alpha=0.85, xerr=np.abs(ci.T - values), capsize=3)
        for bar, hatch in zip(bars, hatches, strict=True):
            bar.set_hatch(hatch)
        ax.set_yticks(y, names)
        ax.invert_yaxis()
        ax.set_xlabel(unit)
        ax.grid(axis="x", alpha=0.3)
    ax_snr.set_yticklabels([])
    fig.suptitle(
        f"Every path scored on the ray-traced channel, {pairs} random pairs\n"
        "'on X': the map the aware planner planned on; bars: 95 % pair-bootstrap interval"
    )
    return save_figure(fig, out(NAME) / "scores")[1]
