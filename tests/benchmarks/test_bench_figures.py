"""Share of the `hpfcan solve` figures in a solve's time, per shipped scenario (`make bench`).

The target: the figures under a third of the wall time of the whole solve process. Each run
is a fresh process (:mod:`tests.benchmarks.solve_figures_run`: interpreter start, imports,
compute, figures), so the figures carry the import of matplotlib and its first-use set-up,
as in a real `hpfcan solve`. Three variants run alternately in the same benchmark, on the
same machine load; of each number the least of ``ROUNDS`` runs is kept:

- ``baseline``: the constrained-layout figures of before
  (:mod:`tests.benchmarks.constrained_figures_baseline`), drawn in turn;
- ``serial``: today's figures drawn in turn;
- ``current``: the solve as `hpfcan solve` runs it: a zygote forked at its start imports
  matplotlib while the solve computes, then draws the figures with a child per further
  usable core.

Written to ``bench/out/solve_figures.{json,md}`` (the table also printed) and to each
benchmark's ``extra_info`` in ``bench/out/benchmarks.json``: per variant ``process_wall_s``
(the whole process, measured from outside), ``figures_wall_s`` (from the end of the compute
to the last figure written), ``share_wall`` (their ratio, the target's number),
``compute_cpu_s``, ``figures_cpu_s`` (children included) and ``process_cpu_s`` and
``share_cpu`` (figures over the whole process's CPU), ``figures_self_cpu_s``,
``process_self_cpu_s`` and ``share_self_cpu`` (this process alone, without the forked
children), ``figures_path_cpu_s`` (the figures' critical path in CPU seconds,
:mod:`tests.benchmarks.solve_figures_run`) and ``share_path`` (it over the process's own CPU
with its figure stage replaced by that path: the wall share on idle cores, estimated from
CPU), ``compute_wall_s`` (a zygote that slowed the compute down would show here), with the
load average at the end. The machine running the benchmarks may be shared: wall times
there are inflated by the load; CPU times are the numbers to compare between variants.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "bench" / "out"
SCENARIOS = ("smoke", "paper-cluttered", "office-rooms", "paper-winner")
VARIANTS = ("baseline", "serial", "current")
ROUNDS = 2
RESULTS: list[dict] = []


def _run(config: Path, variant: str, formats: str, out: Path) -> dict:
    wall0 = time.perf_counter()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "tests.benchmarks.solve_figures_run",
            str(config),
            variant,
            formats,
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONHASHSEED": "0"},
    )
    numbers = json.loads(result.stdout.strip().splitlines()[-1])
    numbers["process_wall_s"] = time.perf_counter() - wall0
    return numbers


@pytest.mark.parametrize("formats", ["png", "png,pdf"])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_bench_solve_figures(benchmark, tmp_path, scenario, formats):
    config = ROOT / "configs" / f"{scenario}.yaml"
    runs = {variant: [] for variant in VARIANTS}

    def alternate():
        for k in range(ROUNDS):
            for variant in VARIANTS:
                out = tmp_path / f"{variant}-{k}"
                runs[variant].append(_run(config, variant, formats, out))

    benchmark.pedantic(alternate, rounds=1, iterations=1)
    info = {"scenario": scenario, "formats": formats, "load_average": os.getloadavg()}
    for variant, numbers in runs.items():
        best = {key: min(n[key] for n in numbers) for key in numbers[0]}
        best["share_wall"] = best["figures_wall_s"] / best["process_wall_s"]
        best["share_cpu"] = best["figures_cpu_s"] / best["process_cpu_s"]
        best["share_self_cpu"] = best["figures_self_cpu_s"] / best["process_self_cpu_s"]
        idle_process_s = (
            best["process_self_cpu_s"] - best["figures_self_cpu_s"] + best["figures_path_cpu_s"]
        )
        best["share_path"] = best["figures_path_cpu_s"] / idle_process_s
        info[variant] = best
    benchmark.extra_info.update(info)
    RESULTS.append(info)
    names = {"solve", "start_circle", "channel", "robot", "geodesic"}
    expected = {f"{name}.{suffix}" for name in names for suffix in formats.split(",")}
    for variant in VARIANTS:
        written = {p.name for p in (tmp_path / f"{variant}-0" / "figures").iterdir()}
        assert written == expected, variant
    for name in sorted(expected):  # drawn in forked children: the same bytes as in turn
        serial = (tmp_path / "serial-0" / "figures" / name).read_bytes()
        assert (tmp_path / "current-0" / "figures" / name).read_bytes() == serial, name


def test_bench_solve_figures_report(benchmark, capsys):
    """Write bench/out/solve_figures.{json,md} (needs the runs above)."""
    if not RESULTS:
        pytest.skip("run the whole module: the report needs the runs")
    lines = [
        "# Figures' share of `hpfcan solve` (target: under a third of the wall time)",
        "",
        f"Fresh process per run, best of {ROUNDS} alternating rounds; load average at the end "
        "of each scenario's runs. Wall [s] of the whole process and of the figures; CPU [s] "
        "of the figures (forked children included) and of the whole process; the figures' CPU "
        "in the main process alone; their critical path in CPU seconds and its share of the "
        "main process's CPU with the figures' part replaced by that path (the wall share on "
        "idle cores, estimated from CPU).",
        "",
        "| scenario | formats | variant | process wall | compute wall | figures wall | "
        "share (wall) | figures CPU | process CPU | share (CPU) | figures CPU, main process | "
        "figures path CPU | share (path CPU) | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for info in RESULTS:
        for variant in VARIANTS:
            row = info[variant]
            lines.append(
                f"| {info['scenario']} | {info['formats']} | {variant} | "
                f"{row['process_wall_s']:.2f} | {row['compute_wall_s']:.2f} | "
                f"{row['figures_wall_s']:.2f} | {100 * row['share_wall']:.0f} % | "
                f"{row['figures_cpu_s']:.2f} | {row['process_cpu_s']:.2f} | "
                f"{100 * row['share_cpu']:.0f} % | {row['figures_self_cpu_s']:.2f} | "
                f"{row['figures_path_cpu_s']:.2f} | {100 * row['share_path']:.0f} % | "
                f"{info['load_average'][0]:.1f} |"
            )
    text = "\n".join(lines) + "\n"
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    (OUT_DIR / "solve_figures.json").write_text(json.dumps(RESULTS, indent=2) + "\n")
    (OUT_DIR / "solve_figures.md").write_text(text)
    with capsys.disabled():
        print("\n" + text)
