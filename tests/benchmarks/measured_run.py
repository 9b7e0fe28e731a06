"""A command run as a subprocess with its wall time, CPU time and peak memory (benchmarks)."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path


def run_measured(args: list[str], period_s: float, cwd: Path | None = None) -> dict:
    """Run `args` to its end (a non-zero exit fails the benchmark) and return its wall time
    [s], the CPU time of its process tree [s] (from the children's rusage), the peak RSS
    summed over the tree and of its largest process [MiB] (sampled every `period_s`), the
    load average at the end and its stdout."""
    import psutil

    before = os.times()
    t0 = time.perf_counter()
    proc = psutil.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd)
    peak_total = peak_single = 0
    while proc.poll() is None:
        try:
            rss = [p.memory_info().rss for p in [proc, *proc.children(recursive=True)]]
        except psutil.Error:
            continue
        peak_total = max(peak_total, sum(rss))
        peak_single = max(peak_single, max(rss))
        time.sleep(period_s)
    wall = time.perf_counter() - t0
    out, err = proc.communicate()
    after = os.times()
    assert proc.returncode == 0, err.decode()
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_rss_tree_mb": peak_total / 2**20,
        "peak_rss_process_mb": peak_single / 2**20,
        "load_average": os.getloadavg(),
        "stdout": out.decode(),
    }
