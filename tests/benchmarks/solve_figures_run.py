"""One `hpfcan solve` in a fresh process, its time split into compute and figures (a driver).

``python -m tests.benchmarks.solve_figures_run CONFIG {baseline,serial,current} FORMATS OUT``
runs :func:`hpfcan.study.solve.run_solve` and draws the solve figures into ``OUT/figures``,
then prints one JSON line: CPU and wall times of the compute (context, pair, tables) and of
the figures, and the CPU of the whole process.

- ``baseline``: the frozen constrained-layout figures
  (:mod:`tests.benchmarks.constrained_figures_baseline`), drawn in turn after a solve without
  figures;
- ``serial``: today's figures drawn in turn (one worker) after a solve without figures;
- ``current``: the solve as `hpfcan solve` runs it, figures included: a zygote forked at its
  start imports matplotlib while this process computes, then draws the figures with a child
  per further usable core (:func:`hpfcan.study.solve._write_figures`). The figures' part is
  the call of ``_write_figures`` (from the end of the compute to the last figure written:
  the time the figures are on the critical path); its CPU counts the zygote and its children
  whole (they are reaped in it), so the import of matplotlib done during the compute counts
  as the figures' CPU, not the compute's. Should the zygote slow the compute down (a core
  short), ``compute_wall_s`` shows it.

A fresh process per run, so that the figures carry what a real solve pays for them:
importing matplotlib and its first-use set-up (fonts, colour maps). CPU times count this
process (``time.process_time``) and the children it forked and reaped (``RUSAGE_CHILDREN``);
``figures_self_cpu_s`` and ``process_self_cpu_s`` count this process alone.
``figures_path_cpu_s`` is the figures' critical path in CPU seconds, what their wall time is
on idle cores: this process's CPU in the figure stage, plus (``current``) the part of the
zygote's preparation not covered by this process's compute since the zygote started, plus
the CPU of the jobs of the process that spent the most on its jobs (the zygote or one of its
children; a few milliseconds of unpickling and forking in the zygote are left out).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import resource
import sys
import time
from collections import defaultdict
from pathlib import Path


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def _tree_cpu_s() -> float:
    """CPU of this process and of its reaped children [s]."""
    return _cpu_s(resource.RUSAGE_SELF) + _cpu_s(resource.RUSAGE_CHILDREN)


def _timed(run, log: Path, name: str, *args) -> None:
    """Run `run(*args)` and append this process's pid, the CPU it took and `name` to `log`."""
    cpu0 = time.process_time()
    run(*args)
    with open(log, "a") as out:
        out.write(f"{os.getpid()} {time.process_time() - cpu0} {name}\n")


def _busiest_jobs_cpu_s(log: Path) -> float:
    """The most CPU one process spent on its jobs, from the lines :func:`_timed` wrote."""
    per_process: dict[str, float] = defaultdict(float)
    for line in log.read_text().splitlines():
        pid, cpu = line.split()[:2]
        per_process[pid] += float(cpu)
    return max(per_process.values())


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
    from hpfcan.output import figures
    from hpfcan.output.tables import candidates_frame
    from hpfcan.scenario.config import load_config
    from hpfcan.study import solve

    cfg = load_config(config)
    kinds = tuple(formats.split(","))
    folder = Path(out) / "figures"
    Path(out).mkdir(parents=True, exist_ok=True)  # the logs' folder, before the zygote
    jobs_log, prepare_log = Path(out) / "jobs.log", Path(out) / "prepare.log"
    jobs_log.unlink(missing_ok=True)
    prepare_log.unlink(missing_ok=True)
    marks = {}

    def timed_figures(ctx, pair, candidates, _folder, formats, workers=None, zygote=None):
        """`draw` into OUT/figures (every variant's folder), its start and end marked."""
        marks["start"] = _tree_cpu_s(), time.perf_counter(), time.process_time()
        draw(ctx, pair, candidates, folder, formats, workers=workers, zygote=zygote)
        marks["end"] = _tree_cpu_s(), time.perf_counter(), time.process_time()

    cpu0, wall0, self0 = _tree_cpu_s(), time.perf_counter(), time.process_time()
    if variant == "current":
        draw, make_jobs = solve._write_figures, solve._figure_jobs
        solve._write_figures = timed_figures
        solve._figure_jobs = lambda *args: [
            dataclasses.replace(job, run=functools.partial(_timed, job.run, jobs_log, job.name))
            for job in make_jobs(*args)
        ]
        figures.load_matplotlib = functools.partial(
            _timed, figures.load_matplotlib, prepare_log, "prepare"
        )
        solve.run_solve(cfg, Path(out) / "solve", overwrite=True, figures=kinds)
    else:
        outcome = solve.run_solve(cfg, Path(out) / "solve", overwrite=True, figures=())
        ctx, pair = outcome.context, outcome.pair
        candidates = candidates_frame(ctx, pair)
        if variant == "baseline":
            draw = _baseline_figures
            marks["start"] = _tree_cpu_s(), time.perf_counter(), time.process_time()
            _baseline_figures(ctx, pair, candidates, folder, kinds)
            marks["end"] = _tree_cpu_s(), time.perf_counter(), time.process_time()
        else:
            draw = solve._write_figures
            timed_figures(ctx, pair, candidates, folder, kinds, workers=1)
    cpu3, wall3 = _tree_cpu_s(), time.perf_counter()
    (cpu1, wall1, self1), (cpu2, wall2, self2) = marks["start"], marks["end"]
    figures_cpu, figures_wall = cpu2 - cpu1, wall2 - wall1
    path_cpu = self2 - self1
    if variant == "current":
        prepare_cpu = float(prepare_log.read_text().split()[1])
        path_cpu += max(0.0, prepare_cpu - (self1 - self0)) + _busiest_jobs_cpu_s(jobs_log)
    return {
        "compute_cpu_s": cpu3 - cpu0 - figures_cpu,
        "compute_wall_s": wall3 - wall0 - figures_wall,
        "figures_cpu_s": figures_cpu,
        "figures_wall_s": figures_wall,
        "process_cpu_s": _tree_cpu_s(),
        "figures_self_cpu_s": self2 - self1,
        "process_self_cpu_s": _cpu_s(resource.RUSAGE_SELF),
        "figures_path_cpu_s": path_cpu,
    }


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:5])))
