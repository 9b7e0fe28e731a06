"""One `hpfcan solve` in a fresh process, its time split into compute and figures (a driver).

``python -m tests.benchmarks.solve_figures_run CONFIG {baseline,serial,current} FORMATS OUT``
runs :func:`hpfcan.study.solve.run_solve` without figures (the compute: context, pair,
tables), then draws the solve figures into OUT and prints one JSON line: CPU and wall times
of both parts and the CPU of the whole process.

- ``baseline``: the frozen constrained-layout figures
  (:mod:`tests.benchmarks.constrained_figures_baseline`), drawn in turn;
- ``serial``: today's figures drawn in turn (one worker);
- ``current``: today's figures as `hpfcan solve` draws them
  (:func:`hpfcan.study.solve._write_figures`: forked children on the usable cores).

A fresh process per run, so that the figures carry what a real solve pays for them:
importing matplotlib and its first-use set-up (fonts, colour maps). CPU times count this
process (``time.process_time``) and the children it forked and reaped (``RUSAGE_CHILDREN``);
``figures_self_cpu_s`` and ``process_self_cpu_s`` count this process alone: on idle cores, the
critical path (the children draw meanwhile, each on a core of its own).
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def _tree_cpu_s() -> float:
    """CPU of this process and of its reaped children [s]."""
    return _cpu_s(resource.RUSAGE_SELF) + _cpu_s(resource.RUSAGE_CHILDREN)


def _baseline_figures(ctx, pair, candidates, folder: Path, kinds: tuple[str, ...]) -> None:
    """The five solve figures of the constrained-layout baseline, in turn."""
    from tests.benchmarks import constrained_figures_baseline as figures

    title = f"{ctx.cfg.name}: rho on the start circle S and the Upsilon of the paths from it"
    drawn = {
        "solve": lambda: figures.solve_figure(ctx, pair),
        "start_circle": lambda: figures.start_circle_figure(candidates, title),
        "channel": lambda: figures.channel_figure(ctx),
        "robot": lambda: figures.robot_figure(ctx, pair),
        "geodesic": lambda: figures.geodesic_figure(ctx, pair),
    }
    if "geodesic" not in pair.extras:
        del drawn["geodesic"]
    for name, draw in drawn.items():
        figures.save_figure(draw(), folder / name, kinds)


def main(config: str, variant: str, formats: str, out: str) -> dict:
    from hpfcan.output.tables import candidates_frame
    from hpfcan.scenario.config import load_config
    from hpfcan.study.solve import _write_figures, run_solve

    cfg = load_config(config)
    cpu0, wall0 = _tree_cpu_s(), time.perf_counter()
    outcome = run_solve(cfg, Path(out) / "solve", overwrite=True, figures=())
    cpu1, wall1 = _tree_cpu_s(), time.perf_counter()
    ctx, pair = outcome.context, outcome.pair
    candidates = candidates_frame(ctx, pair)
    cpu2, wall2, self2 = _tree_cpu_s(), time.perf_counter(), time.process_time()
    folder = Path(out) / "figures"
    kinds = tuple(formats.split(","))
    if variant == "baseline":
        _baseline_figures(ctx, pair, candidates, folder, kinds)
    else:
        _write_figures(
            ctx, pair, candidates, folder, kinds, workers=1 if variant == "serial" else None
        )
    cpu3, wall3, self3 = _tree_cpu_s(), time.perf_counter(), time.process_time()
    return {
        "compute_cpu_s": cpu1 - cpu0,
        "compute_wall_s": wall1 - wall0,
        "figures_cpu_s": cpu3 - cpu2,
        "figures_wall_s": wall3 - wall2,
        "process_cpu_s": _tree_cpu_s(),
        "figures_self_cpu_s": self3 - self2,
        "process_self_cpu_s": _cpu_s(resource.RUSAGE_SELF),
    }


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:5])))
