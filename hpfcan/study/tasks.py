"""What a Monte-Carlo study computes: its start/goal pairs and its chunks (the worker side).

Pairs. Trajectory i draws its pair with its own generator
``default_rng(SeedSequence(seed, spawn_key=(PAIR_STREAM, i)))`` (child i of child
:data:`PAIR_STREAM` of the scenario seed), so pair i depends on the seed and on i only: not
on N, the number of workers, the backend or the chunking, and a run of N pairs is a prefix
of a run of more. The planning region is the 4-connected free region that holds
``agent.start_m`` (the region `hpfcan solve` plans in). Start and goal are each a free cell
of that region drawn uniformly (all cells have the same area) and a point drawn uniformly in
the cell; both are drawn afresh until they lie in different cells at least
``montecarlo.min_separation_m`` apart, so the pair is uniform over
``{(s, g) in F x F : |s - g| >= d}`` (F the free area of the region).

Chunks. Chunk k holds the ids ``k c .. k c + c - 1`` (c the chunk size); a task computes one
chunk with :func:`compute_chunk`. The pairs of a chunk are answered by
:func:`hpfcan.pipeline.pair.solve_pairs` (potentials in blocks that share the passes over each
factor; the same stages as `hpfcan solve`, whose :func:`~hpfcan.pipeline.pair.solve_pair` is
its block of one, and the same numbers whatever the block), for every method the map supports
(blind, blind_zf, aware, aware_zf), the ``montecarlo.extra_methods`` and the methods the
scenario switches on (the partial-CSI ones of a ``csi`` section). The map-level work
(workspace, channel, both factored operators; the prediction) is done once per worker process,
on its first chunk, and kept in a small per-process cache keyed by a hash of the scenario
(:func:`map_key`); a task carries only the scenario and the chunk index, never a matrix or a
factor. (The cache holds results of a deterministic computation, so it changes no number.) A
pair whose potential solve fails (a :class:`~hpfcan.errors.SolverError`) is recorded with status
``solver_error`` and its message in the ``error`` column; it never aborts the study.

Tables of a chunk: :data:`TRAJECTORY_COLUMNS` (one row per trajectory and method; any
column a future method adds to :func:`hpfcan.output.tables.summary_rows` follows them) and
:data:`SAMPLE_TABLE_COLUMNS` (one row per SNR sample of every path).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import resource
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from hpfcan._version import __version__, source_sha256
from hpfcan.errors import ConfigError, SolverError
from hpfcan.methods import EXTRA_METHODS, scenario_extra_methods
from hpfcan.output.marker import file_digest
from hpfcan.output.tables import SUMMARY_COLUMNS, sample_columns, summary_rows
from hpfcan.pipeline import METHODS, STAGES, PlanningContext, build_context, solve_pairs
from hpfcan.scenario.config import AgentConfig, ScenarioConfig
from hpfcan.study.workers import guard_worker
from hpfcan.team.solve import AGENT_COLUMNS, AGENT_ROUTE_COLUMNS, TEAM_METHODS, solve_team

__all__ = [
    "PAIR_STREAM",
    "MAX_PAIR_ATTEMPTS",
    "SOLVER_ERROR",
    "EXECUTION_FIELDS",
    "TRAJECTORY_COLUMNS",
    "SAMPLE_TABLE_COLUMNS",
    "TEAM_TRAJECTORY_COLUMNS",
    "TEAM_SAMPLE_COLUMNS",
    "StudySpec",
    "ChunkResult",
    "trajectory_seed",
    "draw_pair",
    "map_key",
    "study_config",
    "study_fingerprint",
    "input_digests",
    "compute_chunk",
    "max_rss_mb",
]

#: Spawn-key prefix of the start/goal draws: pair i uses SeedSequence(seed, spawn_key=(1, i)).
PAIR_STREAM = 1
#: Draws of a pair before giving up (the separation is then too large for the region).
MAX_PAIR_ATTEMPTS = 10_000
#: Status of a pair whose potential solve raised a SolverError (the others: trajectory.STATUS).
SOLVER_ERROR = "solver_error"
#: Settings that decide how a study runs, never what it computes.
EXECUTION_FIELDS = ("workers", "chunk_size", "backend", "scheduler")
#: Worker contexts kept per process (one study uses one).
_CACHE_SIZE = 2

_PAIR_COLUMNS = ("trajectory_id", "start_x_m", "start_y_m", "goal_x_m", "goal_y_m")
#: ``trajectory_id, method, status``, the pair, the rest of the solve summary, ``error``.
TRAJECTORY_COLUMNS = (
    "trajectory_id",
    *SUMMARY_COLUMNS[:2],
    *_PAIR_COLUMNS[1:],
    *SUMMARY_COLUMNS[2:-1],
    "error",
    "grid_error_m",  # added later, after the columns before it
)
SAMPLE_TABLE_COLUMNS = ("trajectory_id", "method", "s_m", "x_m", "y_m", "snr_db", "in_dcz")
#: Multi-robot studies: one row per trajectory, robot and method (metrics of the robot's SINR).
TEAM_TRAJECTORY_COLUMNS = (
    "trajectory_id",
    "agent",
    "method",
    "status",
    *_PAIR_COLUMNS[1:],
    *(c for c in AGENT_COLUMNS[3:] if c not in AGENT_ROUTE_COLUMNS),
    "error",
    *AGENT_ROUTE_COLUMNS,  # added later, after the columns before them
)
TEAM_SAMPLE_COLUMNS = ("trajectory_id", "agent", "method", "t_s", *SAMPLE_TABLE_COLUMNS[2:])
_STRING_COLUMNS = ("method", "status", "planner", "snr_kind", "error", "agent")
_INT_COLUMNS = ("trajectory_id", "n_samples", "branches")


def trajectory_seed(seed: int, trajectory_id: int, agent: int = 0) -> np.random.SeedSequence:
    """The seed of trajectory `trajectory_id`'s pair (see the module docstring).

    Robot ``agent > 0`` of a multi-robot draw uses spawn key ``(PAIR_STREAM, id, agent)``;
    robot 0 uses the single-robot key, so its pairs are the single-robot study's.
    """
    key = (PAIR_STREAM, int(trajectory_id)) + ((int(agent),) if agent else ())
    return np.random.SeedSequence(seed, spawn_key=key)


def draw_pair(
    free_cells: np.ndarray,
    nx: int,
    resolution_m: float,
    seed: int,
    trajectory_id: int,
    min_separation_m: float,
    agent: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal (2,) [m] of one trajectory (robot `agent` of a team), uniform over the
    free area of the region.

    Parameters
    ----------
    free_cells : (F,) int ndarray
        Row-major flat indices ``iy * nx + ix`` of the cells of the planning region.
    """
    rng = np.random.default_rng(trajectory_seed(seed, trajectory_id, agent))
    for _ in range(MAX_PAIR_ATTEMPTS):
        cells = free_cells[rng.integers(free_cells.size, size=2)]
        iy, ix = np.divmod(cells, nx)
        xy = (np.column_stack([ix, iy]) + rng.random((2, 2))) * resolution_m
        # (ix + u) h can round up to the next cell for u just below 1: redraw then
        landed = np.floor(xy / resolution_m).astype(int)
        in_cells = np.array_equal(landed, np.column_stack([ix, iy]))
        separation = math.hypot(xy[0, 0] - xy[1, 0], xy[0, 1] - xy[1, 1])
        if in_cells and cells[0] != cells[1] and separation >= min_separation_m:
            return xy[0], xy[1]
    raise ConfigError(
        f"montecarlo.min_separation_m: found no start and goal {min_separation_m:g} m apart in "
        f"{MAX_PAIR_ATTEMPTS} draws from the planning region; lower min_separation_m"
    )


