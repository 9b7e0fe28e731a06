"""Why this tool's Fig. 5 DCZ shares differ from the paper's: the gap taken apart with numbers.

The paper reports about 30 / 12 / 9 % of the instantaneous SNR samples of blind / aware /
aware+ZF paths in a dead zone. This study measures, on the Fig. 5 room, what each modelling
choice contributes: the room's dead-zone area, the wall rule (A1's, the default, against one
wall counted twice), the threshold eps_D (Def. 2 has eps_D -> 0 in linear SNR, i.e. no
threshold in dB is given), the sampling rule along a path (equal arc length, as here, against
equal time along p' = -grad phi, the flow the paper integrates) and the link budget (the noise
floor). It calibrates eps_D and the noise floor so that blind = 30 %, reports aware and
aware+ZF there, draws the three shares against eps_D and the noise floor, and repeats the
decomposition in a second, different room (configs/office-rooms.yaml).

eps_D only classifies samples (the planners never read it), so its sweep reclassifies the
samples of one Monte-Carlo run; the noise floor moves the SNR under the conductivity floor of
the aware planner, so each noise level is a Monte-Carlo run of its own.
"""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
from studylib import (
    HERE,
    PAPER_DCZ_SHARE,
    Finding,
    Options,
    StudyResult,
    config,
    out,
    pct,
    random_pairs,
)

from hpfcan.output.figures import pyplot, save_figure
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.planning.trajectory import gradient_at
from hpfcan.scenario.config import ScenarioConfig, load_config, parse_config
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import bootstrap_share_interval

RANK = 35
NAME = "fig5-gap"
METHODS = ("blind", "aware", "aware_zf")
COLORS = {"blind": "#1f77b4", "aware": "#d62728", "aware_zf": "#2ca02c"}
#: Thresholds of the eps_D sweep [dB] and noise floors of the link-budget sweep [dBm].
EPS_SWEEP_DB = np.arange(-20.0, 10.01, 0.5)
NOISE_SWEEP_DBM = np.arange(-78.0, -61.9, 2.0)
#: The paper's blind share that both calibrations aim at.
TARGET_BLIND = PAPER_DCZ_SHARE["blind"]


def _with(cfg: ScenarioConfig, **sections) -> ScenarioConfig:
    data = cfg.to_dict()
    for section, values in sections.items():
        data[section] = {**data[section], **values}
    return parse_config(data, source=f"{NAME} ({', '.join(sections)})")


def _samples(cfg: ScenarioConfig, sub: str) -> pd.DataFrame:
    """Run the Monte-Carlo study of `cfg`; its SNR samples (method, snr_db)."""
    target = out(NAME, sub)
    if target.exists():
        shutil.rmtree(target)
    run_montecarlo(cfg, target, progress=False)
    return pd.read_parquet(target / "samples.parquet", columns=["method", "snr_db"])


def _shares(samples: pd.DataFrame, eps_db: float) -> dict[str, float]:
    return {
        m: float(np.mean(samples.loc[samples["method"] == m, "snr_db"].to_numpy() <= eps_db))
        for m in METHODS
    }


def _sweep(samples: pd.DataFrame) -> dict[str, np.ndarray]:
    """Shares of each method against EPS_SWEEP_DB (one sort per method)."""
    curves = {}
    for m in METHODS:
        snr = np.sort(samples.loc[samples["method"] == m, "snr_db"].to_numpy())
        curves[m] = np.searchsorted(snr, EPS_SWEEP_DB, side="right") / snr.size
    return curves


def _calibrated_eps(samples: pd.DataFrame) -> float:
    """eps_D [dB] at which the blind share is TARGET_BLIND (the blind SNR's quantile)."""
    blind = samples.loc[samples["method"] == "blind", "snr_db"].to_numpy()
    return float(np.quantile(blind, TARGET_BLIND))


def _room_dcz_area(cfg: ScenarioConfig) -> float:
    ctx = build_context(cfg)
    region = ctx.workspace.region == ctx.region_label
    return float(np.mean(ctx.channel.snr_db[region] <= cfg.planner.dcz_threshold_db))


