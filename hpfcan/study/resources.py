"""What a run needs (memory, worker processes) and whether this machine has it.

Checked by every command before anything is allocated: a grid whose factorisation cannot fit
fails at once with a message that says what to change, and a study never starts more workers
than there are CPU cores or memory for (it starts fewer, with a note).

Memory model (peak resident bytes), fitted to measurements on the default room refined from
40 k to 2.56 M cells (``python -m tests.benchmarks.memory_model`` re-measures and re-fits it):

- map work, per cell: ``a + b ln N + 16 B x antennas`` for a grid of N cells. It holds the
  workspace, the channel map (``h`` is one complex number per cell and antenna) and both
  potential operators with their L D L^T factors, whose fill grows like ``N ln N`` on a 2-D
  grid (nested-dissection bound; measured 55 non-zeros per unknown at 150 k, 77 at 2.4 M).
  Measured 2.2 kB per cell at 160 k, 2.7 kB at 1 M, 2.9 kB at 2.56 M (4 antennas);
- process base: the interpreter with numpy, scipy, numba, pandas, pyarrow and the compiled
  kernels, 240 MB in a study process; a solve with figures peaks at 450 MB on small grids;
- geodesic method: 120 B per cell of the refined grid (N refinement^2);
- WINNER II A1 spatially consistent fields: 100 MB, plus 250 B per node of the finest lattice
  (spacing: the smallest decorrelation distance / points per decorrelation).

Workers (``montecarlo.workers: auto``, :func:`auto_workers`): a worker process beyond the
first costs its start-up (interpreter, imports, the map and both factors: about 2 s of CPU on
the default room) and pays back only with a core nobody else uses. Linux shares the CPU
between sessions (autogroups) first, so on a machine whose cores are busy with other sessions
a study's extra processes split its share instead of adding to it: there two workers are
slower than one by that start-up. `auto` therefore runs one worker per idle core (from the
1-minute load average), and one per :data:`AUTO_TRAJECTORIES_PER_WORKER` trajectories at
most.

All terms carry a 15 % margin. `hpfcan solve` needs the process base plus the map work;
`hpfcan montecarlo` with one worker the same; with W >= 2 local workers the main process
needs the study base and every worker the study base plus the map work.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import resource
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from hpfcan.errors import ConfigError
from hpfcan.radio.models.winner.random_field import POINTS_PER_DECORRELATION
from hpfcan.radio.models.winner.tables import A1_TABLES
from hpfcan.scenario.config import MAX_GRID_CELLS, ScenarioConfig

__all__ = [
    "AUTO_TRAJECTORIES_PER_WORKER",
    "MemoryEstimate",
    "ResourcePlan",
    "auto_workers",
    "resolve_auto_workers",
    "estimate_memory",
    "plan_resources",
    "available_memory_bytes",
    "usable_cores",
    "map_bytes_per_cell",
]

#: Trajectories a worker must have to repay its start-up, with a margin of two: about 2 s of
#: CPU against 7.5 ms a trajectory on the default room (both scale alike with the grid).
AUTO_TRAJECTORIES_PER_WORKER = 500

#: Fit of the measured peak of the map work per cell at 4 antennas: A + B ln(cells) [B].
MAP_BYTES_PER_CELL_A = -722.5
MAP_BYTES_PER_CELL_LN = 247.1
#: Complex channel coefficient per antenna and cell [B] (measured 15.7 B).
CHANNEL_BYTES_PER_ANTENNA_CELL = 16.0
#: Resident size of a study process (main or worker) before any map work [B].
STUDY_PROCESS_BYTES = 240e6
#: Peak of `hpfcan solve` on small grids (figures, robot and geodesic included) [B].
SOLVE_PROCESS_BYTES = 450e6
#: The geodesic's fast-marching arrays per refined cell [B] (measured 120 B).
GEODESIC_BYTES_PER_FINE_CELL = 120.0
#: WINNER II A1 fields: fixed part and per node of the finest correlation lattice [B].
WINNER_FIXED_BYTES = 100e6
WINNER_BYTES_PER_LATTICE_NODE = 250.0
#: Safety factor on every term.
MARGIN = 1.15

Job = Literal["solve", "montecarlo"]


def map_bytes_per_cell(cells: int, antennas: int = 4) -> float:
    """Peak map-level memory per cell [B] (without the margin), from the measured fit."""
    fitted = MAP_BYTES_PER_CELL_A + MAP_BYTES_PER_CELL_LN * math.log(max(cells, 2))
    return fitted + CHANNEL_BYTES_PER_ANTENNA_CELL * (antennas - 4)


def _format_bytes(n_bytes: float) -> str:
    if n_bytes >= 1e9:
        return f"{n_bytes / 1e9:.1f} GB"
    return f"{n_bytes / 1e6:.0f} MB"


@dataclass(frozen=True)
class MemoryEstimate:
    """Peak memory of the parts of one process that holds a planning context [B]."""

    cells: int
    map_bytes: float
    geodesic_bytes: float
    channel_extra_bytes: float

    @property
    def total_bytes(self) -> float:
        """Everything the map work adds to a process."""
        return self.map_bytes + self.geodesic_bytes + self.channel_extra_bytes

    def largest(self) -> str:
        """The config field that decides most of the estimate (what to change)."""
        parts = {
            "workspace.resolution_m": self.map_bytes,
            "geodesic.refinement": self.geodesic_bytes,
            "channel": self.channel_extra_bytes,
        }
        return max(parts, key=parts.get)


def _winner_lattice_nodes(cfg: ScenarioConfig) -> int:
    """Nodes of the finest correlation lattice the WINNER fields draw (0 for other models)."""
    channel = cfg.channel
    if channel.model != "winner2_a1":
        return 0
    distances = [
        float(d)
        for table in A1_TABLES.values()
        for d in table.decorrelation_m
        if math.isfinite(float(d))
    ]
    if channel.los_mode == "probability" and channel.consistency == "spatial":
        distances.append(channel.los_decorrelation_m)
    spacing = min(distances) / POINTS_PER_DECORRELATION
    margin = channel.drop_spacing_m if channel.consistency == "spatial" else 0.0
    width, height = cfg.workspace.size_m
    return (math.ceil((width + 1.5 * margin) / spacing) + 3) * (
        math.ceil((height + 1.5 * margin) / spacing) + 3
    )


def estimate_memory(cfg: ScenarioConfig, geodesic: bool) -> MemoryEstimate:
    """Peak memory that the map-level work of `cfg` adds to a process (margin included).

    `geodesic`: the geodesic method runs in that process (it refines the grid).
    """
    nx, ny = cfg.workspace.shape_xy
    cells = nx * ny
    map_bytes = MARGIN * cells * map_bytes_per_cell(cells, cfg.base_station.antennas)
    fine = cells * cfg.geodesic.refinement**2 if geodesic else 0
    winner = _winner_lattice_nodes(cfg)
    channel_extra = (
        MARGIN * (WINNER_FIXED_BYTES + WINNER_BYTES_PER_LATTICE_NODE * winner) if winner else 0.0
    )
    geodesic_bytes = MARGIN * GEODESIC_BYTES_PER_FINE_CELL * fine
    return MemoryEstimate(cells, map_bytes, geodesic_bytes, channel_extra)


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().split()[0]
    except (OSError, IndexError):
        return None
    return int(text) if text.isdigit() else None


def available_memory_bytes() -> int | None:
    """Memory this process may still use [B], or None when the system does not tell.

    The smallest of: ``MemAvailable`` (Linux ``/proc/meminfo``), the room left below the
    cgroup's ``memory.max`` and below the address-space limit (``ulimit -v``).
    """
    limits = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                limits.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    if not limits:
        with contextlib.suppress(AttributeError, ValueError, OSError):
            limits.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    cgroup_max = _read_int("/sys/fs/cgroup/memory.max")
    cgroup_now = _read_int("/sys/fs/cgroup/memory.current")
    if cgroup_max is not None and cgroup_now is not None:
        limits.append(max(cgroup_max - cgroup_now, 0))
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        vm_kb = 0
        try:
            for line in Path("/proc/self/status").read_text().splitlines():
                if line.startswith("VmSize:"):
                    vm_kb = int(line.split()[1])
        except (OSError, ValueError, IndexError):
            pass
        limits.append(max(soft - vm_kb * 1024, 0))
    return min(limits) if limits else None


def usable_cores() -> int:
    """CPU cores this process may run on (affinity mask and cgroup CPU quota)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    quota = Path("/sys/fs/cgroup/cpu.max")
    try:
        limit, period = quota.read_text().split()[:2]
        if limit != "max":
            cores = min(cores, max(1, math.ceil(int(limit) / int(period))))
    except (OSError, ValueError):
        pass
    return max(cores, 1)


