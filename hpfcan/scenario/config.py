"""Scenario files: the YAML contract, its defaults and its validation.

A scenario is a YAML mapping with the sections below; `workspace`, `base_station` and `agent`
are required, every other section has the documented defaults. Unknown keys are errors, so a
typo never passes silently. All lengths are metres (`_m`), powers dBm, frequencies Hz.

`load_config(path)` turns every problem into one :class:`~hpfcan.errors.ConfigError` that
names the file and lists one ``section.field: message`` line per problem.

Nothing passes unchecked: values are validated strictly (no coercion of ``true`` or ``"5"``
to numbers, nor of ``2.0`` to a count), every number is bounded (the ``MAX_*`` and
``*_RANGE_*`` constants below, plus cross-field bounds on the work one path may cost), a key
given twice is an error (:class:`_Loader`), and only regular files of sane size are read
(:mod:`hpfcan.scenario.files`). Whether the grid fits this machine's memory is checked by
:mod:`hpfcan.study.resources`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from hpfcan.errors import ConfigError
from hpfcan.scenario.compose import (
    EXTENDS_KEY,
    Layers,
    apply_override,
    merge,
    parse_overrides,
    resolve_extends,
)
from hpfcan.scenario.files import check_input_file, read_input_text
from hpfcan.scenario.occupancy import load_map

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
    "CsiConfig",
    "CSI_METHODS",
    "MAX_CSI_MEASUREMENTS",
    "load_config",
    "load_config_text",
    "parse_config",
    "default_config_path",
    "MAX_GRID_CELLS",
    "ITU_MATERIAL_RANGES_GHZ",
    "SIONNA_ONLY_FIELDS",
]

#: Largest grid accepted (cells). Measured peak memory of the map-level work (workspace,
#: channel, both factored operators) is about 2.7 kB per cell at 1 M cells and 2.9 kB at
#: 2.56 M cells (the factor fill grows like ln(cells)), so 4 M cells need about 12 GB; whether
#: a grid fits on the machine at hand is checked by :mod:`hpfcan.study.resources`.
MAX_GRID_CELLS = 4_000_000
#: Longest side of a room [m] and largest |coordinate| of any point of a scenario [m].
MAX_SIDE_M = 10_000.0
MAX_COORDINATE_M = 100_000.0
#: Finest grid [m] (the cell count bounds it too; this keeps size / resolution finite).
MIN_RESOLUTION_M = 1e-4
#: Largest number of obstacle edges (a rectangle has 4, a circle counts 1): rasterising and
#: ray-testing costs edges x cells.
MAX_OBSTACLE_EDGES = 10_000
MAX_POLYGON_VERTICES = 1_000
#: Plausible carriers [Hz]: VHF (30 MHz) to the top of the EHF band (300 GHz).
FREQUENCY_RANGE_HZ = (30e6, 300e9)
#: Plausible transmit power [dBm]: 1 nW to 10 kW.
TX_POWER_RANGE_DBM = (-60.0, 70.0)
#: Plausible noise-plus-interference power [dBm]: thermal noise in 1 Hz is -174 dBm.
NOISE_POWER_RANGE_DBM = (-180.0, 30.0)
#: ITU-R P.2040 materials the ray tracer (``channel.model: sionna_rt``) knows, with the carrier
#: range [GHz] its permittivity and conductivity fits cover below 100 GHz (the recommendation's
#: table); a scenario's materials must cover its ``radio.frequency_hz``.
ITU_MATERIAL_RANGES_GHZ = {
    "concrete": (1.0, 100.0),
    "brick": (1.0, 40.0),
    "plasterboard": (1.0, 100.0),
    "wood": (0.001, 100.0),
    "glass": (0.1, 100.0),
    "ceiling_board": (1.0, 100.0),
    "chipboard": (1.0, 100.0),
    "plywood": (1.0, 40.0),
    "marble": (1.0, 60.0),
    "floorboard": (50.0, 100.0),
    "vinyl_tile": (1.0, 40.0),
    "carpet_tile": (1.0, 40.0),
    "metal": (1.0, 100.0),
    "very_dry_ground": (1.0, 10.0),
    "medium_dry_ground": (1.0, 10.0),
    "wet_ground": (1.0, 10.0),
}
#: Most rays per transmitting element of one ray-traced map.
MAX_RAYS = 1_000_000_000
#: Most interactions (reflections, refractions, diffractions) along one ray.
MAX_RAY_DEPTH = 10
#: Most streamline steps of one trace (max_path_factor x (width + height) / step_m).
MAX_TRACE_STEPS = 10_000_000
#: Most SNR samples of one path of the longest allowed length.
MAX_PATH_SAMPLES = 1_000_000
#: Most controller steps of one robot run (max_time_s / control period).
MAX_ROBOT_STEPS = 5_000_000
#: Most WINNER anchor drops of a spatially consistent map (about 0.5 ms each).
MAX_WINNER_ANCHORS = 100_000
#: Deepest YAML nesting read (a scenario needs 5: section, list, shape, point, number).
MAX_YAML_DEPTH = 32
#: Largest scenario file read [bytes] (the shipped ones are about 2 kB).
MAX_CONFIG_BYTES = 1_000_000
#: Largest channel map file accepted [bytes] (a 4 M cell, 64-antenna map is about 2 GB).
MAX_MAP_BYTES = 4_000_000_000
#: Most worker processes a study may ask for (more are capped to the cores and memory).
MAX_WORKERS = 1024
#: Largest seed (the seed is stored as a signed 64-bit integer in the result tables).
MAX_SEED = 2**63 - 1


def _as_tuple(value: Any) -> Any:
    """YAML gives lists (and numpy code arrays) where the schema has fixed-length tuples."""
    if isinstance(value, list):
        return tuple(value)
    if isinstance(value, np.ndarray):
        return tuple(value.tolist())
    return value


#: A coordinate [m]; any finite number of plausible size (the model config refuses NaN/inf).
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M)]
#: A point (x, y) [m], written as a two-element list in YAML.
Point = Annotated[tuple[Coordinate, Coordinate], BeforeValidator(_as_tuple)]
#: A length of at most the longest room side [m].
Length = Annotated[float, Field(gt=0, le=MAX_SIDE_M)]
#: A loss or gain in decibels.
LossDb = Annotated[float, Field(ge=0, le=200)]


def _known_material(name: Any) -> Any:
    """An ITU material name (:data:`ITU_MATERIAL_RANGES_GHZ`); the error lists the valid ones."""
    if isinstance(name, str) and name not in ITU_MATERIAL_RANGES_GHZ:
        raise ValueError(
            f"unknown material {name!r}; use one of {', '.join(ITU_MATERIAL_RANGES_GHZ)}"
        )
    return name


#: An ITU-R P.2040 material name, used by the ray tracer only.
Material = Annotated[str, AfterValidator(_known_material)]


class _Section(BaseModel):
    """Strict: no coercion (``true`` is no number, ``"5"`` no number, ``2.0`` no integer)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