def _time_weighted(cfg: ScenarioConfig, pairs: int) -> dict[str, dict[str, float]]:
    """Per method over the first `pairs` pairs: the arc-length share, the equal-time share
    with its 95 % bootstrap interval over pairs, and the share of all the time that the 3
    slowest pairs hold.

    Along p' = -grad phi the speed is |grad phi|, so a sample spaced ds in arc length lasts
    ds / |grad phi|: equal-time sampling weighs each arc-length sample by 1 / |grad phi|,
    which a path passing near a stagnation point makes heavy-tailed.
    """
    ctx = build_context(cfg)
    threshold = cfg.planner.dcz_threshold_db
    # per pair (rows) and method (columns): DCZ and total samples, by arc length and by time
    arc_hits, arc_totals, time_hits, time_totals = np.zeros((4, pairs, len(METHODS)))
    for i, (start, goal) in enumerate(random_pairs(ctx, pairs)):
        pair = solve_pair(ctx, start, goal)
        for j, m in enumerate(METHODS):
            result = pair.methods[m]
            if result.status != "reached":
                continue
            grad = gradient_at(pair.planners[result.planner].field, result.xy_m)
            weight = 1.0 / np.maximum(np.hypot(grad[:, 0], grad[:, 1]), 1e-300)
            dead = result.snr_db <= threshold
            arc_hits[i, j], arc_totals[i, j] = float(np.sum(dead)), float(dead.size)
            time_hits[i, j], time_totals[i, j] = float(np.sum(weight * dead)), float(np.sum(weight))
    interval = bootstrap_share_interval(time_hits, time_totals, np.random.default_rng(cfg.seed))
    slowest = np.sort(time_totals, axis=0)[-3:].sum(axis=0) / time_totals.sum(axis=0)
    return {
        m: {
            "arc": arc_hits[:, j].sum() / arc_totals[:, j].sum(),
            "time": time_hits[:, j].sum() / time_totals[:, j].sum(),
            "time_low": interval[j, 0],
            "time_high": interval[j, 1],
            "slowest_3": slowest[j],
        }
        for j, m in enumerate(METHODS)
    }


def _line(shares: dict[str, float]) -> str:
    return " / ".join(pct(shares[m]) for m in METHODS)


def _figure(eps_curves, noise_curves, office_curves, calibrated):
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), layout="constrained", sharey=True)
    panels = (
        (axes[0], eps_curves, EPS_SWEEP_DB, "DCZ threshold eps_D [dB]", "Fig. 5 room"),
        (axes[1], noise_curves, NOISE_SWEEP_DBM, "noise floor [dBm] (eps_D = 0 dB)", "Fig. 5 room"),
        (axes[2], office_curves, EPS_SWEEP_DB, "DCZ threshold eps_D [dB]", "office room"),
    )
    for ax, curves, x, xlabel, room in panels:
        for rule, style in (("a1", "-"), ("every_wall", "--")):
            if rule not in curves:
                continue
            for m in METHODS:
                ax.plot(
                    x,
                    100 * curves[rule][m],
                    style,
                    color=COLORS[m],
                    linewidth=1.8,
                    label=f"{m}, wall rule {rule}",
                )
        for m in METHODS:
            ax.axhline(100 * PAPER_DCZ_SHARE[m], color=COLORS[m], linestyle=":", linewidth=1.2)
        ax.set_xlabel(xlabel)
        ax.set_title(room)
        ax.grid(alpha=0.3)
    axes[0].axvline(calibrated["eps"], color="0.3", linewidth=1.0)
    axes[0].annotate(
        f"blind = 30 % at eps_D = {calibrated['eps']:+.1f} dB",
        (calibrated["eps"], 2),
        xytext=(4, 0),
        textcoords="offset points",
        fontsize=9,
    )
    axes[1].axvline(calibrated["noise"], color="0.3", linewidth=1.0)
    axes[1].annotate(
        f"blind = 30 % at {calibrated['noise']:.1f} dBm",
        (calibrated["noise"], 2),
        xytext=(4, 0),
        textcoords="offset points",
        fontsize=9,
    )
    axes[0].set_ylabel("share of SNR samples in a DCZ [%]")
    axes[0].plot([], [], ":", color="0.3", label="paper: 30 / 12 / 9 %")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, frameon=False)
    return fig