@dataclass(frozen=True)
class ResourcePlan:
    """What a run will use: its processes, their memory and the notes for the user."""

    cfg: ScenarioConfig
    workers: int
    main_bytes: float
    worker_bytes: float
    available_bytes: int | None
    notes: tuple[str, ...]

    def summary(self) -> str:
        """One line for the CLI."""
        total = self.main_bytes + self.workers * self.worker_bytes
        have = (
            f" of {_format_bytes(self.available_bytes)} available"
            if self.available_bytes is not None
            else ""
        )
        who = f"{self.workers} worker(s)" if self.worker_bytes else "one process"
        return f"memory: about {_format_bytes(total)}{have} ({who})"


def _too_big(cfg: ScenarioConfig, need: float, available: int, estimate: MemoryEstimate) -> str:
    nx, ny = cfg.workspace.shape_xy
    field = estimate.largest()
    head = (
        f"{cfg.source}: {field}: this run needs about {_format_bytes(need)} of memory "
        f"(grid and factors of {nx} x {ny} = {estimate.cells:,} cells "
        f"{_format_bytes(estimate.map_bytes)}"
    )
    if estimate.geodesic_bytes:
        head += f", geodesic {_format_bytes(estimate.geodesic_bytes)}"
    if estimate.channel_extra_bytes:
        head += f", WINNER fields {_format_bytes(estimate.channel_extra_bytes)}"
    head += f") but {_format_bytes(available)} is available; "
    if field == "workspace.resolution_m":
        cells = _cells_that_fit(cfg, available - (need - estimate.map_bytes))
        width, height = cfg.workspace.size_m
        if cells >= 16:
            coarser = math.sqrt(width * height / cells)
            return head + (
                f"use resolution_m >= {coarser:.3g} (about {cells:,} cells) or free memory"
            )
        return head + "free memory or use a smaller room"
    if field == "geodesic.refinement":
        return head + "lower geodesic.refinement or drop the geodesic method"
    return head + "use a smaller room or a larger channel.drop_spacing_m"