class RectangleObstacle(_Section):
    """Axis-aligned rectangle ``min_m <= p <= max_m``; `loss_db` is its radio penetration loss.

    Every shape also has `height_m` (from the floor; None: up to the ceiling) and an ITU
    `material`, read by the ray tracer only (``channel.model: sionna_rt``), as `loss_db` is
    read by every other model only.
    """

    shape: Literal["rectangle"]
    min_m: Point
    max_m: Point
    loss_db: LossDb = 12.0
    height_m: Length | None = None
    material: Material = "concrete"

    @model_validator(mode="after")
    def _ordered(self) -> RectangleObstacle:
        if not (self.min_m[0] < self.max_m[0] and self.min_m[1] < self.max_m[1]):
            raise ValueError("min_m must be smaller than max_m in both x and y")
        return self

    @property
    def edges(self) -> int:
        """Number of straight edges."""
        return 4

    def has_inside(self, x: float, y: float) -> bool:
        """True when the point lies strictly inside (not on the boundary)."""
        return self.min_m[0] < x < self.max_m[0] and self.min_m[1] < y < self.max_m[1]


class CircleObstacle(_Section):
    """Disc of radius `radius_m` around `center_m`."""

    shape: Literal["circle"]
    center_m: Point
    radius_m: Length
    loss_db: LossDb = 12.0
    height_m: Length | None = None
    material: Material = "concrete"

    @property
    def edges(self) -> int:
        """A circle costs about one edge."""
        return 1

    def has_inside(self, x: float, y: float) -> bool:
        """True when the point lies strictly inside (not on the circle)."""
        return math.dist((x, y), self.center_m) < self.radius_m


class PolygonObstacle(_Section):
    """Simple polygon given by its vertices (either orientation, at least 3, non-zero area).

    Simple means: no repeated vertex, no zero area, and no two edges that cross, touch or
    overlap (apart from neighbours sharing their common vertex); see :func:`polygon_problem`.
    """

    shape: Literal["polygon"]
    vertices_m: list[Point] = Field(min_length=3, max_length=MAX_POLYGON_VERTICES)
    loss_db: LossDb = 12.0
    height_m: Length | None = None
    material: Material = "concrete"

    @model_validator(mode="after")
    def _simple(self) -> PolygonObstacle:
        problem = polygon_problem(np.asarray(self.vertices_m, dtype=float))
        if problem:
            raise ValueError(problem)
        return self

    @property
    def edges(self) -> int:
        """Number of straight edges."""
        return len(self.vertices_m)

    def has_inside(self, x: float, y: float) -> bool:
        """True when the point lies strictly inside (even-odd rule, boundary excluded)."""
        v = np.asarray(self.vertices_m, dtype=float)
        a, b = v, np.roll(v, -1, axis=0)
        d = b - a
        t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / (d**2).sum(1), 0, 1)
        gap = np.hypot(a[:, 0] + t * d[:, 0] - x, a[:, 1] + t * d[:, 1] - y)
        if gap.min() <= 1e-12 * max(1.0, np.abs(v).max()):
            return False
        straddles = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (y - a[:, 1]) * d[:, 0] / d[:, 1]
        return bool(np.count_nonzero(straddles & (x < x_cross)) % 2)


def polygon_problem(vertices: np.ndarray) -> str | None:
    """Why the closed polygon `vertices` (k, 2) is not simple, or None when it is.

    Checks, in order: repeated vertices; zero area (shoelace); two edges that cross or touch
    (orientation tests ``o = (b - a) x (c - a)`` on every pair of non-neighbouring edges). A
    spike (an edge folding back along its neighbour) always puts a vertex on a
    non-neighbouring edge, so the touch test finds it too.
    """
    k = len(vertices)
    seen: dict[tuple[float, float], int] = {}
    for i, vertex in enumerate(map(tuple, vertices)):
        if vertex in seen:
            return (
                f"vertices_m[{seen[vertex]}] and vertices_m[{i}] are the same point "
                f"({vertex[0]:g}, {vertex[1]:g}); remove the repeat"
            )
        seen[vertex] = i
    x, y = vertices[:, 0], vertices[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    scale = max(1.0, float(np.abs(vertices).max()))
    tol = 1e-12 * scale**2
    if area <= tol:
        return "the polygon has zero area (collinear or repeated vertices)"
    a, b = vertices, np.roll(vertices, -1, axis=0)
    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))  # the last edge neighbours the first
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    def on_segment(p, q, r):  # r within the bounding box of p-q (r collinear with p-q)
        return (
            (np.minimum(p[..., 0], q[..., 0]) - tol <= r[..., 0])
            & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]) + tol)
            & (np.minimum(p[..., 1], q[..., 1]) - tol <= r[..., 1])
            & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1]) + tol)
        )

    p1, q1, p2, q2 = a[i], b[i], a[j], b[j]
    o1, o2, o3, o4 = orient(p1, q1, p2), orient(p1, q1, q2), orient(p2, q2, p1), orient(p2, q2, q1)
    proper = (o1 * o2 < -(tol**2)) & (o3 * o4 < -(tol**2))
    touch = (
        ((np.abs(o1) <= tol) & on_segment(p1, q1, p2))
        | ((np.abs(o2) <= tol) & on_segment(p1, q1, q2))
        | ((np.abs(o3) <= tol) & on_segment(p2, q2, p1))
        | ((np.abs(o4) <= tol) & on_segment(p2, q2, q1))
    )
    bad = np.flatnonzero(proper | touch)
    if bad.size:
        e, f = int(i[bad[0]]), int(j[bad[0]])
        return (
            f"edges {e} (vertices {e}-{(e + 1) % k}) and {f} (vertices {f}-{(f + 1) % k}) "
            "cross or touch: the polygon must be simple; reorder or remove vertices"
        )
    return None


Obstacle = Annotated[
    RectangleObstacle | CircleObstacle | PolygonObstacle, Field(discriminator="shape")
]


def _map_losses(value: Any) -> float | dict[int, float]:
    """`map_loss_db`: one loss [dB] for every occupied cell, or a loss per grey level."""

    def loss(v: Any, what: str) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 200:
            raise ValueError(f"{what}: must be a loss in dB from 0 to 200, got {v!r}")
        return float(v)

    if not isinstance(value, dict):
        return loss(
            value, "one loss for every occupied cell ({grey level: loss} for one per level)"
        )
    if not value:
        raise ValueError("give one loss, or a loss for each occupied grey level")
    levels = {}
    for level, level_loss in value.items():
        if isinstance(level, bool) or not isinstance(level, int) or not 0 <= level <= 255:
            raise ValueError(f"grey level {level!r} must be an integer from 0 to 255")
        levels[level] = loss(level_loss, f"the loss of grey level {level}")
    return levels


