"""Cost of the `hpfcan solve` figures against the rest of a solve (run by `make bench`).

The target: the figures under a third of a solve's time. Each run is a fresh process
(:mod:`tests.benchmarks.solve_figures_run`), so the figures carry the import of matplotlib and
its first-use set-up, as in a real `hpfcan solve`. The current figures (fixed geometry,
:mod:`hpfcan.output.sheet`) and the baseline (constrained layout,
:mod:`tests.benchmarks.constrained_figures_baseline`) are run alternately in the same
benchmark, on the same machine load; the least of ``ROUNDS`` runs of each is kept. The machine
running the benchmarks is shared, so CPU times (``time.process_time``) are the numbers to
compare; wall times are recorded beside them.

``extra_info`` of each benchmark (in ``bench/out/benchmarks.json``): for ``current`` and
``baseline``, ``compute_cpu_s`` / ``compute_wall_s`` (context, pair and tables:
``run_solve`` without figures), ``figures_cpu_s`` / ``figures_wall_s``, ``process_cpu_s``
(the whole process: interpreter start, imports, compute, figures) and ``figure_share``
(figures CPU over figures plus compute CPU) and ``figure_share_of_process``.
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
SCENARIOS = ("paper-cluttered", "office-rooms", "paper-winner")
VARIANTS = ("baseline", "current")
ROUNDS = 2


def _run(config: Path, variant: str, formats: str, out: Path) -> dict:
    wall0 = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "tests.benchmarks.solve_figures_run", str(config), variant,
         formats, str(out)],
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
    info = {"formats": formats}
    for variant, numbers in runs.items():
        best = {key: min(n[key] for n in numbers) for key in numbers[0]}
        best["figure_share"] = best["figures_cpu_s"] / (
            best["figures_cpu_s"] + best["compute_cpu_s"]
        )
        best["figure_share_of_process"] = best["figures_cpu_s"] / best["process_cpu_s"]
        info[variant] = best
    benchmark.extra_info.update(info)
    for variant in VARIANTS:
        written = sorted(p.name for p in (tmp_path / f"{variant}-0" / "figures").iterdir())
        expected = {f"{name}.{suffix}" for name in ("solve", "start_circle", "channel", "robot",
                                                    "geodesic") for suffix in formats.split(",")}
        assert set(written) == expected
