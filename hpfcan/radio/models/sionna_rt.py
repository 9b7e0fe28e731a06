"""Ray-traced channels (``channel: {model: sionna_rt}``): Sionna RT radio maps of the 3-D room.

The room of the scenario is extruded to 3-D by :mod:`.room_scene` (floor, ceiling, walls,
obstacles to their ``height_m``, an ITU material each) and handed to Sionna RT's radio map
solver (shooting and bouncing rays with Dr.Jit's LLVM backend on the CPU; the optional extra
``hpfcan[sionna]``). Each BS element s is its own isotropic, vertically polarised
transmitter at its place in the ULA of :mod:`hpfcan.radio.antenna`, at ``bs_height_m``; the
measurement plane is the planning grid itself (one radio-map cell per grid cell) at
``rx_height_m``. `rays` rays leave every element (Fibonacci lattice, then Monte-Carlo
sampling seeded from the scenario's seed), each followed for up to `max_depth`
interactions: specular reflection and refraction (each face a slab of its material, see
:mod:`.room_scene`), and edge diffraction with ``diffraction: true``.

What is a cell mean and what is exact:

- The solver returns, per element s and cell C, the path gain averaged over the cell,
  ``P_s(C) = (1/|C|) integral_C |h_s(p)|^2 dp`` (a Monte-Carlo estimate, incoherent: summed
  powers of the rays through the cell, no phase). ``snr_db`` (``P_0``), ``snr_zf_db``
  (``sum_s P_s``) and ``path_loss_db`` (``-10 log10 P_0``) are these local means. For one
  user the ZF gain of eq. 20 is ``||h||^2 = sum_s |h_s|^2``, so its cell mean needs only the
  per-antenna powers: ``snr_zf_db`` is the cell mean of the exact ZF gain, no cross term
  enters it.
- ``h`` has the magnitudes ``sqrt(P_s)`` and the phases of the direct ray from element s,
  ``exp(-j k |r_s - p|)`` (3-D distance): the magnitudes are the cell means, the phases an
  approximation (the multipath phases are not in a radio map). Everything that uses only
  ``|h_s|^2`` is therefore exact as a cell mean; what needs the cross terms ``h_s h_t^*``
  (several users' ZF in a team, a fixed precoder) is approximate.
- ``los`` and ``walls`` are the plan's geometry: obstacles at least as high as the higher
  antenna that the BS-to-cell segment crosses in plan (a lower obstacle may or may not cut
  the 3-D ray and is not counted). ``shadow_fading_db`` is 0 (nothing is drawn at random
  beyond the ray sampling) and ``near_field`` False (nothing is clipped).
- A cell that no ray reached (inside a solid, or deeper in shadow than `rays` can resolve:
  the estimate is a sum over the rays through the cell, so its noise falls like one over the
  square root of their number) takes the mean of the reached cells among the
  :data:`UNREACHED_WINDOW` x :data:`UNREACHED_WINDOW` around it (:func:`fill_unreached`).

Ray tracing is Monte-Carlo integration with float32 atomic sums, so two runs with the same
seed differ in the last bits (measured: 5e-7 relative), and so would two worker processes of
one study. :func:`cached_per_antenna_power` therefore keeps every map it traces in
``$HPFCAN_CACHE_DIR/sionna_rt/`` (default ``~/.cache/hpfcan``), keyed by the SHA-256 of
everything it depends on (room, BS, carrier, ray options, seed and the versions of sionna-rt,
mitsuba and drjit), under a file lock: the processes of one machine share the very same map,
traced once. A cache folder that cannot be written only costs that sharing.

The map is planned on as it is (``plan_map: instantaneous``) and read off along paths by
bilinear interpolation in dB (``sampling: bilinear``).

The backend: Dr.Jit compiles its kernels with LLVM >= 16 (with the LLVM 14 and 15 of
Debian bookworm the first radio map aborts the process, "Cannot select ... fmaximum"). When
``DRJIT_LIBLLVM_PATH`` is unset, :func:`load_sionna_rt` points it at the newest libLLVM of
version >= :data:`MIN_LLVM_MAJOR` in the system's library folders (Debian: ``apt-get
install libllvm19``); without one, or without the ``sionna-rt`` package, it raises
:class:`~hpfcan.errors.MissingDependencyError` saying what to install.
"""