def run(opts: Options) -> StudyResult:
    cfg = config(NAME)
    pairs = 300 if opts.quick else cfg.montecarlo.trajectories
    sweep_pairs = 150 if opts.quick else 500
    cfg = _with(cfg, montecarlo={"trajectories": pairs})
    every = _with(cfg, channel={"wall_rule": "every_wall"})
    findings = []

    area = {"a1": _room_dcz_area(cfg), "every_wall": _room_dcz_area(every)}
    samples = {"a1": _samples(cfg, "a1"), "every_wall": _samples(every, "every_wall")}
    at_zero = {rule: _shares(s, 0.0) for rule, s in samples.items()}
    findings.append(
        Finding(
            "The room's dead-zone area (share of free cells with SNR <= 0 dB) sets the level of "
            "the blind share; the wall rule decides it.",
            f"DCZ area {pct(area['a1'])} with A1's rule (the NLOS fit holds the first wall), "
            f"{pct(area['every_wall'])} when every wall is charged on top; blind / aware / "
            f"aware+ZF {_line(at_zero['a1'])} against {_line(at_zero['every_wall'])}, "
            f"{pairs} pairs (paper: 30 / 12 / 9 %)",
            "holds" if at_zero["a1"]["blind"] < at_zero["every_wall"]["blind"] else "differs",
        )
    )

    eps = _calibrated_eps(samples["a1"])
    at_eps = _shares(samples["a1"], eps)
    close = all(abs(at_eps[m] - PAPER_DCZ_SHARE[m]) <= 0.05 for m in METHODS)
    findings.append(
        Finding(
            "With eps_D calibrated so that blind = 30 %, aware and aware+ZF come near the "
            "paper's 12 % and 9 %.",
            f"eps_D = {eps:+.2f} dB: blind / aware / aware+ZF {_line(at_eps)}",
            "reproduced" if close else "differs",
        )
    )
    eps_every = _calibrated_eps(samples["every_wall"])
    at_eps_every = _shares(samples["every_wall"], eps_every)
    findings.append(
        Finding(
            "The same calibration when every wall is charged (the first one twice).",
            f"eps_D = {eps_every:+.2f} dB: blind / aware / aware+ZF {_line(at_eps_every)}",
            "reproduced"
            if all(abs(at_eps_every[m] - PAPER_DCZ_SHARE[m]) <= 0.05 for m in METHODS)
            else "differs",
        )
    )

    noise_curves = {m: [] for m in METHODS}
    for noise in NOISE_SWEEP_DBM:
        level = _with(
            cfg, radio={"noise_power_dbm": float(noise)}, montecarlo={"trajectories": sweep_pairs}
        )
        shares = _shares(_samples(level, f"noise{noise:+.0f}"), 0.0)
        for m in METHODS:
            noise_curves[m].append(shares[m])
    noise_curves = {m: np.asarray(v) for m, v in noise_curves.items()}
    noise = float(np.interp(TARGET_BLIND, noise_curves["blind"], NOISE_SWEEP_DBM))
    at_noise = _shares(
        _samples(_with(cfg, radio={"noise_power_dbm": noise}), "noise-calibrated"), 0.0
    )
    findings.append(
        Finding(
            "Link budget: with the noise floor calibrated so that blind = 30 % (eps_D = 0 dB), "
            "aware and aware+ZF come near the paper's 12 % and 9 %.",
            f"noise floor {noise:.1f} dBm (this tool's default -70 dBm): blind / aware / "
            f"aware+ZF {_line(at_noise)}, {pairs} pairs; the sweep uses {sweep_pairs} pairs a "
            "level",
            "reproduced"
            if all(abs(at_noise[m] - PAPER_DCZ_SHARE[m]) <= 0.05 for m in METHODS)
            else "differs",
        )
    )

    timed = _time_weighted(cfg, 100 if opts.quick else 300)
    findings.append(
        Finding(
            "Sampling rule: equal time along p' = -grad phi instead of equal arc length.",
            "arc length / equal time (95 % bootstrap interval over pairs): "
            + ", ".join(
                f"{m} {pct(t['arc'])} / {pct(t['time'])} [{pct(t['time_low'])}, "
                f"{pct(t['time_high'])}]"
                for m, t in timed.items()
            )
            + f" ({100 if opts.quick else 300} pairs, eps_D = 0 dB); the 3 slowest pairs hold "
            + ", ".join(f"{m} {pct(t['slowest_3'])}" for m, t in timed.items())
            + " of the time",
            "holds",
        )
    )

    office = load_config(HERE.parent / "configs" / "office-rooms.yaml")
    office = _with(office, montecarlo={"trajectories": sweep_pairs})
    office_every = _with(office, channel={"wall_rule": "every_wall"})
    office_samples = {
        "a1": _samples(office, "office-a1"),
        "every_wall": _samples(office_every, "office-every_wall"),
    }
    office_zero = {rule: _shares(s, 0.0) for rule, s in office_samples.items()}
    office_eps = _calibrated_eps(office_samples["a1"])
    office_at_eps = _shares(office_samples["a1"], office_eps)
    findings.append(
        Finding(
            "A second room (an office floor, configs/office-rooms.yaml): the same decomposition.",
            f"DCZ area {pct(_room_dcz_area(office))} (A1) / {pct(_room_dcz_area(office_every))} "
            f"(every wall); at eps_D = 0 dB blind / aware / aware+ZF {_line(office_zero['a1'])} "
            f"(A1) and {_line(office_zero['every_wall'])} (every wall); blind = 30 % at eps_D = "
            f"{office_eps:+.2f} dB, where aware / aware+ZF are {pct(office_at_eps['aware'])} / "
            f"{pct(office_at_eps['aware_zf'])}; {sweep_pairs} pairs",
            "holds",
        )
    )

    fig = _figure(
        {rule: _sweep(s) for rule, s in samples.items()},
        {"a1": noise_curves},
        {rule: _sweep(s) for rule, s in office_samples.items()},
        {"eps": eps, "noise": noise},
    )
    figures = save_figure(fig, out(NAME, "figures") / "dcz_sensitivity")
    notes = [
        "Reading the decomposition. The blind share follows the room's dead-zone area; charging "
        "every wall on top of the NLOS fit doubles both. eps_D and the noise floor move every "
        "share along one curve each: calibrating either one so that blind = 30 % fixes aware "
        "and aware+ZF, and the gap left between them and the paper's 12 / 9 % is what the "
        "planner and the ZF gain give on this map, not a choice of threshold. With a "
        "deterministic map ZF adds exactly 10 log10 4 = 6.0 dB everywhere, so aware+ZF sits on "
        "the aware curve shifted by 6 dB.",
    ]
    return StudyResult(
        NAME, "Fig. 5 gap: where the DCZ shares come from", findings, [figures[1]], notes
    )
