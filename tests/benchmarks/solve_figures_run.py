"""One `hpfcan solve` in a fresh process, its time split into compute and figures (a driver).

``python -m tests.benchmarks.solve_figures_run CONFIG {current,baseline} FORMATS OUT`` runs
:func:`hpfcan.study.solve.run_solve` without figures (the compute: context, pair, tables), then
draws the five solve figures into OUT with the current :mod:`hpfcan.output.figures` or the
frozen :mod:`tests.benchmarks.constrained_figures_baseline`, and prints one JSON line: CPU
(``time.process_time``) and wall times of both parts and of the whole process. A fresh process
per run, so that the figures carry what a real solve pays for them: importing matplotlib and
its first-use set-up (fonts, colour maps).
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path


def _whole_process_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main(config: str, variant: str, formats: str, out: str) -> dict:
    from hpfcan.output.tables import candidates_frame
    from hpfcan.scenario.config import load_config
    from hpfcan.study.solve import run_solve

    cfg = load_config(config)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    outcome = run_solve(cfg, Path(out) / "solve", overwrite=True, figures=())
    cpu1, wall1 = time.process_time(), time.perf_counter()
    ctx, pair = outcome.context, outcome.pair
    candidates = candidates_frame(ctx, pair)
    cpu2, wall2 = time.process_time(), time.perf_counter()
    if variant == "current":
        from hpfcan.output import figures
    else:
        from tests.benchmarks import constrained_figures_baseline as figures
    folder = Path(out) / "figures"
    kinds = tuple(formats.split(","))
    title = f"{cfg.name}: rho on the start circle S and the Upsilon of the paths from it"
    drawn = {  # as hpfcan.study.solve._write_figures draws them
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
    cpu3, wall3 = time.process_time(), time.perf_counter()
    return {
        "compute_cpu_s": cpu1 - cpu0,
        "compute_wall_s": wall1 - wall0,
        "figures_cpu_s": cpu3 - cpu2,
        "figures_wall_s": wall3 - wall2,
        "process_cpu_s": _whole_process_cpu_s(),
    }


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:5])))