from __future__ import annotations

import fcntl
import glob
import hashlib
import json
import os
import re
import tempfile
from importlib.metadata import version
from pathlib import Path

import numpy as np

from hpfcan.errors import MissingDependencyError
from hpfcan.radio.antenna import element_offsets_m, wavelength_m
from hpfcan.radio.channel import register_channel_model
from hpfcan.radio.models.room_scene import write_scene
from hpfcan.scenario.config import SIONNA_ONLY_FIELDS, ScenarioConfig
from hpfcan.scenario.geometry import crossed_by_rays
from hpfcan.scenario.workspace import Workspace

__all__ = [
    "BS_WALL_CLEARANCE_M",
    "cache_key",
    "cached_per_antenna_power",
    "exact_channel_at",
    "fill_unreached",
    "LLVM_SEARCH_PATTERNS",
    "MIN_LLVM_MAJOR",
    "SIONNA_STREAM",
    "find_libllvm",
    "load_sionna_rt",
    "per_antenna_power",
    "sionna_channel",
    "sionna_seed",
]

#: Oldest LLVM whose code generator handles every Dr.Jit kernel of Sionna RT.
MIN_LLVM_MAJOR = 16
#: Where :func:`find_libllvm` looks for ``libLLVM`` shared libraries.
LLVM_SEARCH_PATTERNS = (
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib/*-linux-gnu/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/lib/libLLVM*.so*",
)
#: Spawn key of the ray sampling's seed (``SeedSequence(seed, spawn_key=(SIONNA_STREAM,))``).
SIONNA_STREAM = 4
#: Side [cells] of the neighbourhood whose reached cells fill a cell no ray reached.
UNREACHED_WINDOW = 5
#: A BS on the room's wall is moved this far into the room [m] (the tracer needs the
#: transmitter off the wall's surface).
BS_WALL_CLEARANCE_M = 0.05

_INSTALL_HINT = (
    "install the optional extra with `pip install 'hpfcan[sionna]'` (see README, "
    "'Ray-traced channels')"
)


def find_libllvm() -> Path | None:
    """The newest ``libLLVM`` of major version >= :data:`MIN_LLVM_MAJOR`, or None."""
    best: tuple[int, Path] | None = None
    for pattern in LLVM_SEARCH_PATTERNS:
        for name in glob.glob(pattern):
            path = Path(name)
            match = re.search(r"libLLVM-?(\d+)|llvm-(\d+)/|libLLVM\.so\.(\d+)", name)
            if not match or not path.is_file():
                continue
            major = int(next(group for group in match.groups() if group))
            if major >= MIN_LLVM_MAJOR and (best is None or major > best[0]):
                best = (major, path)
    return None if best is None else best[1]


def load_sionna_rt():
    """Import and return ``sionna.rt``, after pointing Dr.Jit at a recent enough LLVM."""
    if not os.environ.get("DRJIT_LIBLLVM_PATH"):
        library = find_libllvm()
        if library is None:
            raise MissingDependencyError(
                f"channel.model: sionna_rt needs LLVM {MIN_LLVM_MAJOR} or newer for Dr.Jit, and "
                f"none was found in {', '.join(LLVM_SEARCH_PATTERNS)}; on Debian run "
                "`apt-get install libllvm19`, or set DRJIT_LIBLLVM_PATH to a libLLVM .so"
            )
        os.environ["DRJIT_LIBLLVM_PATH"] = str(library)
    try:
        import sionna.rt as rt
    except ImportError as err:
        raise MissingDependencyError(
            f"channel.model: sionna_rt needs the sionna-rt package ({err}); {_INSTALL_HINT}"
        ) from None
    except Exception as err:  # Dr.Jit refuses the library it was pointed at
        raise MissingDependencyError(
            f"channel.model: sionna_rt: Sionna RT could not start its LLVM backend "
            f"(DRJIT_LIBLLVM_PATH={os.environ['DRJIT_LIBLLVM_PATH']}): {err}"
        ) from None
    return rt


def sionna_seed(seed: int) -> int:
    """The ray sampler's seed (a non-negative 31-bit integer) drawn from the scenario seed."""
    state = np.random.SeedSequence(seed, spawn_key=(SIONNA_STREAM,)).generate_state(1)
    return int(state[0] & 0x7FFF_FFFF)


def element_positions_m(cfg: ScenarioConfig) -> np.ndarray:
    """Positions (n_T, 3) [m] of the BS elements in the room, kept off its walls."""
    bs = cfg.base_station
    width, depth = cfg.workspace.size_m
    offsets = element_offsets_m(bs.antennas, bs.spacing_wavelengths, cfg.radio.frequency_hz)
    x = np.clip(bs.position_m[0] + offsets, BS_WALL_CLEARANCE_M, width - BS_WALL_CLEARANCE_M)
    y = np.clip(bs.position_m[1], BS_WALL_CLEARANCE_M, depth - BS_WALL_CLEARANCE_M)
    return np.column_stack(
        [x, np.full(bs.antennas, y), np.full(bs.antennas, cfg.channel.bs_height_m)]
    )


def _scene(cfg: ScenarioConfig, rt):
    """The scenario's room as a Sionna RT scene with one isotropic transmitter per element."""
    with tempfile.TemporaryDirectory(prefix="hpfcan-scene-") as directory:
        scene = rt.load_scene(str(write_scene(cfg.workspace, Path(directory))))
    scene.frequency = cfg.radio.frequency_hz
    element = {"num_rows": 1, "num_cols": 1, "pattern": "iso", "polarization": "V"}
    scene.tx_array = rt.PlanarArray(**element)
    scene.rx_array = rt.PlanarArray(**element)
    for s, position in enumerate(element_positions_m(cfg)):
        scene.add(rt.Transmitter(name=f"bs-element-{s}", position=position.tolist()))
    return scene


def per_antenna_power(cfg: ScenarioConfig, ws: Workspace) -> np.ndarray:
    """Ray-traced cell-mean path gain ``P_s(C)`` (n_T, ny, nx) [linear] of every element."""
    rt = load_sionna_rt()
    channel = cfg.channel
    scene = _scene(cfg, rt)
    width, depth = ws.size_m
    radio_map = rt.RadioMapSolver()(
        scene,
        center=[width / 2, depth / 2, channel.rx_height_m],
        orientation=[0.0, 0.0, 0.0],
        size=[width, depth],
        cell_size=[ws.resolution_m, ws.resolution_m],
        samples_per_tx=channel.rays,
        max_depth=channel.max_depth,
        diffraction=channel.diffraction,
        seed=sionna_seed(cfg.seed),
    )
    power = np.asarray(radio_map.path_gain.numpy(), dtype=float)
    if power.shape != (cfg.base_station.antennas, *ws.shape):
        raise RuntimeError(
            f"the radio map has shape {power.shape}, not (n_T, ny, nx) = "
            f"({cfg.base_station.antennas}, {ws.shape[0]}, {ws.shape[1]})"
        )
    return power


def exact_channel_at(cfg: ScenarioConfig, xy_m: np.ndarray, batch: int = 500) -> np.ndarray:
    """Exact narrowband coefficients h (P, n_T) at points `xy_m` (P, 2) [m], at rx height.

    Sionna RT's path solver finds the individual paths (same `rays`, `max_depth`,
    `diffraction` and seed as the map); ``h_s = sum_i a_{s,i}``, the coefficients at the
    carrier (they hold the phase ``-2 pi f tau_i`` of each path). About 7 ms a point on two
    cores, so for checks and samples, not for whole grids.
    """
    rt = load_sionna_rt()
    channel = cfg.channel
    scene = _scene(cfg, rt)
    solver = rt.PathSolver()
    points = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    out = []
    for first in range(0, len(points), batch):
        chunk = points[first : first + batch]
        names = [f"rx-{i}" for i in range(len(chunk))]
        for name, (x, y) in zip(names, chunk, strict=True):
            scene.add(rt.Receiver(name=name, position=[float(x), float(y), channel.rx_height_m]))
        paths = solver(
            scene,
            max_depth=channel.max_depth,
            samples_per_src=channel.rays,
            diffraction=channel.diffraction,
            seed=sionna_seed(cfg.seed),
        )
        h = paths.cfr(frequencies=[0.0], normalize_delays=False, out_type="numpy")
        out.append(np.asarray(h, dtype=complex)[:, 0, :, 0, 0, 0])  # (points, n_T)
        for name in names:
            scene.remove(name)
    return np.concatenate(out).reshape(*np.shape(xy_m)[:-1], cfg.base_station.antennas)


def cache_key(cfg: ScenarioConfig) -> str:
    """SHA-256 of everything a ray-traced map depends on (module docstring)."""
    data = cfg.to_dict()
    inputs = {
        "workspace": data["workspace"],
        "base_station": data["base_station"],
        "frequency_hz": data["radio"]["frequency_hz"],
        "channel": {name: data["channel"][name] for name in SIONNA_ONLY_FIELDS},
        "seed": cfg.seed,
        "versions": {name: version(name) for name in ("sionna-rt", "mitsuba", "drjit")},
    }
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def cache_dir() -> Path:
    """``$HPFCAN_CACHE_DIR/sionna_rt``, by default under ``$XDG_CACHE_HOME`` or ``~/.cache``."""
    root = os.environ.get("HPFCAN_CACHE_DIR") or Path(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "hpfcan"
    )
    return Path(root) / "sionna_rt"


def cached_per_antenna_power(cfg: ScenarioConfig, ws: Workspace) -> np.ndarray:
    """:func:`per_antenna_power`, traced once per machine and then read from the cache."""
    load_sionna_rt()  # a missing backend fails the same way with or without a cached map
    key = cache_key(cfg)
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = open(folder / f"{key}.lock", "w")  # noqa: SIM115 - held until the map is there
    except OSError:
        return per_antenna_power(cfg, ws)
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        path = folder / f"{key}.npy"
        if path.is_file():
            try:
                power = np.load(path, allow_pickle=False)
                if power.shape == (cfg.base_station.antennas, *ws.shape):
                    return power
            except (OSError, ValueError):
                pass  # a damaged entry is traced again
        power = per_antenna_power(cfg, ws)
        try:
            partial = folder / f"{key}.{os.getpid()}.partial.npy"
            np.save(partial, power)
            os.replace(partial, path)
        except OSError:
            pass
        return power


def fill_unreached(power: np.ndarray, window: int = UNREACHED_WINDOW) -> np.ndarray:
    """`power` (n_T, ny, nx) with every cell no ray reached set to the mean of the reached
    cells in the `window` x `window` cells around it (the smallest reached power where none
    is)."""
    from scipy.ndimage import uniform_filter

    reached = power > 0
    if reached.all() or not reached.any():
        return power
    size = (1, window, window)
    total = uniform_filter(np.where(reached, power, 0.0), size=size, mode="constant")
    count = uniform_filter(reached.astype(float), size=size, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        local = np.where(count > 1e-9, total / count, power[reached].min())
    return np.where(reached, power, local)


def sionna_channel(cfg: ScenarioConfig, ws: Workspace) -> dict:
    """The ``sionna_rt`` entry of :data:`hpfcan.radio.channel.CHANNEL_MODELS` (registered
    below): the module docstring says which arrays are cell means."""
    power = fill_unreached(cached_per_antenna_power(cfg, ws))
    xx, yy = np.meshgrid(ws.x_m, ws.y_m)
    receiver = np.stack([xx, yy, np.full_like(xx, cfg.channel.rx_height_m)], axis=-1)
    elements = element_positions_m(cfg)
    distance = np.linalg.norm(receiver[..., None, :] - elements, axis=-1)  # (ny, nx, n_T)
    k = 2 * np.pi / wavelength_m(cfg.radio.frequency_hz)
    h = np.sqrt(np.moveaxis(power, 0, -1)) * np.exp(-1j * k * distance)
    higher = max(cfg.channel.bs_height_m, cfg.channel.rx_height_m)
    walls = np.zeros(ws.shape, dtype=np.int32)
    for shape in cfg.workspace.obstacles:
        if shape.height_m is None or shape.height_m >= higher:
            walls += crossed_by_rays(shape, cfg.base_station.position_m, xx, yy)
    return {
        "h": h,
        "path_loss_db": -10 * np.log10(power[0]),
        "shadow_fading_db": np.zeros(ws.shape),
        "los": walls == 0,
        "walls": walls,
        "near_field": np.zeros(ws.shape, dtype=bool),
    }


register_channel_model("sionna_rt", sionna_channel)