def _json_sha256(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def input_digests(cfg: ScenarioConfig) -> dict[str, str]:
    """SHA-256 of every input file the numbers depend on, by config field.

    These are the map of ``channel: {model: file}`` and the robot map of ``workspace.map``
    (its YAML and its image): their contents decide the numbers, their paths do not (a moved
    map is the same study, an edited one is another).
    """
    files = {}
    if cfg.channel.model == "file" and cfg.channel.path is not None:
        files["channel.path"] = cfg.channel.path
    occupancy = cfg.workspace.occupancy
    if occupancy is not None:
        files["workspace.map"] = occupancy.path
        files["workspace.map.image"] = occupancy.image_path
    digests = {}
    for field, path in files.items():
        try:
            digests[field] = file_digest(path)["sha256"]
        except OSError as err:
            raise ConfigError(f"{field}: {path}: cannot be read ({err.strerror})") from None
    return digests


def _without_input_paths(config: dict[str, Any], inputs: dict[str, str]) -> dict[str, Any]:
    """`config` with the path of every hashed input file left out (the hash stands for it)."""
    config = {**config, "channel": dict(config["channel"]), "workspace": dict(config["workspace"])}
    if "channel.path" in inputs:
        config["channel"].pop("path", None)
    if "workspace.map" in inputs:
        config["workspace"].pop("map", None)
    return config


def map_key(cfg: ScenarioConfig, region_label: int) -> str:
    """Hash of everything the planning context depends on (not the montecarlo section)."""
    inputs = input_digests(cfg)
    config = _without_input_paths(cfg.to_dict(), inputs)
    config.pop("montecarlo")
    return f"{_json_sha256({'config': config, 'inputs': inputs})}:{region_label}:{__version__}"


def study_config(cfg: ScenarioConfig) -> dict[str, Any]:
    """The resolved scenario without the execution-only settings (:data:`EXECUTION_FIELDS`)."""
    config = cfg.to_dict()
    for name in EXECUTION_FIELDS:
        config["montecarlo"].pop(name)
    return config


def study_fingerprint(cfg: ScenarioConfig, inputs: dict[str, str] | None = None) -> str:
    """Hash that two runs share exactly when they compute the same numbers.

    It covers the study config (without execution settings and without the paths of input
    files), the contents of the input files (:func:`input_digests`), the hpfcan version and
    the digest of its code (:func:`~hpfcan._version.source_sha256`: chunks computed by other
    code may differ in numbers or columns, so they are never mixed).
    """
    inputs = input_digests(cfg) if inputs is None else inputs
    study = _without_input_paths(study_config(cfg), inputs)
    return _json_sha256(
        {"study": study, "inputs": inputs, "hpfcan": __version__, "source": source_sha256()}
    )


@dataclass(frozen=True)
class StudySpec:
    """What a worker needs for a chunk: small, pickled with every task."""

    cfg: ScenarioConfig
    region_label: int
    map_key: str
    trajectories: int
    chunk_size: int
    #: :func:`input_digests` at planning time; a worker refuses input files that changed since.
    inputs: tuple[tuple[str, str], ...] = ()
    #: ``(host, pid)`` of the process that runs the study: workers stop when it is gone.
    owner: tuple[str, int] | None = None

    @property
    def chunks(self) -> int:
        """Number of chunks."""
        return -(-self.trajectories // self.chunk_size)

    def chunk_ids(self, chunk: int) -> range:
        """Trajectory ids of chunk `chunk`."""
        return range(chunk * self.chunk_size, min((chunk + 1) * self.chunk_size, self.trajectories))


@dataclass(frozen=True, eq=False)
class _MapState:
    context: PlanningContext
    free_cells: np.ndarray


_CACHE: OrderedDict[str, _MapState] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def _map_state(spec: StudySpec) -> tuple[_MapState, float]:
    """This process's context for the study's map, built and factored on first use.

    Returns the state and the seconds spent building it now (0 on a cache hit). The lock
    makes threads of one process (Dask workers with several threads) build it only once.
    """
    with _CACHE_LOCK:
        state = _CACHE.get(spec.map_key)
        if state is not None:
            _CACHE.move_to_end(spec.map_key)
            return state, 0.0
        t0 = time.perf_counter()
        _check_inputs(spec)
        ctx = build_context(spec.cfg, region_label=spec.region_label)
        _check_inputs(spec)  # and after: the file must not change while it is read
        for op in ctx.operators.values():
            op.factor  # noqa: B018 - factor once here, reused by every pair of every chunk
        free_cells = np.flatnonzero(ctx.workspace.region.ravel() == spec.region_label)
        state = _MapState(ctx, free_cells)
        _CACHE[spec.map_key] = state
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
        return state, time.perf_counter() - t0


def _check_inputs(spec: StudySpec) -> None:
    if input_digests(spec.cfg) != dict(spec.inputs):
        raise ConfigError(
            f"{spec.cfg.channel.path}: the channel map changed while the study ran, so its "
            "chunks would mix two maps; restore the file, or run the edited map into a new --out"
        )


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """The rows of one chunk and what it cost."""

    chunk: int
    trajectories: pd.DataFrame
    samples: pd.DataFrame
    compute_s: float
    cpu_s: float
    context_s: float
    pid: int
    max_rss_mb: float
    #: wall seconds per stage of :data:`~hpfcan.pipeline.pair.STAGES`, plus ``tables``
    #: (the rows and data frames of the chunk)
    stage_s: dict[str, float]


def _typed(frame: pd.DataFrame, columns: tuple[str, ...]) -> pd.DataFrame:
    """Columns in the documented order (any extra ones after), with fixed dtypes."""
    extra = [c for c in frame.columns if c not in columns]
    frame = frame.reindex(columns=[*columns, *extra])
    dtypes = {
        c: (
            "str"
            if c in _STRING_COLUMNS
            else "int64"
            if c in _INT_COLUMNS
            else "bool"
            if c == "in_dcz"
            else "float64"
        )
        for c in columns
    }
    return frame.astype(dtypes)


def _failed_rows(
    ctx: PlanningContext, pair: dict[str, Any], err: SolverError, extra_methods=()
) -> list[dict]:
    rows = []
    planned = [(m, *METHODS[m]) for m in ctx.methods()]
    planned += [(m, EXTRA_METHODS[m].planner, "reference") for m in extra_methods]
    for method, planner, snr_kind in planned:
        rows.append(
            {
                **pair,
                "method": method,
                "status": SOLVER_ERROR,
                "planner": planner,
                "snr_kind": snr_kind,
                "n_samples": 0,
                "branches": 0,
                "error": str(err),
            }
        )
    return rows


def _concat_columns(parts: list[dict[str, Any]]) -> pd.DataFrame:
    """One frame from column dicts of :func:`~hpfcan.output.tables.sample_columns`.

    Scalars are broadcast.
    """
    if not parts:
        return pd.DataFrame()
    lengths = [len(part["s_m"]) for part in parts]
    return pd.DataFrame(
        {
            key: np.concatenate(
                [np.broadcast_to(part[key], (n,)) for part, n in zip(parts, lengths, strict=True)]
            )
            for key in parts[0]
        }
    )


def max_rss_mb() -> float:
    """Peak resident memory of this process [MiB] (ru_maxrss is KiB on Linux, B on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024**2 if sys.platform == "darwin" else 1024)


def _team_rows(ctx: PlanningContext, state: _MapState, trajectory_id: int):
    """Rows and samples of one multi-robot draw: K pairs, every team method."""
    cfg = ctx.cfg
    ws = ctx.workspace
    pairs = [
        draw_pair(
            state.free_cells,
            ws.shape[1],
            ws.resolution_m,
            cfg.seed,
            trajectory_id,
            cfg.montecarlo.min_separation_m,
            agent=k,
        )
        for k in range(len(cfg.robots))
    ]
    robots = [
        (name, AgentConfig(start_m=tuple(start), goal_m=tuple(goal)))
        for (name, _), (start, goal) in zip(cfg.robots, pairs, strict=True)
    ]
    where = {
        name: dict(zip(_PAIR_COLUMNS[1:], (*start, *goal), strict=True))
        for (name, _), (start, goal) in zip(cfg.robots, pairs, strict=True)
    }
    try:
        result = solve_team(ctx, robots)
    except SolverError as err:
        rows = [
            {"trajectory_id": trajectory_id, "agent": name, "method": method}
            | {"status": SOLVER_ERROR, **where[name], "n_samples": 0, "branches": 0}
            | {"error": str(err)}
            for method in TEAM_METHODS
            for name, _ in robots
        ]
        return rows, None
    rows = [
        {"trajectory_id": trajectory_id, **row, **where[row["agent"]], "error": ""}
        for row in result.agent_rows(cfg.planner.dcz_threshold_db)
    ]
    samples = result.sample_rows()
    samples["trajectory_id"] = trajectory_id
    samples["in_dcz"] = samples["snr_db"] <= cfg.planner.dcz_threshold_db
    return rows, samples


def compute_chunk(spec: StudySpec, chunk: int) -> ChunkResult:
    """Draw and solve every pair of `chunk` (runs in a worker; a pure function of its inputs)."""
    guard_worker(spec.owner)
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    state, context_s = _map_state(spec)
    ctx = state.context
    ws = ctx.workspace
    mc = spec.cfg.montecarlo
    extra_methods = (*mc.extra_methods, *scenario_extra_methods(spec.cfg))
    rows: list[dict[str, Any]] = []
    samples: list[dict[str, Any]] = []
    stage_s = dict.fromkeys((*STAGES, "tables"), 0.0)
    pair_columns = []
    points = []
    for trajectory_id in spec.chunk_ids(chunk):
        if spec.cfg.is_team:
            team_rows, team_samples = _team_rows(ctx, state, trajectory_id)
            rows += team_rows
            samples += [team_samples] if team_samples is not None else []
            continue
        start, goal = draw_pair(
            state.free_cells,
            ws.shape[1],
            ws.resolution_m,
            spec.cfg.seed,
            trajectory_id,
            mc.min_separation_m,
        )
        points.append((start, goal))
        pair_columns.append(dict(zip(_PAIR_COLUMNS, (trajectory_id, *start, *goal), strict=True)))
    results = solve_pairs(ctx, points, extra_methods=extra_methods, stage_s=stage_s)
    for columns, pair in zip(pair_columns, results, strict=True):
        t_rows = time.perf_counter()
        if isinstance(pair, SolverError):
            rows += _failed_rows(ctx, columns, pair, extra_methods)
        else:
            rows += summary_rows(pair, {**columns, "error": ""})
            samples.append(sample_columns(pair, {"trajectory_id": columns["trajectory_id"]}))
        stage_s["tables"] += time.perf_counter() - t_rows
    t_tables = time.perf_counter()
    team = spec.cfg.is_team
    table = _typed(pd.DataFrame(rows), TEAM_TRAJECTORY_COLUMNS if team else TRAJECTORY_COLUMNS)
    sample_table = _typed(
        _concat_columns(samples), TEAM_SAMPLE_COLUMNS if team else SAMPLE_TABLE_COLUMNS
    )
    stage_s["tables"] += time.perf_counter() - t_tables
    return ChunkResult(
        chunk,
        table,
        sample_table,
        time.perf_counter() - t0,
        time.process_time() - cpu0,
        context_s,
        os.getpid(),
        max_rss_mb(),
        stage_s,
    )