#: Most planning cells per map cell side, or map cells per planning cell side.
MAX_MAP_REFINEMENT = 16


class WorkspaceConfig(_Section):
    """A rectangular room ``[0, size_x] x [0, size_y]`` rasterised at `resolution_m`.

    With `map` (a ROS map_server YAML, :mod:`hpfcan.scenario.occupancy`; a relative path is
    read from the folder of the file that sets it) the room is the map's extent and its
    occupied cells are obstacles of `map_loss_db` (one loss, or a loss per grey level of the
    image); unknown cells block the robot without attenuating. `size_m` may then be left out
    (it must match the map if given) and `resolution_m` defaults to the map's; a different
    planning grid must be a whole number of times finer or coarser
    (:data:`MAX_MAP_REFINEMENT` at most), so that every planning cell's blocked state is exact
    (:mod:`hpfcan.scenario.workspace`).
    `obstacles` are added on top of the map.

    `height_m` (floor to ceiling) and the ITU `material` of floor, ceiling and the four walls
    are read by the ray tracer only (``channel.model: sionna_rt``).
    """

    size_m: Annotated[tuple[Length, Length], BeforeValidator(_as_tuple)]
    resolution_m: float = Field(0.05, ge=MIN_RESOLUTION_M, le=MAX_SIDE_M)
    height_m: Length = 3.0
    material: Material = "concrete"
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=MAX_OBSTACLE_EDGES)
    map: str | None = Field(None, min_length=1, max_length=4096)
    map_loss_db: Annotated[float | dict[int, float], BeforeValidator(_map_losses)] = 12.0
    _occupancy: Any = PrivateAttr(None)

    @model_validator(mode="wrap")
    @classmethod
    def _read_map(cls, data: Any, handler, info: ValidationInfo) -> WorkspaceConfig:
        """Read `map` (relative to the context's ``map_dir``, the folder of the file that sets
        it, else ``base_dir``), fill the room from it."""
        if not isinstance(data, dict) or not isinstance(data.get("map"), str) or not data["map"]:
            workspace = handler(data)
            if "map_loss_db" in workspace.model_fields_set and workspace.map is None:
                raise ValueError("map_loss_db: only used with map (a map_server YAML)")
            return workspace
        context = info.context or {}
        base_dir = context.get("map_dir", context.get("base_dir"))
        path = Path(data["map"])
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        path = path.resolve()
        try:
            occupancy = load_map(path)
        except ConfigError as err:
            raise ValueError(f"map: {err}") from None
        width, height = occupancy.size_m
        data = {**data, "map": str(path)}
        given = data.get("size_m")
        if given is None:
            data["size_m"] = (width, height)
        elif not (
            isinstance(given, list | tuple)
            and len(given) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in given)
            and math.isclose(given[0], width, rel_tol=1e-9)
            and math.isclose(given[1], height, rel_tol=1e-9)
        ):
            raise ValueError(
                f"size_m: {given!r} differs from the extent of map {path}, "
                f"[{width:g}, {height:g}] m; leave size_m out to take the map's"
            )
        data.setdefault("resolution_m", occupancy.resolution_m)
        h = data["resolution_m"]
        if isinstance(h, int | float) and not isinstance(h, bool) and h > 0:
            ratio = max(h, occupancy.resolution_m) / min(h, occupancy.resolution_m)
            if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) > MAX_MAP_REFINEMENT:
                raise ValueError(
                    f"resolution_m: {h:g} m is not a whole number (at most "
                    f"{MAX_MAP_REFINEMENT}) of times finer or coarser than the resolution "
                    f"{occupancy.resolution_m:g} m of map {path}"
                )
        workspace = handler(data)
        try:
            occupancy.loss_db(workspace.map_loss_db)  # every occupied grey level has a loss
        except ConfigError as err:
            raise ValueError(f"map_loss_db: {err}") from None
        workspace._occupancy = occupancy
        return workspace

    @property
    def occupancy(self):
        """The :class:`~hpfcan.scenario.occupancy.OccupancyMap` of `map`, or None."""
        if self.map is not None and self._occupancy is None:
            self._occupancy = load_map(self.map)
        return self._occupancy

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
            finest = math.sqrt(self.size_m[0] * self.size_m[1] / MAX_GRID_CELLS)
            raise ValueError(
                f"resolution_m={self.resolution_m} gives {nx} x {ny} = {nx * ny:,} cells, "
                f"more than the {MAX_GRID_CELLS:,} that fit in memory (about 12 GB); use "
                f"resolution_m >= {finest:.3g}"
            )
        edges = sum(shape.edges for shape in self.obstacles)
        if edges > MAX_OBSTACLE_EDGES:
            raise ValueError(
                f"obstacles: {edges:,} edges in total, more than {MAX_OBSTACLE_EDGES:,} "
                "(rasterising costs edges x cells); simplify the shapes"
            )
        return self

    @property
    def shape_xy(self) -> tuple[int, int]:
        """Number of cells (nx, ny)."""
        return round(self.size_m[0] / self.resolution_m), round(self.size_m[1] / self.resolution_m)


class BaseStationConfig(_Section):
    """Uniform linear array of `antennas` elements along x, centred on `position_m`.

    The position must lie in the room (its walls included) and not inside an obstacle.
    """

    position_m: Point
    antennas: int = Field(4, ge=1, le=64)
    spacing_wavelengths: float = Field(0.5, gt=0, le=100)


class RadioConfig(_Section):
    """Link budget. SNR = tx_power_dbm + 10 log10 |h|^2 - noise_power_dbm (h for unit power).

    The defaults (0 dBm into a -70 dBm noise-plus-interference floor) put line-of-sight cells of
    the 10 m room at +10 to +30 dB and cells behind a 12 dB wall near or below 0 dB, so the
    shadows of heavy obstacles are real dead zones. Thermal noise alone over 20 MHz with a
    7 dB noise figure would be -94 dBm: the 24 dB margin stands for co-channel interference
    in a busy 2.4/2.5 GHz band. Values outside :data:`FREQUENCY_RANGE_HZ`,
    :data:`TX_POWER_RANGE_DBM` and :data:`NOISE_POWER_RANGE_DBM` are refused as implausible.
    """

    frequency_hz: float = Field(2.5e9, ge=FREQUENCY_RANGE_HZ[0], le=FREQUENCY_RANGE_HZ[1])
    tx_power_dbm: float = Field(0.0, ge=TX_POWER_RANGE_DBM[0], le=TX_POWER_RANGE_DBM[1])
    noise_power_dbm: float = Field(-70.0, ge=NOISE_POWER_RANGE_DBM[0], le=NOISE_POWER_RANGE_DBM[1])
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

#: `channel:` options that only the ``sionna_rt`` model reads.
SIONNA_ONLY_FIELDS = ("rays", "max_depth", "diffraction", "bs_height_m", "rx_height_m")

