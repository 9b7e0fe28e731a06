"""Fig. 5: the distribution of the instantaneous SNR over 4000 random start/goal pairs.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import shutil

import pandas as pd
from studylib import (
    HERE,
    PAPER_DCZ_SHARE,
    Finding,
    Options,
    StudyResult,
    config,
    montecarlo,
    out,
    pct,
    verdict,
)

from hpfcan.scenario.config import load_config, parse_config

RANK = 30


def run(opts: Options) -> StudyResult:
    name = "fig5-montecarlo"
    cfg = config(name)
    if opts.quick:
        cfg = config(name, montecarlo={"trajectories": 400})
    outcome, plot = montecarlo(cfg, out(name, "montecarlo"))
    stats = plot.stats.set_index("method")
    findings = []
    for method, paper in PAPER_DCZ_SHARE.items():
        row = stats.loc[method]
        inside = row["dcz_low"] <= paper <= row["dcz_high"]
        close = abs(row["dcz_share"] - paper) <= 0.05
        findings.append(
            Finding(
                f"About {paper:.0%} of the instantaneous SNR samples of `{method}` lie in a DCZ.",
                f"{pct(row['dcz_share'])} (95 % CI {pct(row['dcz_low'])} .. "
                f"{pct(row['dcz_high'])}), {cfg.montecarlo.trajectories} pairs",
                "reproduced" if inside or close else "differs",
            )
        )
    order_ok = (
        stats.loc["blind", "dcz_share"]
        > stats.loc["aware", "dcz_share"]
        > stats.loc["aware_zf", "dcz_share"]
    )
    findings.append(
        Finding(
            "Ordering of the DCZ shares: blind > aware > aware+ZF.",
            " > ".join(f"{m} {pct(stats.loc[m, 'dcz_share'])}" for m in PAPER_DCZ_SHARE),
            verdict(order_ok, "refuted"),
        )
    )
    samples = pd.read_parquet(
        out(name, "montecarlo") / "samples.parquet", columns=["method", "snr_db"]
    )
    quantile = {
        m: samples.loc[samples["method"] == m, "snr_db"].quantile([0.1, 0.5, 0.9])
        for m in ("blind", "aware", "aware_zf")
    }
    gain = quantile["aware"] - quantile["blind"]
    findings.append(
        Finding(
            "Awareness helps most at low SNR; at high SNR blind and aware converge.",
            f"aware - blind: {gain[0.1]:+.1f} dB at the 10th percentile, {gain[0.5]:+.1f} dB at "
            f"the median, {gain[0.9]:+.1f} dB at the 90th",
            verdict(gain[0.1] > gain[0.5] > gain[0.9]),
        )
    )
    zf_gain = quantile["aware_zf"] - quantile["aware"]
    findings.append(
        Finding(
            "ZF beamforming adds SNR over the whole range.",
            f"aware+ZF - aware: {zf_gain[0.1]:+.1f} / {zf_gain[0.5]:+.1f} / {zf_gain[0.9]:+.1f} dB "
            "at the 10th / 50th / 90th percentile (the deterministic map gives exactly "
            "10 log10 4 = 6.0 dB)",
            verdict(bool((zf_gain > 0).all())),
        )
    )
    notes = [
        f"Monte-Carlo wall time {outcome.manifest['timings_s']['total_s']:.1f} s.",
        "Table:\n\n```\n" + plot.table + "\n```",
    ]
    # the paper's channel: WINNER II A1 with small-scale fading (configs/paper-winner.yaml)
    winner = load_config(HERE.parent / "configs" / "paper-winner.yaml")
    pairs = 200 if opts.quick else 1000
    winner = parse_config(
        {
            **winner.to_dict(),
            "montecarlo": {**winner.to_dict()["montecarlo"], "trajectories": pairs},
        },
        source="paper-winner",
    )
    _, winner_plot = montecarlo(winner, out(name, "montecarlo-winner"))
    wstats = winner_plot.stats.set_index("method")
    findings.append(
        Finding(
            "The same DCZ shares with the paper's WINNER II channel (small-scale fading).",
            ", ".join(
                f"{m} {pct(wstats.loc[m, 'dcz_share'])} (paper {PAPER_DCZ_SHARE[m]:.0%})"
                for m in PAPER_DCZ_SHARE
            )
            + f"; {pairs} pairs on configs/paper-winner.yaml",
            "reproduced"
            if all(abs(wstats.loc[m, "dcz_share"] - p) <= 0.05 for m, p in PAPER_DCZ_SHARE.items())
            else "differs",
        )
    )
    notes.append("WINNER II A1 table:\n\n```\n" + winner_plot.table + "\n```")
    figures = [plot.figures[1], winner_plot.figures[1]]
    for figure, label in zip(figures, ("log-distance", "winner"), strict=True):
        renamed = figure.with_name(f"snr_distribution-{label}.png")
        shutil.copyfile(figure, renamed)
        figures[figures.index(figure)] = renamed
    return StudyResult(
        name, "Fig. 5: SNR distribution over random start/goal pairs", findings, figures, notes
    )

