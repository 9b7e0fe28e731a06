"""How far is the HPF aware path from the Upsilon optimum?.

What the study runs and the claims it tests; its question is in README.md.
"""

from __future__ import annotations

import shutil

import pandas as pd
from studylib import (
    Finding,
    Options,
    StudyResult,
    config,
    montecarlo,
    out,
    pct,
)

RANK = 80


def run(opts: Options) -> StudyResult:
    name = "geodesic-baseline"
    pairs = 100 if opts.quick else 1000
    cfg = config(name, montecarlo={"trajectories": pairs, "extra_methods": ["geodesic"]})
    _, plot = montecarlo(cfg, out(name, "montecarlo"))
    table = pd.read_parquet(out(name, "montecarlo") / "trajectories.parquet")
    wide = table.pivot(
        index="trajectory_id",
        columns="method",
        values=["upsilon", "length_m", "dcz_fraction", "status"],
    )
    ok = (wide["status"]["aware"] == "reached") & (wide["status"]["geodesic"] == "reached")
    wide = wide[ok]
    ratio = wide["upsilon"]["aware"].astype(float) / wide["upsilon"]["geodesic"].astype(float)
    blind = wide["upsilon"]["blind"].astype(float) / wide["upsilon"]["geodesic"].astype(float)
    length = wide["length_m"]["aware"].astype(float) / wide["length_m"]["geodesic"].astype(float)
    stats = plot.stats.set_index("method")
    findings = [
        Finding(
            "Proposition 2: the HPF aware path minimises Upsilon over all trajectories.",
            f"{len(wide)} pairs (Monte-Carlo with method geodesic): aware Upsilon / optimal "
            f"Upsilon median {ratio.median():.2f}, 90th pct {ratio.quantile(0.9):.2f}, below "
            f"1.01 for {pct(float((ratio < 1.01).mean()))} of pairs; blind / optimal median "
            f"{blind.median():.2f}",
            "refuted" if ratio.median() > 1.02 else "reproduced",
        ),
        Finding(
            "(our check) What the optimum costs and buys: length and dead zones.",
            f"aware length / geodesic length median {length.median():.2f}; DCZ share aware "
            f"{pct(stats.loc['aware', 'dcz_share'])}, geodesic "
            f"{pct(stats.loc['geodesic', 'dcz_share'])}, blind "
            f"{pct(stats.loc['blind', 'dcz_share'])}",
            "holds",
        ),
    ]
    figure = plot.figures[1].with_name("snr_distribution-with-geodesic.png")
    shutil.copyfile(plot.figures[1], figure)
    return StudyResult(
        name, "How far is the HPF aware path from the Upsilon optimum?", findings, [figure]
    )