#: Models that read `channel.wall_rule` (Friis and outside maps hold no NLOS fit).
WALL_RULE_MODELS = ("log_distance", "winner2_a1")


class ChannelConfig(_Section):
    """Radio channel model.

    - ``free_space``: Friis path loss 20 log10(4 pi d f / c) plus the `loss_db` of every
      obstacle the straight BS-to-cell ray crosses (Friis holds no wall).
    - ``log_distance``: WINNER II A1 path loss, LOS ``18.7 log10 d + 46.8 + 20 log10(f/5 GHz)``,
      NLOS (the ray crosses an obstacle) ``36.8 log10 d + 43.8 + 20 log10(f/5 GHz)`` plus the
      wall term of `wall_rule`: ``a1`` (default) the `loss_db` of every crossed obstacle but
      the largest, which the NLOS fit already holds (A1's ``X_w (n_w - 1)``); ``every_wall``
      the `loss_db` of every crossed obstacle.

    - ``winner2_a1``: the WINNER II A1 model with small-scale fading
      (:mod:`hpfcan.radio.models.winner`,
      which documents every option below and its limits).
    - ``file``: a map from outside, read from `path` (:mod:`hpfcan.radio.models.file`): a
      ``channel.npz`` written by hpfcan or a CSV/parquet table ``x_m, y_m, snr_db`` with
      optional per-antenna columns ``h{s}_re, h{s}_im``. A relative `path` is resolved against
      the folder of the scenario file.
    - ``sionna_rt``: a ray-traced map of the room extruded to 3-D (Sionna RT, the optional
      extra ``hpfcan[sionna]``; :mod:`hpfcan.radio.models.sionna_rt`). Its options (an error
      with any other model): `rays` per BS element, `max_depth` interactions per ray,
      `diffraction` (edge diffraction on or off), the BS array height `bs_height_m` and the
      receiver height `rx_height_m` above the floor [m].

    `wall_rule` is read by ``log_distance`` and ``winner2_a1`` only (:mod:`hpfcan.radio.pathloss`
    says why the largest loss is the one the fit holds).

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

    model: Literal["free_space", "log_distance", "winner2_a1", "file", "sionna_rt"] = "log_distance"
    min_distance_m: float = Field(1.0, ge=1e-3, le=1000)
    los_mode: Literal["geometry", "probability"] = "geometry"
    consistency: Literal["spatial", "independent"] = "spatial"
    drop_spacing_m: float = Field(1.0, ge=0.01, le=MAX_SIDE_M)
    los_decorrelation_m: float = Field(10.0, ge=0.1, le=MAX_SIDE_M)
    plan_map: Literal["instantaneous", "local_mean"] = "local_mean"
    local_mean_radius_m: Length = 0.3
    wall_rule: Literal["a1", "every_wall"] = "a1"
    path: str | None = Field(None, min_length=1, max_length=4096)
    rays: int = Field(1_000_000, ge=1000, le=MAX_RAYS)
    max_depth: int = Field(3, ge=0, le=MAX_RAY_DEPTH)
    diffraction: bool = False
    bs_height_m: Length = 2.0
    rx_height_m: Length = 0.5

    @model_validator(mode="after")
    def _options_match_model(self) -> ChannelConfig:
        problems = []
        if self.model != "sionna_rt":
            stray = [name for name in SIONNA_ONLY_FIELDS if name in self.model_fields_set]
            if stray:
                problems.append(
                    f"{', '.join(stray)}: only used with model: sionna_rt (model is {self.model})"
                )
        if self.model != "winner2_a1":
            stray = [name for name in WINNER_ONLY_FIELDS if name in self.model_fields_set]
            if stray:
                problems.append(
                    f"{', '.join(stray)}: only used with model: winner2_a1 (model is {self.model})"
                )
        if self.model not in WALL_RULE_MODELS and "wall_rule" in self.model_fields_set:
            problems.append(
                f"wall_rule: only used with model: {' or '.join(WALL_RULE_MODELS)} "
                f"(model is {self.model})"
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
    below the floor conducts as if it were at the floor, so the planner cannot tell such cells
    apart: `hpfcan solve` reports their share and warns above 5 %). ``auto`` puts the floor
    60 dB below the best free cell of the planning map (the default's span on the shipped
    room, six decades of conductivity), or at the map's own minimum if that is higher:
    the conductivity matters only up to a scale, so a map shifted by a constant then plans
    the same. `plan_on` picks the SNR map the aware
    planner uses: the reference antenna (``snr``, as in the paper) or ZF beamforming (``snr_zf``).
    `step_m` (default resolution/4) is the streamline integration step; the trace stops within
    `goal_tolerance_m` (default 1.5 x resolution) of the goal. `inflation_m` (default
    ``robot.radius_m``) grows the obstacles and the room border for planning: the potentials
    are solved in the configuration space of a round body of that radius
    (:mod:`hpfcan.workspace`); the channel still sees the physical obstacles. `grid_error`
    plans each path again on a grid of twice the cell size and reports their Hausdorff
    distance (``grid_error_m``, :mod:`hpfcan.pipeline.grid_error`): ``auto`` (default) does it
    for `hpfcan solve` and not for `hpfcan montecarlo` (its cost), ``true`` / ``false`` for
    both.
    """

    dcz_threshold_db: float = Field(0.0, ge=-100, le=100)
    start_radius_m: Length = 0.1
    start_directions: int = Field(72, ge=4, le=3600)
    sample_spacing_m: Length = 0.05
    gamma_floor_db: Annotated[float, Field(ge=-200, le=100)] | Literal["auto"] = -30.0
    plan_on: Literal["snr", "snr_zf"] = "snr"
    step_m: Length | None = None
    goal_tolerance_m: Length | None = None
    max_path_factor: float = Field(20.0, gt=1, le=1000)
    inflation_m: float | None = Field(None, ge=0, le=MAX_SIDE_M)
    grid_error: bool | Literal["auto"] = "auto"

    @field_validator("grid_error", mode="wrap")
    @classmethod
    def _grid_error(cls, value, handler):
        try:
            return handler(value)
        except ValidationError:
            raise ValueError(
                f"{_as_yaml(value)}: give auto (on for hpfcan solve, off for hpfcan "
                "montecarlo), true or false"
            ) from None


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
    of the ``geodesic`` section, about 0.2 s a pair on the shipped room). Execution settings
    (they never change the numbers): `workers` parallel processes (``auto``: as many as pay
    for their start-up, :func:`hpfcan.study.resources.auto_workers`); `chunk_size` pairs per task
    and per saved chunk (at most; smaller when needed to give every worker four chunks);
    `backend` ``loky`` (local processes) or ``dask`` (a Dask cluster at `scheduler`, e.g.
    ``tcp://10.0.0.5:8786``, or a local one of `workers` processes when `scheduler` is not set).
    """

    trajectories: int = Field(4000, ge=1, le=1_000_000)
    workers: Annotated[int, Field(ge=1, le=MAX_WORKERS)] | Literal["auto"] = 2
    min_separation_m: float = Field(1.0, ge=0, le=2 * MAX_SIDE_M)
    chunk_size: int = Field(100, ge=1, le=100_000)
    backend: Literal["loky", "dask"] = "loky"
    scheduler: str | None = Field(None, min_length=1, max_length=2048)
    extra_methods: list[Literal["aware_robot", "geodesic"]] = Field(default_factory=list)

    @field_validator("workers", mode="wrap")
    @classmethod
    def _workers(cls, value, handler):
        try:
            return handler(value)
        except ValidationError:
            raise ValueError(
                f"{value!r}: give a whole number of processes from 1 to {MAX_WORKERS}, or auto"
            ) from None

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
    clearance; the planner grows the obstacles by ``planner.inflation_m``, which defaults to
    `radius_m`, so that its paths leave room for the body.
    `goal_tolerance_m` defaults to the planner's, `max_time_s` to the planner's longest path at
    full speed.
    """

    radius_m: float = Field(0.0, ge=0, le=MAX_SIDE_M)
    max_speed_m_s: float = Field(0.5, gt=0, le=100)
    max_accel_m_s2: float = Field(0.5, gt=0, le=1000)
    max_turn_rate_rad_s: float = Field(2.0, gt=0, le=1000)
    heading_gain_1_s: float = Field(4.0, gt=0, le=1e4)
    speed_gain_1_s: float = Field(2.0, gt=0, le=1e4)
    slow_radius_m: Length = 0.75
    bend_turn_fraction: float = Field(0.7, gt=0, lt=1)
    control_period_s: float = Field(0.02, ge=1e-6, le=10)
    goal_tolerance_m: Length | None = None
    max_time_s: float | None = Field(None, gt=0, le=1e7)

    def sampling_period_s(self, resolution_m: float) -> float:
        """Controller period: `control_period_s`, shortened to a quarter cell at full speed [s]."""
        return min(self.control_period_s, resolution_m / (4.0 * self.max_speed_m_s))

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
    """Optimal-Upsilon baseline (`hpfcan.planning.geodesic`).

    `metric` ``eta`` minimises ``integral ds / eta`` (the summary's ``upsilon``), ``gamma``
    minimises ``integral ds / gamma`` (``upsilon_gamma``), both on the SNR map the aware planner
    uses. The eikonal is solved on a grid `refinement` times finer than the workspace (cost
    about refinement^2); `fmm_order` is the order of the fast-marching finite differences.
    """

    metric: Literal["eta", "gamma"] = "eta"
    refinement: int = Field(2, ge=1, le=8)
    fmm_order: int = Field(2, ge=1, le=2)


#: Methods the ``csi`` section adds to `hpfcan solve` and `hpfcan montecarlo`.
CSI_METHODS = ("aware_predicted", "aware_cautious", "aware_online")
#: Most prior measurements a prediction takes (its kriging system is dense: N^2 x 8 bytes).
MAX_CSI_MEASUREMENTS = 4000


class CsiConfig(_Section):
    """Partial channel knowledge (:mod:`hpfcan.radio.prediction`, :mod:`hpfcan.methods.csi`).

    The planner knows `measurements` noisy SNR samples (std `noise_db` [dB]) placed by
    `layout`: ``random`` (distinct free cells of the planning region, uniform), ``grid`` (a
    square lattice over the region, the spacing chosen so that about `measurements` points
    fall on free cells) or ``along_path`` (equally spaced along the blind path from
    ``agent.start_m`` to ``agent.goal_m``: what a robot that drove that route once recorded).
    ``aware_cautious`` plans on ``mean - caution x std`` [dB]; ``aware_online`` measures along
    its own path every `measure_every_m` and re-predicts and re-plans every `replan_every_m`.
    `trend` says what the predictor knows of the site besides the BS position and the room:
    ``walls`` the obstacle shapes (its path-loss trend counts the obstacles the BS ray
    crosses), ``distance`` nothing more (the paper's log-distance trend alone).
    `methods` are the partial-CSI methods to run (default all three).
    """

    measurements: int = Field(ge=5, le=MAX_CSI_MEASUREMENTS)
    layout: Literal["random", "grid", "along_path"] = "random"
    noise_db: float = Field(0.0, ge=0, le=30)
    caution: float = Field(1.0, ge=0, le=10)
    measure_every_m: Length = 0.25
    replan_every_m: Length = 1.0
    trend: Literal["walls", "distance"] = "walls"
    methods: list[Literal["aware_predicted", "aware_cautious", "aware_online"]] = Field(
        default_factory=lambda: list(CSI_METHODS)
    )

    @field_validator("methods")
    @classmethod
    def _distinct(cls, methods: list[str]) -> list[str]:
        if len(set(methods)) != len(methods):
            raise ValueError("each partial-CSI method may be listed once")
        return methods

    @model_validator(mode="after")
    def _replan_after_measuring(self) -> CsiConfig:
        if self.replan_every_m < self.measure_every_m:
            raise ValueError(
                f"replan_every_m = {self.replan_every_m:g} m is shorter than measure_every_m = "
                f"{self.measure_every_m:g} m: a re-plan would see no new measurement"
            )
        return self


class ScenarioConfig(_Section):
    """A whole scenario file; see the module docstring."""

    name: str = Field("scenario", min_length=1, max_length=64)
    seed: int = Field(2016, ge=0, le=MAX_SEED)
    workspace: WorkspaceConfig
    base_station: BaseStationConfig
    radio: RadioConfig = RadioConfig()
    channel: ChannelConfig = ChannelConfig()
    planner: PlannerConfig = PlannerConfig()
    agent: AgentConfig | None = None
    agents: list[TeamAgentConfig] | None = None
    team: TeamConfig = TeamConfig()
    csi: CsiConfig | None = None
    montecarlo: MonteCarloConfig = MonteCarloConfig()
    robot: RobotConfig = RobotConfig()
    geodesic: GeodesicConfig = GeodesicConfig()
    _source: str = PrivateAttr("<scenario>")
    _overrides: tuple[str, ...] = PrivateAttr(())
    _bases: tuple[str, ...] = PrivateAttr(())

    @property
    def source(self) -> str:
        """Where the scenario came from (its file path), for error messages."""
        return self._source

    @property
    def overrides(self) -> tuple[str, ...]:
        """The command-line ``KEY=VALUE`` overrides laid over the file, verbatim."""
        return self._overrides

    @property
    def bases(self) -> tuple[str, ...]:
        """The files the scenario extends (``extends``, recursively), in merge order."""
        return self._bases

    def with_source(
        self, source: str, overrides: tuple[str, ...] = (), bases: tuple[str, ...] = ()
    ) -> ScenarioConfig:
        """This scenario, remembering `source` as its origin, its overrides and its bases."""
        copy = self.model_copy()
        copy._source = source
        copy._overrides = tuple(overrides)
        copy._bases = tuple(bases)
        return copy

    @field_validator("name")
    @classmethod
    def _safe_name(cls, name: str) -> str:
        if not re.fullmatch(r"[A-Za-z0-9_.\-]+", name):
            raise ValueError("use letters, digits, '.', '_' and '-' only")
        return name

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioConfig:
        problems = [
            *self._placement_problems(),
            *self._planner_problems(),
            *self._robot_problems(),
            *self._channel_problems(),
        ]
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def _placement_problems(self) -> list[str]:
        width, height = self.workspace.size_m
        room = f"[0, {width:g}] x [0, {height:g}] m"
        if (self.agent is None) == (self.agents is None):
            return ["give exactly one of agent (one robot) and agents (a list of 2 or more robots)"]
        problems = []
        if self.agents is not None:
            antennas = self.base_station.antennas
            if not 2 <= len(self.agents) <= antennas:
                problems.append(
                    f"agents: {len(self.agents)} robots; a multi-robot scenario needs 2 to "
                    f"base_station.antennas = {antennas} robots (ZF serves at most n_T users)"
                )
            names = [name for name, _ in self.robots]
            if len(set(names)) != len(names):
                problems.append(f"agents: robot names must be unique, got {names}")
        for label, agent in self.robot_fields:
            for field in ("start_m", "goal_m"):
                x, y = getattr(agent, field)
                if not (0 < x < width and 0 < y < height):
                    problems.append(
                        f"{label}.{field}: ({x:g}, {y:g}) lies outside the workspace {room}"
                    )
            if math.dist(agent.start_m, agent.goal_m) < 2 * self.workspace.resolution_m:
                problems.append(
                    f"{label}.goal_m: the goal equals the start (closer than two grid cells); "
                    "move one of them"
                )
        x, y = self.base_station.position_m
        if not (0 <= x <= width and 0 <= y <= height):
            problems.append(
                f"base_station.position_m: ({x:g}, {y:g}) lies outside the room {room}; "
                "put the base station inside it or on a wall"
            )
        occupancy = self.workspace.occupancy
        if occupancy is not None and _inside_blocked_cells(occupancy, x, y):
            problems.append(
                f"base_station.position_m: ({x:g}, {y:g}) lies inside occupied or unknown "
                f"cells of workspace.map ({self.workspace.map}); move it to free space"
            )
        for index, shape in enumerate(self.workspace.obstacles):
            if shape.has_inside(x, y):
                problems.append(
                    f"base_station.position_m: ({x:g}, {y:g}) lies inside obstacle "
                    f"workspace.obstacles[{index}] ({shape.shape}); move it to free space"
                )
        return problems

    def _planner_problems(self) -> list[str]:
        planner, h = self.planner, self.workspace.resolution_m
        width, height = self.workspace.size_m
        problems = []
        if planner.step_m is not None and planner.step_m > h:
            problems.append(
                f"planner.step_m: {planner.step_m:g} m is longer than a cell "
                f"(resolution_m = {h:g} m), so a step could jump over a wall; use at most {h:g}"
            )
        steps = self.max_path_length_m / self.streamline_step_m
        if steps > MAX_TRACE_STEPS:
            problems.append(
                f"planner.step_m: a trace may take up to {steps:.3g} steps (max_path_factor x "
                f"(width + height) / step_m), more than {MAX_TRACE_STEPS:,}; use step_m >= "
                f"{self.max_path_length_m / MAX_TRACE_STEPS:.3g} or a smaller max_path_factor"
            )
        samples = self.max_path_length_m / planner.sample_spacing_m
        if samples > MAX_PATH_SAMPLES:
            problems.append(
                f"planner.sample_spacing_m: the longest allowed path would get {samples:.3g} "
                f"samples, more than {MAX_PATH_SAMPLES:,}; use sample_spacing_m >= "
                f"{self.max_path_length_m / MAX_PATH_SAMPLES:.3g} or a smaller max_path_factor"
            )
        if 2 * planner.start_radius_m >= min(width, height):
            problems.append(
                f"planner.start_radius_m: {planner.start_radius_m:g} m does not fit in the "
                f"{width:g} x {height:g} m room; use less than {min(width, height) / 2:g}"
            )
        tolerances = {"planner": planner.goal_tolerance_m, "robot": self.robot.goal_tolerance_m}
        for section, tolerance in tolerances.items():
            if tolerance is not None and tolerance >= math.hypot(width, height):
                problems.append(
                    f"{section}.goal_tolerance_m: {tolerance:g} m is longer than the room's "
                    "diagonal; every trace would arrive at once"
                )
        return problems

    def _robot_problems(self) -> list[str]:
        robot = self.robot
        period = robot.sampling_period_s(self.workspace.resolution_m)
        steps = self.robot_max_time_s / period
        if steps > MAX_ROBOT_STEPS:
            which = "max_time_s" if robot.max_time_s is not None else "control_period_s"
            return [
                f"robot.{which}: a run may take up to {steps:.3g} control steps (max_time_s / "
                f"{period:.3g} s), more than {MAX_ROBOT_STEPS:,}; shorten robot.max_time_s or "
                "lengthen robot.control_period_s"
            ]
        return []

    def _channel_problems(self) -> list[str]:
        channel = self.channel
        if channel.model == "sionna_rt":
            return self._ray_tracing_problems()
        if channel.model != "winner2_a1":
            return []
        width, height = self.workspace.size_m
        problems = []
        if channel.consistency == "spatial":
            spacing = channel.drop_spacing_m
            anchors = (math.ceil((width + 0.5 * spacing) / spacing) + 1) * (
                math.ceil((height + 0.5 * spacing) / spacing) + 1
            )
            if anchors > MAX_WINNER_ANCHORS:
                problems.append(
                    f"channel.drop_spacing_m: {spacing:g} m needs {anchors:,} anchor drops, "
                    f"more than {MAX_WINNER_ANCHORS:,} (about 0.5 ms each); use a larger spacing"
                )
        if channel.plan_map == "local_mean" and 2 * channel.local_mean_radius_m > min(
            width, height
        ):
            problems.append(
                f"channel.local_mean_radius_m: {channel.local_mean_radius_m:g} m is more than "
                "half the smaller room side, so the mean is no longer local; use at most "
                f"{min(width, height) / 2:g}"
            )
        return problems

    def _ray_tracing_problems(self) -> list[str]:
        """Heights inside the room; every material's ITU fit covering the carrier."""
        room = self.workspace
        if room.map is not None:
            return [
                "workspace.map: the ray tracer (channel.model: sionna_rt) builds its scene from "
                "the obstacle shapes and cannot extrude a map_server raster; write the walls "
                "as obstacles or use another channel model"
            ]
        problems = [
            f"channel.{name}: {getattr(self.channel, name):g} m is not below the ceiling "
            f"(workspace.height_m = {room.height_m:g} m)"
            for name in ("bs_height_m", "rx_height_m")
            if getattr(self.channel, name) >= room.height_m
        ]
        problems += [
            f"workspace.obstacles[{i}].height_m: {shape.height_m:g} m is above the ceiling "
            f"(workspace.height_m = {room.height_m:g} m)"
            for i, shape in enumerate(room.obstacles)
            if shape.height_m is not None and shape.height_m > room.height_m
        ]
        f_ghz = self.radio.frequency_hz / 1e9
        used = [("workspace.material", room.material)] + [
            (f"workspace.obstacles[{i}].material", shape.material)
            for i, shape in enumerate(room.obstacles)
        ]
        for where, material in used:
            low, high = ITU_MATERIAL_RANGES_GHZ[material]
            if not low <= f_ghz <= high:
                problems.append(
                    f"{where}: the ITU fit of {material!r} covers {low:g} .. {high:g} GHz, not "
                    f"radio.frequency_hz = {f_ghz:g} GHz; pick another material"
                )
        return problems

    @property
    def streamline_step_m(self) -> float:
        """Streamline integration step [m]: `planner.step_m`, by default a quarter cell."""
        return self.planner.step_m or self.workspace.resolution_m / 4

    @property
    def max_path_length_m(self) -> float:
        """Longest trace before it stops as ``max_steps``: max_path_factor (width + height) [m]."""
        width, height = self.workspace.size_m
        return self.planner.max_path_factor * (width + height)

    @property
    def robot_max_time_s(self) -> float:
        """Longest robot run [s]: `robot.max_time_s`, by default the longest path at full speed."""
        return self.robot.max_time_s or self.max_path_length_m / self.robot.max_speed_m_s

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

    @property
    def inflation_m(self) -> float:
        """Radius the obstacles are grown by for planning: ``planner.inflation_m``, by default
        ``robot.radius_m`` [m]."""
        if self.planner.inflation_m is None:
            return self.robot.radius_m
        return self.planner.inflation_m

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario (defaults filled in) as plain YAML-ready data.

        Channel options that the chosen model does not read are left out, so that the result
        is itself a valid scenario file.
        """
        unused = set() if self.channel.model == "winner2_a1" else set(WINNER_ONLY_FIELDS)
        if self.channel.model != "sionna_rt":
            unused.update(SIONNA_ONLY_FIELDS)
        if self.channel.model not in WALL_RULE_MODELS:
            unused.add("wall_rule")
        if self.channel.path is None:
            unused.add("path")
        exclude: dict[str, Any] = {"channel": unused}
        if self.workspace.map is None:
            exclude["workspace"] = {"map", "map_loss_db"}
        exclude.update({"agents": True} if self.agents is None else {"agent": True})
        if self.csi is None:
            exclude["csi"] = True
        data = self.model_dump(mode="json", exclude=exclude)
        losses = data["workspace"].get("map_loss_db")
        if isinstance(losses, dict):  # JSON mode writes the grey levels as strings
            data["workspace"]["map_loss_db"] = {int(k): v for k, v in losses.items()}
        return data


def default_config_path() -> Path:
    """The shipped default scenario (`configs/paper-cluttered.yaml`, also packaged)."""
    from importlib.resources import files

    return Path(str(files("hpfcan") / "data" / "paper-cluttered.yaml"))


def _inside_blocked_cells(occupancy, x: float, y: float) -> bool:
    """True when every map cell whose closed box holds (x, y) [m] is blocked (not free)."""
    ny, nx = occupancy.shape
    u, v = x / occupancy.resolution_m, y / occupancy.resolution_m
    columns = {min(max(math.floor(u), 0), nx - 1), min(max(math.ceil(u) - 1, 0), nx - 1)}
    rows = {min(max(math.floor(v), 0), ny - 1), min(max(math.ceil(v) - 1, 0), ny - 1)}
    blocked = occupancy.blocked
    return all(blocked[iy, ix] for iy in rows for ix in columns)


class _Loader(yaml.SafeLoader):
    """SafeLoader for scenarios: YAML 1.2 floats, no duplicate keys, bounded nesting.

    ``2.5e9`` (no dot or exponent sign) is a float as in YAML 1.2; a key given twice in one
    mapping is an error (PyYAML would keep the last silently), and nesting deeper than
    :data:`MAX_YAML_DEPTH` is refused before it can exhaust the recursion limit.
    """

    def compose_node(self, parent, index):
        depth = getattr(self, "_depth", 0)
        if depth >= MAX_YAML_DEPTH:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"nesting deeper than {MAX_YAML_DEPTH} levels (a scenario needs at most 5)",
                self.peek_event().start_mark,
            )
        self._depth = depth + 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth = depth

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # `<<: *alias` merges are overridden on purpose
                key = self.construct_object(key_node, deep=True)
                try:
                    if key in first_line:
                        raise yaml.constructor.ConstructorError(
                            None,
                            None,
                            f"duplicate key {key!r} (first given at line {first_line[key]}); "
                            "keep one of them",
                            key_node.start_mark,
                        )
                    first_line[key] = key_node.start_mark.line + 1
                except TypeError:
                    continue  # an unhashable key: the base class reports it
        return super().construct_mapping(node, deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?|\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|[0-9][0-9_]*[eE][-+]?[0-9]+|\.inf|\.Inf|\.INF|\.nan|\.NaN|\.NAN)$"
    ),
    list("-+0123456789."),
)


def _as_yaml(value: Any) -> str:
    """A scalar as it would be written in the scenario file (true, "5", 2.5)."""
    return yaml.safe_dump(value, default_flow_style=True).removesuffix("\n...\n").strip()


def _origin_note(layers: Layers | None, path: Sequence[Any], source: str) -> str:
    """`` (from the command line (k=v))`` or `` (from base.yaml)`` when not set by `source`."""
    origin = layers.origin_of(path) if layers is not None else None
    return "" if origin is None or origin == source else f" (from {origin})"


def _line_key(line: str) -> tuple[str, ...]:
    """The dotted key a cross-field message starts with (``planner.step_m: ...``)."""
    head = line.split(":", 1)[0]
    return tuple(re.sub(r"\[\d+\]", "", head).split("."))


def _format_validation_error(
    source: str, err: ValidationError, layers: Layers | None = None
) -> str:
    lines = [f"{source}: the scenario is not valid:"]
    for item in err.errors():
        loc = ".".join(
            str(part) if not isinstance(part, int) else f"[{part}]" for part in item["loc"]
        ).replace(".[", "[")
        # drop the discriminator tag pydantic inserts for tagged unions (e.g. "rectangle")
        loc = re.sub(r"\[(\d+)\]\.(rectangle|circle|polygon)", r"[\1]", loc)
        path = [p for p in item["loc"] if p not in ("rectangle", "circle", "polygon")]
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
        elif item["type"].endswith("_type") and not isinstance(item["input"], dict | list):
            message += f", got {_as_yaml(item['input'])}"  # e.g. "seed: ... integer, got true"
        for i, line in enumerate(message.splitlines()):
            if not loc and line.split(".", 1)[0] in ScenarioConfig.model_fields:
                lines.append(f"  {line}{_origin_note(layers, _line_key(line), source)}")
            elif i == 0:
                note = _origin_note(layers, path, source)
                lines.append(f"  {loc or '(top level)'}: {line}{note}")
            else:
                lines.append(f"  {line}")
    return "\n".join(lines)


def _load_yaml(text: str, source: str) -> Any:
    """Scenario YAML `text` as data (:class:`_Loader`); every problem a ConfigError."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = err.problem or str(err)
        if isinstance(err, yaml.constructor.ConstructorError | yaml.composer.ComposerError):
            raise ConfigError(f"{source}: {where}{problem}") from None
        raise ConfigError(f"{source}: YAML syntax error at {where}{problem}") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{source}: YAML error: {err}") from None


def _scenario_mapping(text: str, source: str) -> dict[str, Any]:
    """The mapping of one scenario file's `text` (its ``extends`` not yet resolved)."""
    if not text.strip():
        raise ConfigError(f"{source}: the file is empty; see configs/paper-cluttered.yaml")
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(
            f"{source}: {len(text):,} characters, more than the {MAX_CONFIG_BYTES:,} a scenario "
            "may have; is it the right file?"
        )
    data = _load_yaml(text, source)
    if data is None:
        raise ConfigError(f"{source}: the file holds no settings; see configs/paper-cluttered.yaml")
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the scenario must be a mapping of sections, got {type(data).__name__}"
        )
    return data


