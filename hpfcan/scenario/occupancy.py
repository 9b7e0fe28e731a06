"""Robot occupancy maps in the ROS ``map_server`` format (``workspace: {map: floor.yaml}``).

The map is a YAML file with the fields of ``map_server`` (ROS 1 and Nav2 alike):

- ``image``: the raster, a PGM or PNG file, a relative path read from the YAML's folder;
  row 0 of the image is the *top* of the map (the largest y), column 0 its left edge;
- ``resolution``: the side of one pixel [m];
- ``origin`` ``[x, y, yaw]``: the pose of the lower-left pixel's corner in the map frame
  [m, m, rad]; hpfcan takes no rotated maps (yaw must be 0);
- ``negate`` (0/1 or a boolean), ``occupied_thresh``, ``free_thresh`` (in [0, 1], free <
  occupied), and optionally ``mode``: ``trinary`` (default), ``scale`` or ``raw``.

Each pixel is classified as Nav2's ``map_io`` does. Its brightness is the mean of its colour
channels, ``shade = mean(R, G, B) / 255`` (a grey pixel has R = G = B); in ``trinary`` mode a
pixel with an alpha channel averages the alpha in too, ``shade = mean(R, G, B, A) / 255``
(opaque = 255). The occupancy probability is ``p = 1 - shade`` (``p = shade`` with ``negate``),
and

- ``trinary``: occupied when ``p > occupied_thresh``, free when ``p < free_thresh``, unknown
  otherwise;
- ``scale``: unknown when the pixel is not fully opaque (alpha < 255), else as ``trinary``;
  the cells in between, which ``map_server`` publishes as 1..99 % occupied, are *uncertain*;
- ``raw``: the value ``v = round(255 shade)`` (``negate`` ignored) is the occupancy in
  percent: 0..100 is known, anything else unknown; occupied when ``v / 100 >
  occupied_thresh``, free when ``v / 100 < free_thresh``, uncertain otherwise.

hpfcan's reading (:class:`OccupancyMap`): occupied cells are obstacles (they block the robot
and attenuate the radio signal by their ``loss_db``); unknown and uncertain cells block the
robot but do not attenuate (nothing is known to be there). The room is the map's extent,
``[0, width_px x resolution] x [0, height_px x resolution]`` in scenario coordinates: the
scenario's points are given relative to the map's lower-left corner, so a point (x, y) of the
map frame is ``(x - origin_x, y - origin_y)`` in the scenario (:meth:`OccupancyMap.to_room`).
Arrays are indexed ``[iy, ix]`` with iy = 0 at the bottom, like every grid of hpfcan (the
image is flipped on reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from hpfcan.errors import ConfigError
from hpfcan.scenario.files import check_input_file, read_input_text

__all__ = ["MAP_MODES", "MAX_IMAGE_BYTES", "MAX_MAP_YAML_BYTES", "OccupancyMap", "load_map"]

#: ``mode`` values of map_server.
MAP_MODES = ("trinary", "scale", "raw")
#: Largest map YAML read [bytes] (map_server's are a few hundred bytes).
MAX_MAP_YAML_BYTES = 100_000
#: Largest image read [bytes] (a 4 M pixel RGBA PNG is at most about 16 MB).
MAX_IMAGE_BYTES = 200_000_000
#: Most pixels an image may have (the largest hpfcan grid, :data:`MAX_GRID_CELLS` of config).
MAX_IMAGE_PIXELS = 4_000_000
_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A map_server map read by :func:`load_map`; see the module docstring.

    Attributes
    ----------
    path : str
        The map's YAML file.
    image_path : str
        Its image.
    resolution_m : float
        Pixel side [m].
    origin_m : (float, float)
        Map-frame position of the lower-left corner [m].
    mode : str
        ``trinary``, ``scale`` or ``raw``.
    occupied : (ny, nx) bool ndarray
        Occupied cells (obstacles), row 0 at the bottom.
    unknown : (ny, nx) bool ndarray
        Cells neither free nor occupied (unknown or uncertain): blocked, no radio loss.
    grey : (ny, nx) uint8 ndarray
        ``round(255 shade)`` of each pixel (the grey level ``map_loss_db`` may be keyed by).
    """

    path: str
    image_path: str
    resolution_m: float
    origin_m: tuple[float, float]
    mode: str
    occupied: np.ndarray
    unknown: np.ndarray
    grey: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """Raster shape (ny, nx)."""
        return self.occupied.shape

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (width, height) [m]."""
        ny, nx = self.shape
        return nx * self.resolution_m, ny * self.resolution_m

    @property
    def blocked(self) -> np.ndarray:
        """Cells the robot may not enter: occupied or not known to be free (ny, nx)."""
        return self.occupied | self.unknown

    def to_room(self, xy_map_m) -> np.ndarray:
        """Scenario coordinates of map-frame points (..., 2) [m]: ``xy - origin``."""
        return np.asarray(xy_map_m, dtype=float) - np.asarray(self.origin_m)

    def loss_db(self, map_loss_db: float | dict[int, float]) -> np.ndarray:
        """Radio loss [dB] of every cell (ny, nx): `map_loss_db` (one value, or one per grey
        level of the occupied cells) where occupied, 0 elsewhere."""
        if not isinstance(map_loss_db, dict):
            return np.where(self.occupied, float(map_loss_db), 0.0)
        table = np.full(256, np.nan)
        for level, loss in map_loss_db.items():
            table[int(level)] = float(loss)
        losses = np.where(self.occupied, table[self.grey], 0.0)
        missing = np.unique(self.grey[self.occupied & np.isnan(losses)])
        if missing.size:
            raise ConfigError(
                f"{self.path}: occupied cells have the grey level(s) "
                f"{', '.join(str(int(v)) for v in missing[:10])} that workspace.map_loss_db "
                "does not list; give a loss for every occupied grey level"
            )
        return losses


def _number(doc: dict, key: str, where: str) -> float:
    value = doc[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where}: {key}: must be a finite number, got {value!r}")
    return float(value)


def _read_yaml(path: Path) -> dict:
    text = read_input_text(path, MAX_MAP_YAML_BYTES)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not a readable YAML map file ({err})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a map_server YAML must be a mapping of fields")
    unknown = sorted(str(key) for key in doc if key not in _FIELDS)
    if unknown:
        raise ConfigError(
            f"{path}: {', '.join(unknown)}: unknown field(s); a map_server map has "
            f"{', '.join(_FIELDS)}"
        )
    missing = [key for key in _REQUIRED if key not in doc]
    if missing:
        raise ConfigError(f"{path}: {', '.join(missing)}: required field(s) missing")
    return doc


def _read_image(path: Path, where: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Colour channels (ny, nx, c) as float and alpha (ny, nx) or None, row 0 the image top."""
    from PIL import Image, UnidentifiedImageError

    check_input_file(path, MAX_IMAGE_BYTES, f"{where}: image")
    try:
        with Image.open(path) as image:
            width, height = image.size
            if width * height > MAX_IMAGE_PIXELS:
                raise ConfigError(
                    f"{where}: image: {path} has {width} x {height} pixels, more than the "
                    f"{MAX_IMAGE_PIXELS:,} hpfcan accepts"
                )
            if image.format not in ("PNG", "PPM"):
                raise ConfigError(
                    f"{where}: image: {path} is {image.format}, not a PGM or PNG image"
                )
            mode = image.mode
            if mode in ("I;16", "I;16B", "I"):
                raise ConfigError(
                    f"{where}: image: {path} has 16-bit pixels; map_server maps have 8 bits"
                )
            has_alpha = mode in ("LA", "RGBA", "PA") or "transparency" in image.info
            rgba = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=float)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as err:
        raise ConfigError(f"{where}: image: {path}: cannot read it as an image ({err})") from None
    if has_alpha:
        return rgba[..., :3], rgba[..., 3]
    return rgba, None