def _cells_that_fit(cfg: ScenarioConfig, budget: float) -> int:
    """Largest grid whose map work fits in `budget` bytes (bisection on the fit)."""
    antennas = cfg.base_station.antennas
    low, high = 0, MAX_GRID_CELLS
    while low < high:
        mid = (low + high + 1) // 2
        if MARGIN * mid * map_bytes_per_cell(mid, antennas) <= budget:
            low = mid
        else:
            high = mid - 1
    return low


def auto_workers(trajectories: int, cores: int, load: float) -> tuple[int, str]:
    """Workers of ``montecarlo.workers: auto`` and why: one per idle core, where the idle
    cores are ``cores + 1 - load`` (`load`: the 1-minute load average, this process counted),
    and one per :data:`AUTO_TRAJECTORIES_PER_WORKER` trajectories; at least one."""
    idle = max(1, min(cores, math.floor(cores + 1 - load + 0.5)))
    by_size = max(1, trajectories // AUTO_TRAJECTORIES_PER_WORKER)
    workers = min(idle, by_size)
    if workers == cores:
        return workers, f"{cores} idle CPU core(s)"
    if by_size < idle:
        return workers, (
            f"{trajectories} trajectories: a worker needs {AUTO_TRAJECTORIES_PER_WORKER} "
            "to repay its start-up"
        )
    return workers, f"{idle} of {cores} CPU core(s) idle (load average {load:.1f})"


def resolve_auto_workers(cfg: ScenarioConfig, cores: int | None = None, load=None):
    """`cfg` with ``montecarlo.workers: auto`` replaced by :func:`auto_workers`' count, and
    the note that says so (None when the workers were given)."""
    mc = cfg.montecarlo
    if mc.workers != "auto":
        return cfg, None
    cores = usable_cores() if cores is None else cores
    load = os.getloadavg()[0] if load is None else load
    workers, why = auto_workers(mc.trajectories, cores, load)
    resolved = cfg.model_copy(update={"montecarlo": mc.model_copy(update={"workers": workers})})
    return resolved, f"montecarlo.workers: auto, running {workers} ({why})"


def plan_resources(
    cfg: ScenarioConfig,
    job: Job,
    geodesic: bool,
    available_bytes: int | None = None,
    cores: int | None = None,
) -> ResourcePlan:
    """Check that `job` on `cfg` fits this machine and cap the study's workers to it.

    `geodesic`: the geodesic method will run (solve: when installed; montecarlo: when listed
    in ``montecarlo.extra_methods``). `available_bytes` and `cores` default to what this
    machine offers (:func:`available_memory_bytes`, :func:`usable_cores`). Raises ConfigError
    when not even one process fits; the returned plan's `cfg` has ``montecarlo.workers`` set
    to the number that will run (``auto`` resolved by :func:`resolve_auto_workers`).
    """
    cfg, auto_note = resolve_auto_workers(cfg, cores)
    plan = _plan_resources(cfg, job, geodesic, available_bytes, cores)
    if auto_note is None:
        return plan
    return dataclasses.replace(plan, notes=(auto_note, *plan.notes))


def _plan_resources(cfg, job, geodesic, available_bytes, cores) -> ResourcePlan:
    """:func:`plan_resources` for a given number of workers."""
    available = available_memory_bytes() if available_bytes is None else available_bytes
    estimate = estimate_memory(cfg, geodesic)
    mc = cfg.montecarlo
    in_process = job == "solve" or (mc.workers == 1 and mc.backend == "loky")
    if in_process:
        base = SOLVE_PROCESS_BYTES if job == "solve" else STUDY_PROCESS_BYTES
        need = base + estimate.total_bytes
        if available is not None and need > available:
            raise ConfigError(_too_big(cfg, need, available, estimate))
        return ResourcePlan(cfg, 1, need, 0.0, available, ())
    worker = STUDY_PROCESS_BYTES + estimate.total_bytes
    if mc.scheduler is not None:  # a remote cluster: its workers are not ours to count
        return ResourcePlan(cfg, mc.workers, STUDY_PROCESS_BYTES, 0.0, available, ())
    cores = usable_cores() if cores is None else cores
    main = STUDY_PROCESS_BYTES
    if available is not None and main + worker > available:
        raise ConfigError(_too_big(cfg, main + worker, available, estimate))
    fit = mc.workers if available is None else int((available - main) // worker)
    workers = min(mc.workers, cores, fit)
    notes = []
    if workers < mc.workers:
        reasons = []
        if cores < mc.workers:
            reasons.append(f"{cores} CPU core(s)")
        if fit < mc.workers:
            reasons.append(
                f"memory for {fit} ({_format_bytes(worker)} each, "
                f"{_format_bytes(available)} available)"
            )
        notes.append(
            f"montecarlo.workers: {mc.workers} requested, running {workers} "
            f"({' and '.join(reasons)})"
        )
    capped = cfg.model_copy(update={"montecarlo": mc.model_copy(update={"workers": workers})})
    return ResourcePlan(capped, workers, main, worker, available, tuple(notes))