def _read_scenario_file(path: Path) -> dict[str, Any]:
    return _scenario_mapping(read_input_text(path, MAX_CONFIG_BYTES), str(path))


def _override_value(text: str) -> Any:
    """A command-line value read as a YAML scalar, list or mapping (scenario rules)."""
    return _load_yaml(text, "value")


def _compose(
    data: dict[str, Any], source: str, base_dir: Path | None, overrides: Sequence[str]
) -> Layers:
    """`data` (of the file `source`) over its bases, with `overrides` on top."""
    if EXTENDS_KEY in data:
        if base_dir is None:
            raise ConfigError(
                f"{source}: extends needs the scenario's folder (load it from a file)"
            )
        path = Path(base_dir) / Path(source).name
        layers = resolve_extends(path, _read_scenario_file, data=data, label=source)
    else:
        layers = Layers()
        merge(layers, data, source)
        layers.files.append(source)
    for override in parse_overrides(overrides, _override_value):
        apply_override(layers, override)
    return layers


def load_config_text(
    text: str,
    source: str = "<string>",
    seed: int | None = None,
    base_dir: Path | None = None,
    overrides: Sequence[str] = (),
):
    """Parse and validate scenario YAML `text`; `seed` (if given) overrides the file's seed.

    ``extends`` and a relative ``channel.path`` are resolved against `base_dir` (the scenario
    file's folder when called by :func:`load_config`); `overrides` are ``KEY=VALUE`` strings
    laid over the result (:mod:`hpfcan.scenario.compose`).
    """
    layers = _compose(_scenario_mapping(text, source), source, base_dir, overrides)
    return parse_config(
        layers.data,
        source=source,
        seed=seed,
        base_dir=base_dir,
        layers=layers,
        overrides=overrides,
    )


