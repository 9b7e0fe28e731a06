"""What every study of `make paper` shares: its result types and small helpers.

A study is a folder ``experiments/<name>/`` with a scenario (``config.yaml``), a README
(question, command, measured answer) and ``study.py``, which declares ``RANK`` (its place in
the report) and ``run(opts) -> StudyResult``: what it runs, and each claim it tests with the
measured number and a verdict. ``experiments/paper.py`` runs them and writes the report.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpfcan.scenario.config import ScenarioConfig, load_config, parse_config
from hpfcan.study.montecarlo import run_montecarlo
from hpfcan.study.report import run_plot
from hpfcan.study.resources import usable_cores
from hpfcan.study.solve import run_solve
from hpfcan.study.tasks import draw_pair

HERE = Path(__file__).resolve().parent

#: DCZ shares of the instantaneous SNR stated in the paper (sec. VI, discussion of Fig. 5:
#: "nearly 30 %" blind, "nearly 12 %" aware, "9 %" aware with ZF beamforming). They describe
#: the paper's own room and channel, so only the paper's studies compare with them; `hpfcan
#: plot` of a user's run never does.
PAPER_DCZ_SHARE = {"blind": 0.30, "aware": 0.12, "aware_zf": 0.09}


@dataclass
class Finding:
    """One claim of the paper and what this reproduction measured."""

    claim: str
    measured: str
    verdict: str  # "reproduced" | "differs" | "refuted" | "holds" (a check of our own)


@dataclass
class StudyResult:
    """What a study reports."""

    name: str
    title: str
    findings: list[Finding]
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class Options:
    """Run-wide settings."""

    quick: bool


def config(name: str, **updates) -> ScenarioConfig:
    """The study's scenario with some fields of some sections replaced (validated again)."""
    data = load_config(HERE / name / "config.yaml").to_dict()
    for section, values in updates.items():
        data[section] = {**data[section], **values}
    return parse_config(data, source=f"experiments/{name}/config.yaml")


def out(name: str, sub: str = "") -> Path:
    return HERE / name / "out" / sub if sub else HERE / name / "out"


def solve(name: str, cfg: ScenarioConfig | None = None, sub: str = "solve"):
    return run_solve(cfg or config(name), out(name, sub), overwrite=True)


def montecarlo(cfg: ScenarioConfig, out_dir: Path):
    """`hpfcan montecarlo` of `cfg` into a fresh `out_dir`, then `hpfcan plot` of it.

    ``montecarlo.workers: auto`` becomes one worker per usable core: `auto` backs off on a
    busy machine (one worker per *idle* core), which suits a user's shared desktop but made
    a study beside other work run on one core; the results do not depend on the count.
    """
    if cfg.montecarlo.workers == "auto":
        mc = cfg.montecarlo.model_copy(update={"workers": usable_cores()})
        cfg = cfg.model_copy(update={"montecarlo": mc})
    if out_dir.exists():
        shutil.rmtree(out_dir)
    outcome = run_montecarlo(cfg, out_dir, progress=False)
    # the next study maps another grid: fresh workers (loky would restart them anyway, with a
    # warning, when their cached maps outgrow its memory-leak threshold)
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor().shutdown(wait=True)
    return outcome, run_plot(out_dir)


def pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def verdict(ok: bool, fail: str = "differs") -> str:
    return "reproduced" if ok else fail


def random_pairs(ctx, count: int, seed_offset: int = 0):
    """The Monte-Carlo engine's pair draws (same sampler, same seeds) for in-process studies."""
    free_cells = np.flatnonzero((ctx.workspace.region == ctx.region_label).ravel())
    nx = ctx.workspace.shape[1]
    mc = ctx.cfg.montecarlo
    return [
        draw_pair(
            free_cells,
            nx,
            ctx.workspace.resolution_m,
            ctx.cfg.seed,
            seed_offset + i,
            mc.min_separation_m,
        )
        for i in range(count)
    ]
