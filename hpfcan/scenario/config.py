"""Scenario files: the YAML contract, its defaults and its validation.

A scenario is a YAML mapping with the sections below; `workspace`, `base_station` and `agent`
are required, every other section has the documented defaults. Unknown keys are errors, so a
typo never passes silently. All lengths are metres (`_m`), powers dBm, frequencies Hz.

`load_config(path)` turns every problem into one :class:`~hpfcan.errors.ConfigError` that
names the file and lists one ``section.field: message`` line per problem.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from hpfcan.errors import ConfigError

__all__ = [
    "ScenarioConfig",
    "WorkspaceConfig",
    "RectangleObstacle",
    "CircleObstacle",
    "PolygonObstacle",
    "BaseStationConfig",
    "RadioConfig",
    "ChannelConfig",
    "PlannerConfig",
    "AgentConfig",
    "MonteCarloConfig",
    "RobotConfig",
    "GeodesicConfig",
    "load_config",
    "load_config_text",
    "parse_config",
    "default_config_path",
    "MAX_GRID_CELLS",
]

#: Largest grid accepted (cells). At 4 antennas the complex channel alone takes 64 B per
#: cell, the sparse factor roughly 400 B per cell: 4e6 cells is about 2 GB of working memory.
MAX_GRID_CELLS = 4_000_000

Point = tuple[float, float]
PositiveFloat = Annotated[float, Field(gt=0)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RectangleObstacle(_Section):
    """Axis-aligned rectangle ``min_m <= p <= max_m``; `loss_db` is its radio penetration loss."""

    shape: Literal["rectangle"]
    min_m: Point
    max_m: Point
    loss_db: float = Field(12.0, ge=0)

    @model_validator(mode="after")
    def _ordered(self) -> RectangleObstacle:
        if not (self.min_m[0] < self.max_m[0] and self.min_m[1] < self.max_m[1]):
            raise ValueError("min_m must be smaller than max_m in both x and y")
        return self


class CircleObstacle(_Section):
    """Disc of radius `radius_m` around `center_m`."""

    shape: Literal["circle"]
    center_m: Point
    radius_m: PositiveFloat
    loss_db: float = Field(12.0, ge=0)


class PolygonObstacle(_Section):
    """Simple polygon given by its vertices (either orientation, at least 3, non-zero area)."""

    shape: Literal["polygon"]
    vertices_m: list[Point] = Field(min_length=3)
    loss_db: float = Field(12.0, ge=0)

    @model_validator(mode="after")
    def _has_area(self) -> PolygonObstacle:
        xs = [v[0] for v in self.vertices_m]
        ys = [v[1] for v in self.vertices_m]
        n = len(xs)
        area = 0.5 * abs(sum(xs[i] * ys[(i + 1) % n] - xs[(i + 1) % n] * ys[i] for i in range(n)))
        if area <= 1e-12:
            raise ValueError("the polygon has zero area (collinear or repeated vertices)")
        return self


Obstacle = Annotated[
    RectangleObstacle | CircleObstacle | PolygonObstacle, Field(discriminator="shape")
]


class WorkspaceConfig(_Section):
    """A rectangular room ``[0, size_x] x [0, size_y]`` rasterised at `resolution_m`."""

    size_m: tuple[PositiveFloat, PositiveFloat]
    resolution_m: PositiveFloat = 0.05
    obstacles: list[Obstacle] = Field(default_factory=list)

    @model_validator(mode="after")
    def _grid_fits(self) -> WorkspaceConfig:
        for side in self.size_m:
            cells = side / self.resolution_m
            if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
                raise ValueError(
                    f"size_m {list(self.size_m)} is not a whole number of cells of "
                    f"resolution_m={self.resolution_m}; pick a resolution that divides both sides"
                )
        nx, ny = self.shape_xy
        if min(nx, ny) < 4:
            raise ValueError(
                f"resolution_m={self.resolution_m} gives a {nx} x {ny} grid; "
                "use a resolution at most a quarter of the smaller side"
            )
        if nx * ny > MAX_GRID_CELLS:
            raise ValueError(
                f"resolution_m={self.resolution_m} gives {nx} x {ny} = {nx * ny:,} cells, "
                f"more than the {MAX_GRID_CELLS:,} that fit in memory; use a coarser resolution"
            )
        return self

    @property
    def shape_xy(self) -> tuple[int, int]:
        """Number of cells (nx, ny)."""
        return round(self.size_m[0] / self.resolution_m), round(self.size_m[1] / self.resolution_m)


class BaseStationConfig(_Section):
    """Uniform linear array of `antennas` elements along x, centred on `position_m`."""

    position_m: Point
    antennas: int = Field(4, ge=1, le=64)
    spacing_wavelengths: PositiveFloat = 0.5


class RadioConfig(_Section):
    """Link budget. SNR = tx_power_dbm + 10 log10 |h|^2 - noise_power_dbm (h for unit power).

    The defaults (0 dBm into a -70 dBm noise-plus-interference floor) put line-of-sight cells of
    the 10 m room at +10 to +30 dB and cells behind a 12 dB wall near or below 0 dB, so the
    shadows of heavy obstacles are real dead zones. Thermal noise alone over 20 MHz with a
    7 dB noise figure would be -94 dBm: the 24 dB margin stands for co-channel interference
    in a busy 2.4/2.5 GHz band.
    """

    frequency_hz: PositiveFloat = 2.5e9
    tx_power_dbm: float = 0.0
    noise_power_dbm: float = -70.0
    #: how a multi-robot scenario splits tx_power_dbm between its robots (``equal``: P / K each)
    power_allocation: Literal["equal", "max_min"] = "equal"


#: `channel:` options that only the ``winner2_a1`` model reads.
WINNER_ONLY_FIELDS = (
    "los_mode",
    "consistency",
    "drop_spacing_m",
    "los_decorrelation_m",
    "plan_map",
    "local_mean_radius_m",
)


class ChannelConfig(_Section):
    """Radio channel model.

    - ``free_space``: Friis path loss 20 log10(4 pi d f / c) plus the `loss_db` of every
      obstacle the straight BS-to-cell ray crosses.
    - ``log_distance``: WINNER II A1 path loss, LOS ``18.7 log10 d + 46.8 + 20 log10(f/5 GHz)``,
      NLOS (the ray crosses an obstacle) ``36.8 log10 d + 43.8 + 20 log10(f/5 GHz)`` plus the
      `loss_db` of every crossed obstacle (it replaces the table's per-wall term).

    - ``winner2_a1``: the WINNER II A1 model with small-scale fading
      (:mod:`hpfcan.radio.models.winner`,
      which documents every option below and its limits).
    - ``file``: a map from outside, read from `path` (:mod:`hpfcan.radio.models.file`): a
      ``channel.npz`` written by hpfcan or a CSV/parquet table ``x_m, y_m, snr_db`` with
      optional per-antenna columns ``h{s}_re, h{s}_im``. A relative `path` is resolved against
      the folder of the scenario file.

    Distances below `min_distance_m` are clipped to it (the A1 fit is valid from 3 m; closer
    cells are extrapolated down to this floor and flagged ``near_field`` in the channel map).

    Options of ``winner2_a1`` only (setting them with another model is an error):
    `los_mode` (``geometry``: NLOS when the BS ray crosses an obstacle; ``probability``: the
    A1 P_LOS(d)), `consistency` (``spatial``: drops on a lattice of `drop_spacing_m`,
    cross-faded, smooth in space; ``independent``: one WINNER drop per cell, white fading),
    `los_decorrelation_m` (correlation distance of the drawn LOS state, probability mode),
    `plan_map` (``local_mean``: the instantaneous power averaged over a disc of
    `local_mean_radius_m`, the default; ``instantaneous``: the SNR at each cell, as in the
    paper, which needs resolution_m <= lambda/4; the SNR along paths is the instantaneous one
    either way).
    """

    model: Literal["free_space", "log_distance", "winner2_a1", "file"] = "log_distance"
    min_distance_m: PositiveFloat = 1.0
    los_mode: Literal["geometry", "probability"] = "geometry"
    consistency: Literal["spatial", "independent"] = "spatial"
    drop_spacing_m: PositiveFloat = 1.0
    los_decorrelation_m: PositiveFloat = 10.0
    plan_map: Literal["instantaneous", "local_mean"] = "local_mean"
    local_mean_radius_m: PositiveFloat = 0.3
    path: str | None = None

    @model_validator(mode="after")
    def _options_match_model(self) -> ChannelConfig:
        problems = []
        if self.model != "winner2_a1":
            stray = [name for name in WINNER_ONLY_FIELDS if name in self.model_fields_set]
            if stray:
                problems.append(
                    f"{', '.join(stray)}: only used with model: winner2_a1 (model is {self.model})"
                )
        if self.model == "file" and not self.path:
            problems.append("path: model: file needs the path of a channel.npz, CSV or parquet map")
        if self.model != "file" and self.path is not None:
            problems.append(f"path: only used with model: file (model is {self.model})")
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def with_base_dir(self, base_dir: Path) -> ChannelConfig:
        """This section with a relative `path` resolved against `base_dir`."""
        if self.path is None or Path(self.path).is_absolute():
            return self
        return self.model_copy(update={"path": str(Path(base_dir) / self.path)})


class PlannerConfig(_Section):
    """Harmonic-potential planner and path sampling.

    `gamma_floor_db` is the smallest SNR used as conductivity (gamma must be positive; an SNR
    below the floor conducts as if it were at the floor). `plan_on` picks the SNR map the aware
    planner uses: the reference antenna (``snr``, as in the paper) or ZF beamforming (``snr_zf``).
    `step_m` (default resolution/4) is the streamline integration step; the trace stops within
    `goal_tolerance_m` (default 1.5 x resolution) of the goal.
    """

    dcz_threshold_db: float = 0.0
    start_radius_m: PositiveFloat = 0.1
    start_directions: int = Field(72, ge=4, le=3600)
    sample_spacing_m: PositiveFloat = 0.05
    gamma_floor_db: float = -30.0
    plan_on: Literal["snr", "snr_zf"] = "snr"
    step_m: PositiveFloat | None = None
    goal_tolerance_m: PositiveFloat | None = None
    max_path_factor: float = Field(20.0, gt=1)


class AgentConfig(_Section):
    """Start and goal of the single `hpfcan solve` run (metres, inside the workspace)."""

    start_m: Point
    goal_m: Point


class TeamAgentConfig(AgentConfig):
    """One robot of a multi-robot scenario (``agents:``); `name` defaults to ``robot<k>``."""

    name: str | None = Field(None, min_length=1, max_length=40)


class TeamConfig(_Section):
    """Multi-robot planning and evaluation (scenarios with ``agents:``, see :mod:`hpfcan.team`).

    `max_iterations` bounds the rounds of the coupled best-response planner; `time_samples`
    is how many instants of the others' plans the coupled conductivity averages over.
    """

    max_iterations: int = Field(4, ge=1, le=50)
    time_samples: int = Field(24, ge=1, le=1000)


class MonteCarloConfig(_Section):
    """Random start/goal study (`hpfcan montecarlo`, see :mod:`hpfcan.study.montecarlo`).

    `trajectories` start/goal pairs are drawn uniformly over the free region that holds
    ``agent.start_m``, at least `min_separation_m` apart. Every pair gets the methods blind,
    blind_zf, aware and aware_zf, plus the opt-in `extra_methods` (``aware_robot``: the robot
    of the ``robot`` section, about 6 ms a pair; ``geodesic``: the fast-marching Upsilon optimum
    of the ``geodesic`` section, about 50 ms a pair). Execution settings (they never change
    the numbers): `workers` parallel processes; `chunk_size` pairs per task and per saved chunk
    (at most; smaller when needed to give every worker four chunks); `backend` ``loky`` (local
    processes) or ``dask`` (a Dask cluster at `scheduler`, e.g. ``tcp://10.0.0.5:8786``, or a
    local one of `workers` processes when `scheduler` is not set).
    """

    trajectories: int = Field(4000, ge=1)
    workers: int = Field(2, ge=1)
    min_separation_m: float = Field(1.0, ge=0)
    chunk_size: int = Field(100, ge=1)
    backend: Literal["loky", "dask"] = "loky"
    scheduler: str | None = Field(None, min_length=1)
    extra_methods: list[Literal["aware_robot", "geodesic"]] = Field(default_factory=list)

    @field_validator("extra_methods")
    @classmethod
    def _distinct(cls, methods: list[str]) -> list[str]:
        if len(set(methods)) != len(methods):
            raise ValueError("each extra method may be listed once")
        return methods

    @model_validator(mode="after")
    def _scheduler_needs_dask(self) -> MonteCarloConfig:
        if self.scheduler is not None and self.backend != "dask":
            raise ValueError("scheduler is only used by backend: dask; set backend: dask")
        return self


class RobotConfig(_Section):
    """Differential-drive robot of eq. 21 that tracks the aware guidance field (`hpfcan.robot`).

    Limits: speed ``0 <= v <= max_speed_m_s``, ``|a| <= max_accel_m_s2``,
    ``|u| <= max_turn_rate_rad_s``. Gains of Law A: ``u = thetadot_d - heading_gain_1_s sin e``,
    ``a = vdot_d - speed_gain_1_s (v - v_d)``. The desired speed tapers linearly inside
    `slow_radius_m` of the goal and is capped in bends so that following the bend takes at most
    `bend_turn_fraction` of the turn-rate limit. The controller runs every `control_period_s`
    (shortened to a quarter cell of travel at full speed if the grid is finer). `radius_m` = 0 is
    a point robot like the planner's agent; a positive radius is kept clear of obstacles as body
    clearance (the planner does not inflate obstacles, so where its path passes closer the
    robot ends ``stalled``).
    `goal_tolerance_m` defaults to the planner's, `max_time_s` to the planner's longest path at
    full speed.
    """

    radius_m: float = Field(0.0, ge=0)
    max_speed_m_s: PositiveFloat = 0.5
    max_accel_m_s2: PositiveFloat = 0.5
    max_turn_rate_rad_s: PositiveFloat = 2.0
    heading_gain_1_s: PositiveFloat = 4.0
    speed_gain_1_s: PositiveFloat = 2.0
    slow_radius_m: PositiveFloat = 0.75
    bend_turn_fraction: float = Field(0.7, gt=0, lt=1)
    control_period_s: PositiveFloat = 0.02
    goal_tolerance_m: PositiveFloat | None = None
    max_time_s: PositiveFloat | None = None

    @model_validator(mode="after")
    def _feasible(self) -> RobotConfig:
        problems = []
        for gain in ("heading_gain_1_s", "speed_gain_1_s"):
            product = getattr(self, gain) * self.control_period_s
            if product > 0.5:
                problems.append(
                    f"{gain} x control_period_s = {product:g} exceeds 0.5: the sampled loop "
                    "would no longer follow the continuous design; lower the gain or the period"
                )
        least = self.max_speed_m_s**2 / self.max_accel_m_s2
        if self.slow_radius_m < least:
            problems.append(
                f"slow_radius_m = {self.slow_radius_m:g} m is shorter than max_speed_m_s^2 / "
                f"max_accel_m_s2 = {least:g} m, so the goal taper would need more than "
                "max_accel_m_s2 to follow; raise slow_radius_m"
            )
        if problems:
            # the error formatter prefixes the first line with "robot:", so name the section
            # on every further line
            raise ValueError("\n".join([problems[0], *(f"robot.{p}" for p in problems[1:])]))
        return self


class GeodesicConfig(_Section):
    """Optimal-Upsilon baseline (`hpfcan.planning.geodesic`, needs ``hpfcan[geodesic]``).

    `metric` ``eta`` minimises ``integral ds / eta`` (the summary's ``upsilon``), ``gamma``
    minimises ``integral ds / gamma`` (``upsilon_gamma``), both on the SNR map the aware planner
    uses. The eikonal is solved on a grid `refinement` times finer than the workspace (cost
    about refinement^2); `fmm_order` is the order of the fast-marching finite differences.
    """

    metric: Literal["eta", "gamma"] = "eta"
    refinement: int = Field(2, ge=1, le=8)
    fmm_order: Literal[1, 2] = 2


class ScenarioConfig(_Section):
    """A whole scenario file; see the module docstring."""

    name: str = Field("scenario", min_length=1)
    seed: int = Field(2016, ge=0)
    workspace: WorkspaceConfig
    base_station: BaseStationConfig
    radio: RadioConfig = RadioConfig()
    channel: ChannelConfig = ChannelConfig()
    planner: PlannerConfig = PlannerConfig()
    agent: AgentConfig | None = None
    agents: list[TeamAgentConfig] | None = None
    team: TeamConfig = TeamConfig()
    montecarlo: MonteCarloConfig = MonteCarloConfig()
    robot: RobotConfig = RobotConfig()
    geodesic: GeodesicConfig = GeodesicConfig()

    @field_validator("name")
    @classmethod
    def _safe_name(cls, name: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
            raise ValueError("use letters, digits, '.', '_' and '-' only")
        return name

    @model_validator(mode="after")
    def _agent_inside(self) -> ScenarioConfig:
        if (self.agent is None) == (self.agents is None):
            raise ValueError(
                "give exactly one of agent (one robot) and agents (a list of 2 or more robots)"
            )
        if self.agents is not None:
            antennas = self.base_station.antennas
            if not 2 <= len(self.agents) <= antennas:
                raise ValueError(
                    f"agents: {len(self.agents)} robots; a multi-robot scenario needs 2 to "
                    f"base_station.antennas = {antennas} robots (ZF serves at most n_T users)"
                )
            names = [name for name, _ in self.robots]
            if len(set(names)) != len(names):
                raise ValueError(f"agents: robot names must be unique, got {names}")
        width, height = self.workspace.size_m
        problems = []
        for label, agent in self.robot_fields:
            for field in ("start_m", "goal_m"):
                x, y = getattr(agent, field)
                if not (0 < x < width and 0 < y < height):
                    problems.append(
                        f"{label}.{field}: ({x:g}, {y:g}) lies outside the workspace "
                        f"[0, {width:g}] x [0, {height:g}] m"
                    )
            if math.dist(agent.start_m, agent.goal_m) < 2 * self.workspace.resolution_m:
                problems.append(
                    f"{label}.goal_m: the goal equals the start (closer than two grid cells); "
                    "move one of them"
                )
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def robot_fields(self) -> list[tuple[str, AgentConfig]]:
        """(field path, start/goal) of every robot: ``agent`` or ``agents[k]``."""
        if self.agents is None:
            return [("agent", self.agent)]
        return [(f"agents[{k}]", agent) for k, agent in enumerate(self.agents)]

    @property
    def robots(self) -> list[tuple[str, AgentConfig]]:
        """(name, start/goal) of every robot; the single ``agent`` is named ``robot1``."""
        if self.agents is None:
            return [("robot1", self.agent)]
        return [(agent.name or f"robot{k + 1}", agent) for k, agent in enumerate(self.agents)]

    @property
    def is_team(self) -> bool:
        """True for a multi-robot scenario (``agents:``)."""
        return self.agents is not None

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario (defaults filled in) as plain YAML-ready data.

        Channel options that the chosen model does not read are left out, so that the result
        is itself a valid scenario file.
        """
        unused = set() if self.channel.model == "winner2_a1" else set(WINNER_ONLY_FIELDS)
        if self.channel.path is None:
            unused.add("path")
        exclude: dict[str, Any] = {"channel": unused}
        exclude.update({"agents": True} if self.agents is None else {"agent": True})
        return self.model_dump(mode="json", exclude=exclude)


def default_config_path() -> Path:
    """The shipped default scenario (`configs/paper-cluttered.yaml`, also packaged)."""
    from importlib.resources import files

    return Path(str(files("hpfcan") / "data" / "paper-cluttered.yaml"))


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``2.5e9`` (no dot or exponent sign) as a float (YAML 1.2)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?|\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|[0-9][0-9_]*[eE][-+]?[0-9]+|\.inf|\.Inf|\.INF|\.nan|\.NaN|\.NAN)$"
    ),
    list("-+0123456789."),
)