def parse_config(
    data: Any,
    source: str = "<dict>",
    seed: int | None = None,
    base_dir: Path | None = None,
    layers: Layers | None = None,
    overrides: Sequence[str] = (),
) -> ScenarioConfig:
    """Validate already-parsed scenario data (a mapping); errors as for :func:`load_config`.

    The returned config remembers `source` (:attr:`ScenarioConfig.source`), so that later
    errors about its contents (e.g. a start inside an obstacle) can name the file. `layers`
    (from :mod:`hpfcan.scenario.compose`) tells which file or override set each key, for the
    error messages and the folder a relative path is resolved against.
    """
    if not isinstance(data, dict):
        raise ConfigError(
            f"{source}: the scenario must be a mapping of sections, got {type(data).__name__}"
        )
    if EXTENDS_KEY in data and layers is None:
        raise ConfigError(f"{source}: extends is resolved by load_config (it needs the file)")
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ConfigError(f"--seed: must be an integer from 0 to {MAX_SEED}, got {seed}")
        data = {**data, "seed": seed}
    try:
        context = None
        if base_dir is not None:
            map_dir = _folder_of(("workspace", "map"), layers, base_dir)
            context = {"base_dir": base_dir, "map_dir": map_dir}
        cfg = ScenarioConfig.model_validate(data, context=context)
    except ValidationError as err:
        raise ConfigError(_format_validation_error(source, err, layers)) from None
    path_dir = _folder_of(("channel", "path"), layers, base_dir)
    if path_dir is not None and cfg.channel.path is not None:
        cfg = cfg.model_copy(update={"channel": cfg.channel.with_base_dir(path_dir)})
        if not Path(cfg.channel.path).exists():
            raise ConfigError(
                f"{source}: channel.path: {cfg.channel.path}: no such file (a relative path is "
                f"resolved against the folder of the file that sets it, {path_dir})"
            )
    if cfg.channel.path is not None and Path(cfg.channel.path).exists():
        check_input_file(cfg.channel.path, MAX_MAP_BYTES, f"{source}: channel.path")
    files = tuple(layers.files[:-1]) if layers is not None else ()
    return cfg.with_source(source, overrides=tuple(overrides), bases=files)


def _folder_of(path: tuple[str, ...], layers: Layers | None, base_dir: Path | None) -> Path | None:
    """The folder a relative path at key `path` is resolved against: that of the file that set
    it (a base file's own folder), the working folder for a command-line value, else `base_dir`.
    """
    origin = layers.origin_of(path) if layers is not None else None
    if origin is None or base_dir is None:
        return base_dir
    if origin in layers.files[:-1]:
        return Path(origin).parent
    if origin != layers.files[-1]:
        return Path.cwd()  # a command-line override
    return base_dir


def load_config(
    path: str | Path | None = None, seed: int | None = None, overrides: Sequence[str] = ()
) -> ScenarioConfig:
    """Read and validate a scenario file (the shipped default when `path` is None).

    Its ``extends`` bases are merged under it and `overrides` (``KEY=VALUE``) over it, see
    :mod:`hpfcan.scenario.compose`. Only regular files of at most :data:`MAX_CONFIG_BYTES`
    are read (see :mod:`hpfcan.scenario.files`).
    """
    path = default_config_path() if path is None else Path(path)
    text = read_input_text(path, MAX_CONFIG_BYTES)
    return load_config_text(
        text, source=str(path), seed=seed, base_dir=path.parent, overrides=overrides
    )