def load_map(path: str | Path) -> OccupancyMap:
    """Read and classify a map_server map; every problem is a ConfigError naming the file and
    the field."""
    path = Path(path)
    where = str(path)
    doc = _read_yaml(path)
    resolution = _number(doc, "resolution", where)
    if not 1e-4 <= resolution <= 1000:
        raise ConfigError(f"{where}: resolution: {resolution:g} m is not in [0.0001, 1000]")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise ConfigError(f"{where}: origin: must be [x, y, yaw], got {origin!r}")
    origin_xyz = [_number({"origin": v}, "origin", where) for v in origin]
    if origin_xyz[2] != 0:
        raise ConfigError(
            f"{where}: origin: yaw {origin_xyz[2]:g} rad; hpfcan reads unrotated maps only "
            "(rotate the image and set yaw 0)"
        )
    thresholds = {key: _number(doc, key, where) for key in ("occupied_thresh", "free_thresh")}
    for key, value in thresholds.items():
        if not 0 <= value <= 1:
            raise ConfigError(f"{where}: {key}: {value:g} is not in [0, 1]")
    occupied_thresh, free_thresh = thresholds["occupied_thresh"], thresholds["free_thresh"]
    if free_thresh >= occupied_thresh:
        raise ConfigError(
            f"{where}: free_thresh: {free_thresh:g} must be smaller than occupied_thresh "
            f"{occupied_thresh:g}"
        )
    negate = doc.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise ConfigError(f"{where}: negate: must be 0, 1, true or false, got {negate!r}")
    mode = doc.get("mode", "trinary")
    if mode not in MAP_MODES:
        raise ConfigError(f"{where}: mode: {mode!r}; use one of {', '.join(MAP_MODES)}")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise ConfigError(f"{where}: image: must be the file name of a PGM or PNG image")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    colour, alpha = _read_image(image_path, where)
    channels = colour if alpha is None or mode != "trinary" else np.dstack([colour, alpha])
    shade = channels.mean(axis=2) / 255.0
    grey = np.rint(shade * 255.0)
    if mode == "raw":
        known = grey <= 100
        p = grey / 100.0
    else:
        known = (
            np.ones(shade.shape, dtype=bool)
            if mode == "trinary" or alpha is None
            else (alpha == 255)
        )
        p = shade if negate else 1.0 - shade
    occupied = known & (p > occupied_thresh)
    free = known & (p < free_thresh)
    flip = np.s_[::-1, :]  # image row 0 is the top; hpfcan's iy = 0 is the bottom
    return OccupancyMap(
        path=where,
        image_path=str(image_path),
        resolution_m=resolution,
        origin_m=(origin_xyz[0], origin_xyz[1]),
        mode=mode,
        occupied=np.ascontiguousarray(occupied[flip]),
        unknown=np.ascontiguousarray((~occupied & ~free)[flip]),
        grey=np.ascontiguousarray(grey[flip].astype(np.uint8)),
    )