def _format_validation_error(source: str, err: ValidationError) -> str:
    lines = [f"{source}: the scenario is not valid:"]
    for item in err.errors():
        loc = ".".join(
            str(part) if not isinstance(part, int) else f"[{part}]" for part in item["loc"]
        ).replace(".[", "[")
        # drop the discriminator tag pydantic inserts for tagged unions (e.g. "rectangle")
        loc = re.sub(r"\[(\d+)\]\.(rectangle|circle|polygon)", r"[\1]", loc)
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "extra_forbidden":
            message = "unknown field (check the spelling; see the documented scenario format)"
        elif item["type"] == "missing":
            message = "required field is missing"
        elif item["type"] == "union_tag_invalid":
            message = (
                f"unknown shape {item['input'].get('shape')!r}; use rectangle, circle or polygon"
            )
        elif item["type"] == "union_tag_not_found":
            message = "missing 'shape' (rectangle, circle or polygon)"
        for i, line in enumerate(message.splitlines()):
            if ":" in line and line.startswith(("agent.", "workspace.")) and not loc:
                lines.append(f"  {line}")
            elif i == 0:
                lines.append(f"  {loc or '(top level)'}: {line}")
            else:
                lines.append(f"  {line}")
    return "\n".join(lines)


def load_config_text(
    text: str, source: str = "<string>", seed: int | None = None, base_dir: Path | None = None
):
    """Parse and validate scenario YAML `text`; `seed` (if given) overrides the file's seed.

    A relative ``channel.path`` is resolved against `base_dir` (the scenario file's folder
    when called by :func:`load_config`) and must exist; without `base_dir` it is left as is.
    """
    if not text.strip():
        raise ConfigError(f"{source}: the file is empty; see configs/paper-cluttered.yaml")
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err)
        raise ConfigError(f"{source}: YAML syntax error{where}: {problem}") from None
    if data is None:
        raise ConfigError(f"{source}: the file holds no settings; see configs/paper-cluttered.yaml")
    return parse_config(data, source=source, seed=seed, base_dir=base_dir)


def parse_config(
    data: Any, source: str = "<dict>", seed: int | None = None, base_dir: Path | None = None
) -> ScenarioConfig:
    """Validate already-parsed scenario data (a mapping); errors as for :func:`load_config`."""
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the scenario must be a mapping of sections, got {type(data).__name__}"
        )
    if seed is not None:
        if seed < 0:
            raise ConfigError(f"--seed: must be a non-negative integer, got {seed}")
        data = {**data, "seed": seed}
    try:
        cfg = ScenarioConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_validation_error(source, err)) from None
    if base_dir is not None and cfg.channel.path is not None:
        cfg = cfg.model_copy(update={"channel": cfg.channel.with_base_dir(base_dir)})
        if not Path(cfg.channel.path).is_file():
            raise ConfigError(
                f"{source}: channel.path: {cfg.channel.path}: no such file (a relative path is "
                f"resolved against the scenario's folder {base_dir})"
            )
    return cfg


def load_config(path: str | Path | None = None, seed: int | None = None) -> ScenarioConfig:
    """Read and validate a scenario file (the shipped default when `path` is None)."""
    path = default_config_path() if path is None else Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a YAML scenario file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read the file ({err})") from None
    return load_config_text(text, source=str(path), seed=seed, base_dir=path.parent)
