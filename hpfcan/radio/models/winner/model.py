"""The WINNER II A1 channel over a workspace (``channel: {model: winner2_a1}``).

Implements WINNER II A1 (`docs/channel-models.md`) for a BS with a half-wavelength ULA of n_T
isotropic elements and a single-antenna robot, narrowband at the scenario frequency. The drop
itself (Steps 4-11) is :mod:`hpfcan.radio.models.winner.drop`; this module places drops over the
room.

Per cell (or any point p), as in WINNER II:

- **LOS/NLOS** (``los_mode``). ``geometry`` (default): NLOS when the segment from the BS
  array centre to p crosses an obstacle. ``probability``: the A1 P_LOS(d) of
  :func:`hpfcan.radio.models.winner.tables.los_probability`, drawn from a spatially
  correlated uniform
  (a Gaussian copula with correlation exp(-d / los_decorrelation_m); default 10 m, the 3GPP
  TR 38.901 InH value, as WINNER II gives no LOS-state correlation) or, with
  ``consistency: independent``, independently per cell as in the WINNER code.
- **Path loss** ``PL = A log10 d + B + C log10(f / 5 GHz) + X``, A1 LOS (18.7, 46.8, 20) and
  NLOS corridor-to-room (36.8, 43.8, 20). The wall term X is the table's ``X_w (n_w - 1)``
  with the scenario's own per-obstacle losses: the `loss_db` of every obstacle the BS-p
  segment crosses except the largest, which the NLOS fit holds (``wall_rule: a1``, the same
  rule as ``log_distance``; :mod:`hpfcan.radio.pathloss` says why the largest);
  ``wall_rule: every_wall`` adds them all. A cell drawn LOS in ``probability`` mode has
  X = 0. **Near field**: A1 is fitted for 3 m < d < 100 m. Closer cells are flagged
  ``near_field`` and their distance is clipped to ``min_distance_m`` (default 1 m; the LOS
  fit gives 40.8 dB at 1 m against 40.4 dB free-space loss), and the NLOS loss is never taken
  below the LOS loss (it would be below 1.47 m).
- **Shadow fading and LSPs**: DS, ASD, ASA, SF and K from unit Gaussian fields with the
  Euclidean exponential auto-correlation at the tabulated decorrelation distances
  (:mod:`hpfcan.radio.models.winner.random_field`), mixed by the symmetric square root of the
  table's
  cross-correlation matrix; one set of fields per condition, as WINNER handles LOS and NLOS
  links separately. The shadow fading is a gain: ``E|h_s|^2 = 10^((-PL + SF) / 10)``. As in
  the WINNER code (each layer filtered, then mixed), parameter i then has the auto-correlation
  ``sum_l (A^(1/2))_il^2 exp(-d / lambda_l)``, close to exp(-d / lambda_i): for the LOS SF at
  its 6 m decorrelation distance 0.361 instead of 1/e = 0.368.

Small-scale fading, ``consistency``:

- ``spatial`` (default, an extension beyond WINNER II, its sec. 6 option (b)): drops are
  anchored on a square lattice of spacing ``drop_spacing_m`` (default 1 m, half the smallest
  A1 decorrelation distance), offset by half a spacing so that no anchor sits on a wall-mounted
  BS; one drop per anchor and condition, with the LSPs of the fields at the anchor and the
  LOS bearing of the anchor. The scattered part at p is the WINNER displacement form of each
  nearby drop, ``S_a(p) = sum_r G_r exp(j k (p - p_a).u(AoA_r))``, cross-faded between the
  four surrounding anchors with amplitude weights ``b_i(x) b_j(y)``, where
  ``b = cos(pi/2 s(t))`` and ``sin(pi/2 s(t))`` with the smoothstep ``s(t) = 3t^2 - 2t^3`` of the
  fractional position t: the weights' squares sum to 1, so the mean power is preserved
  exactly, and h(p) is continuously differentiable inside each condition. The LOS ray is
  recomputed at every point from the geometry, ``exp(j (Phi_LOS - k d(p))) a(theta_BS(p))``
  (one Phi_LOS per map), with the K-factor of the field at p; PL and SF are per point.
  Limits: inside a drop the clusters are plane waves with frozen angles (valid over
  distances well below the decorrelation distances, hence the 1 m default); the cross-fade
  mixes two drops' statistics over one spacing; LOS/NLOS boundaries (shadow edges) are sharp,
  without diffraction, so h jumps there, as the path loss does in every geometric model.
- ``independent``: WINNER-native, one independent drop per grid cell evaluated at its centre
  (dr = 0), with the LSPs of the correlated fields at the cell. The fading is spatially white
  between cells; along a path the SNR is that of the cell the point lies in.

What the planner plans on, ``plan_map``:

- ``local_mean`` (default): the instantaneous power averaged over a disc of radius
  ``local_mean_radius_m`` (default 0.3 m, about 2.5 lambda: some 80 independent fading
  samples, a 0.5 dB estimation spread). Only the small-scale part is averaged,
  ``G_mean(p) = G_ls(p) <|h|^2 / G_ls>_disc`` with ``G_ls = 10^((-PL + SF) / 10)``, so shadow
  edges stay sharp; any grid resolving the disc will do.
- ``instantaneous`` (as in the paper): the SNR of the realised channel at each cell. At
  2.5 GHz the power pattern varies over lambda/4 = 3 cm; a grid coarser than lambda/4 aliases
  it, and a :class:`ChannelAliasingWarning` is issued (spatial mode).

Why the local mean is the default: a path cannot be held to within a centimetre of a fading
peak, and the harmonic potential on a conductivity that swings by 30-40 dB over 3 cm is so
rough that the streamline tracer of :mod:`hpfcan.planning.trajectory` stops as ``blocked``
against an obstacle for several seeds of the paper's room, while it reaches the goal on the
local mean.
Either way the SNR *along a path* (spatial mode) is evaluated exactly from h at the path's
points (:meth:`WinnerA1Field.channel_at`), never interpolated in dB: the evaluated
trajectories see the full instantaneous fading.

Reproducibility: every draw comes from ``SeedSequence(seed, spawn_key=(STREAM, ...))`` keyed
by what it is for (a field layer, an anchor, a grid row), so the map and h(p) at any point do
not depend on evaluation order, batching or the number of workers, and the fields and drops
do not depend on the grid resolution.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from hpfcan.radio.antenna import steering_vector, wavelength_m
from hpfcan.radio.beamforming import gain_to_snr_db, reference_gain, zf_gain
from hpfcan.radio.channel import register_channel_model
from hpfcan.radio.models.winner.drop import (
    LargeScale,
    bearing_deg,
    blended_scatter_sum,
    draw_small_scale,
    lsp_from_normals,
    scatter_at_origin,
    scatter_weights,
    unit_vector,
)
from hpfcan.radio.models.winner.random_field import LatticeField, draw_exponential_field
from hpfcan.radio.models.winner.tables import A1_TABLES, A1Table, los_probability
from hpfcan.radio.pathloss import (
    A1_MIN_VALID_DISTANCE_M,
    wall_crossings,
    winner_a1_path_loss_db,
)
from hpfcan.scenario.config import ScenarioConfig

__all__ = [
    "ChannelAliasingWarning",
    "WinnerA1Field",
    "PointLargeScale",
    "build_winner_field",
    "winner_a1_channel",
    "local_mean_snr_db",
    "STREAM",
]

#: First spawn-key element of every WINNER stream ("WIN2"), apart from other users of the seed.
STREAM = 0x57494E32
_FIELD, _LOS_FIELD, _DROP, _LOS_PHASE, _ROW = 1, 2, 3, 4, 5
CONDITIONS = ("los", "nlos")
#: Anchors closer than this to the BS take the bearing of the room centre (no direction).
_ANCHOR_AT_BS_M = 1e-9


class ChannelAliasingWarning(UserWarning):
    """The grid is too coarse for the small-scale fading it is asked to represent."""


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAM, *key)))


@dataclass(frozen=True, eq=False)
class PointLargeScale:
    """Large-scale state at P points (arrays of shape (P,) or the points' shape).

    ``lsp`` holds, per condition, the LSPs the fields give at the points (flattened).
    """

    distance_m: np.ndarray
    los: np.ndarray
    walls: np.ndarray
    path_loss_db: np.ndarray
    shadow_fading_db: np.ndarray
    k_linear: np.ndarray
    near_field: np.ndarray
    lsp: dict[str, LargeScale]

    @property
    def gain(self) -> np.ndarray:
        """Large-scale power gain ``10^((-PL + SF)/10)``."""
        return 10.0 ** ((-self.path_loss_db + self.shadow_fading_db) / 10.0)


@dataclass(frozen=True, eq=False)
class _ConditionFields:
    """The five (four in NLOS) unit fields of one condition."""

    table: A1Table
    layers: tuple[LatticeField | None, ...]

    def lsp_at(self, x: np.ndarray, y: np.ndarray) -> LargeScale:
        xi = np.zeros((np.size(x), 5))
        for index, layer in enumerate(self.layers):
            if layer is not None:
                xi[:, index] = layer.at(np.ravel(x), np.ravel(y))
        return lsp_from_normals(self.table, xi)


def _blend(coord: np.ndarray, origin: float, spacing: float, count: int):
    """Anchor index i (lower neighbour) and the amplitude weights of anchors i and i + 1."""
    f = (np.asarray(coord, dtype=float) - origin) / spacing
    i0 = np.clip(np.floor(f).astype(int), 0, count - 2)
    t = np.clip(f - i0, 0.0, 1.0)
    smooth = t * t * (3.0 - 2.0 * t)
    return i0, np.cos(0.5 * np.pi * smooth), np.sin(0.5 * np.pi * smooth)


@dataclass(frozen=True, eq=False)
class _AnchorDrops:
    """The drops of one condition on the anchor lattice (anchor a = j * nx + i)."""

    origin_m: tuple[float, float]
    spacing_m: float
    shape: tuple[int, int]
    positions_m: np.ndarray  # (A, 2)
    weights: np.ndarray  # (A, R, n_T) complex
    arrival_unit: np.ndarray  # (A, R, 2)

    def _axis_weights(self, coord: np.ndarray, axis: int):
        count = self.shape[1 - axis]
        return _blend(coord, self.origin_m[axis], self.spacing_m, count)

    def scatter_at(self, points_m: np.ndarray, wavenumber: float) -> np.ndarray:
        """Cross-faded scattered part (P, n_T) at points (P, 2)."""
        nx = self.shape[1]
        i0, bx0, bx1 = self._axis_weights(points_m[:, 0], 0)
        j0, by0, by1 = self._axis_weights(points_m[:, 1], 1)
        anchor = np.stack(
            [j0 * nx + i0, j0 * nx + i0 + 1, (j0 + 1) * nx + i0, (j0 + 1) * nx + i0 + 1], axis=1
        )
        amplitude = np.stack([bx0 * by0, bx1 * by0, bx0 * by1, bx1 * by1], axis=1)
        return blended_scatter_sum(
            points_m,
            anchor,
            amplitude,
            self.positions_m,
            self.weights,
            self.arrival_unit,
            wavenumber,
        )

    def scatter_on_grid(
        self, x_m: np.ndarray, y_m: np.ndarray, mask: np.ndarray, wavenumber: float
    ) -> np.ndarray:
        """The same sum on a grid (ny, nx, n_T), computed separably.

        ``exp(j k dr.u) = exp(j k dx u_x) exp(j k dy u_y)`` turns each anchor's tile into
        one matrix product.

        Each anchor is evaluated only over the bounding box of the `mask` cells in its
        support; cells outside `mask` may hold partial sums and must not be used.
        """
        n_ay, n_ax = self.shape
        n_t = self.weights.shape[-1]
        i0, bx0, bx1 = self._axis_weights(x_m, 0)
        j0, by0, by1 = self._axis_weights(y_m, 1)
        out = np.zeros((len(y_m), len(x_m), n_t), dtype=complex)
        for j in range(n_ay):
            wy = np.where(j0 == j, by0, 0.0) + np.where(j0 == j - 1, by1, 0.0)
            rows = np.flatnonzero(wy)
            if rows.size == 0:
                continue
            for i in range(n_ax):
                wx = np.where(i0 == i, bx0, 0.0) + np.where(i0 == i - 1, bx1, 0.0)
                cols = np.flatnonzero(wx)
                if cols.size == 0:
                    continue
                support = mask[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
                used_rows = np.flatnonzero(support.any(axis=1))
                if used_rows.size == 0:
                    continue
                used_cols = np.flatnonzero(support.any(axis=0))
                ys = slice(rows[0] + used_rows[0], rows[0] + used_rows[-1] + 1)
                xs = slice(cols[0] + used_cols[0], cols[0] + used_cols[-1] + 1)
                a = j * n_ax + i
                unit = self.arrival_unit[a]
                ex = np.exp(
                    1j * wavenumber * np.outer(x_m[xs] - self.positions_m[a, 0], unit[:, 0])
                )
                ey = np.exp(
                    1j * wavenumber * np.outer(y_m[ys] - self.positions_m[a, 1], unit[:, 1])
                )
                left = (ey[:, :, None] * self.weights[a][None]).transpose(0, 2, 1)
                tile = (left.reshape(-1, unit.shape[0]) @ ex.T).reshape(ey.shape[0], n_t, -1)
                amplitude = wy[ys, None] * wx[None, xs]
                out[ys, xs] += amplitude[..., None] * tile.transpose(0, 2, 1)
        return out


@dataclass(frozen=True, eq=False)
class _LargeScaleModel:
    """Path loss, LOS state and the LSP fields of a scenario: the large-scale part at any point."""

    cfg: ScenarioConfig
    fields: dict[str, _ConditionFields]
    los_field: LatticeField | None

    def at(self, x: np.ndarray, y: np.ndarray, los_uniform: np.ndarray | None = None):
        """:class:`PointLargeScale` at points (x, y) (flattened).

        `los_uniform` (P,) replaces the correlated copula of ``los_mode: probability``
        (independent mode).
        """
        cfg = self.cfg
        x = np.ravel(np.asarray(x, dtype=float))
        y = np.ravel(np.asarray(y, dtype=float))
        bs_x, bs_y = cfg.base_station.position_m
        distance = np.hypot(x - bs_x, y - bs_y)
        walls, wall_loss_db = wall_crossings(cfg, x, y, cfg.channel.wall_rule)
        if cfg.channel.los_mode == "geometry":
            los = walls == 0
        else:
            uniform = ndtr(self.los_field.at(x, y)) if los_uniform is None else los_uniform
            los = uniform < los_probability(distance)
        clipped = np.maximum(distance, cfg.channel.min_distance_m)
        freq = cfg.radio.frequency_hz
        pl_los = winner_a1_path_loss_db(clipped, freq, True)
        pl_nlos = np.maximum(winner_a1_path_loss_db(clipped, freq, False), pl_los) + wall_loss_db
        lsp = {cond: self.fields[cond].lsp_at(x, y) for cond in CONDITIONS}
        k_db = np.where(los, lsp["los"].k_db, -np.inf)
        return PointLargeScale(
            distance_m=distance,
            los=los,
            walls=walls,
            path_loss_db=np.where(los, pl_los, pl_nlos),
            shadow_fading_db=np.where(los, lsp["los"].sf_db, lsp["nlos"].sf_db),
            k_linear=10.0 ** (k_db / 10.0),
            near_field=distance < A1_MIN_VALID_DISTANCE_M,
            lsp=lsp,
        )


def _combine(ls: PointLargeScale, scattered: np.ndarray, los_ray: np.ndarray) -> np.ndarray:
    """``sqrt(G_ls) [sqrt(1/(K+1)) S + sqrt(K/(K+1)) LOS]`` for (P, n_T) parts."""
    k = ls.k_linear[:, None]
    normalised = np.sqrt(1.0 / (1.0 + k)) * scattered + np.sqrt(k / (1.0 + k)) * los_ray
    return np.sqrt(ls.gain)[:, None] * normalised


@dataclass(frozen=True, eq=False)
class WinnerA1Field:
    """The spatially consistent A1 channel h(p) of one scenario and seed, at any point.

    Picklable plain data (a few MB): it is what `ChannelMap.sample_snr_db` calls to evaluate
    the SNR exactly along paths.
    """

    large_scale: _LargeScaleModel
    drops: dict[str, _AnchorDrops]
    los_phase_rad: float

    @property
    def cfg(self) -> ScenarioConfig:
        """The scenario the field was drawn for."""
        return self.large_scale.cfg

    @property
    def wavenumber(self) -> float:
        """k = 2 pi / lambda [rad/m]."""
        return 2.0 * np.pi / wavelength_m(self.cfg.radio.frequency_hz)

    def los_ray(self, points_m: np.ndarray, distance_m: np.ndarray) -> np.ndarray:
        """Geometric LOS ray ``exp(j (Phi_LOS - k d)) a(theta_BS(p))`` (P, n_T)."""
        bs = self.cfg.base_station
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = np.where(distance_m > 0, (points_m[:, 0] - bs.position_m[0]) / distance_m, 0.0)
        a = steering_vector(ux, bs.antennas, bs.spacing_wavelengths, self.cfg.radio.frequency_hz)
        return np.exp(1j * (self.los_phase_rad - self.wavenumber * distance_m))[:, None] * a

    def large_scale_at(self, xy_m: np.ndarray) -> PointLargeScale:
        """Path loss, shadow fading, LOS state and LSPs at points `xy_m` (..., 2), flattened."""
        points = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        return self.large_scale.at(points[:, 0], points[:, 1])

    def channel_at(self, xy_m: np.ndarray) -> np.ndarray:
        """h (..., n_T) for unit transmit power at points `xy_m` (..., 2) [m]."""
        xy = np.asarray(xy_m, dtype=float)
        points = xy.reshape(-1, 2)
        ls = self.large_scale.at(points[:, 0], points[:, 1])
        scattered = np.zeros((len(points), self.cfg.base_station.antennas), dtype=complex)
        for cond, selected in (("los", ls.los), ("nlos", ~ls.los)):
            if selected.any():
                scattered[selected] = self.drops[cond].scatter_at(points[selected], self.wavenumber)
        h = _combine(ls, scattered, self.los_ray(points, ls.distance_m))
        return h.reshape(*xy.shape[:-1], -1)

    def on_grid(self, x_m: np.ndarray, y_m: np.ndarray) -> dict:
        """The model arrays (see :data:`hpfcan.radio.channel.CHANNEL_MODELS`) on x_m x y_m."""
        xx, yy = np.meshgrid(x_m, y_m)
        ls = self.large_scale.at(xx, yy)
        ny, nx = xx.shape
        los = ls.los.reshape(ny, nx)
        parts = {
            cond: self.drops[cond].scatter_on_grid(x_m, y_m, mask, self.wavenumber)
            for cond, mask in (("los", los), ("nlos", ~los))
        }
        scattered = np.where(los[..., None], parts["los"], parts["nlos"]).reshape(ny * nx, -1)
        points = np.stack([xx.ravel(), yy.ravel()], axis=-1)
        h = _combine(ls, scattered, self.los_ray(points, ls.distance_m))
        return _arrays(ls, h, (ny, nx))


def _arrays(ls: PointLargeScale, h: np.ndarray, shape: tuple[int, int]) -> dict:
    return {
        "h": h.reshape(*shape, -1),
        "path_loss_db": ls.path_loss_db.reshape(shape),
        "shadow_fading_db": ls.shadow_fading_db.reshape(shape),
        "los": ls.los.reshape(shape),
        "walls": ls.walls.reshape(shape),
        "near_field": ls.near_field.reshape(shape),
    }


def _draw_fields(cfg: ScenarioConfig, bounds_m) -> _LargeScaleModel:
    fields = {}
    for c_index, cond in enumerate(CONDITIONS):
        table = A1_TABLES[cond]
        layers = tuple(
            draw_exponential_field(
                bounds_m,
                float(table.decorrelation_m[layer]),
                _rng(cfg.seed, _FIELD, c_index, layer),
            )
            if layer in table.layers
            else None
            for layer in range(5)
        )
        fields[cond] = _ConditionFields(table, layers)
    los_field = None
    if cfg.channel.los_mode == "probability" and cfg.channel.consistency == "spatial":
        los_field = draw_exponential_field(
            bounds_m, cfg.channel.los_decorrelation_m, _rng(cfg.seed, _LOS_FIELD)
        )
    return _LargeScaleModel(cfg, fields, los_field)


def _los_bearings(cfg: ScenarioConfig, points_m: np.ndarray, centre_m) -> np.ndarray:
    """theta_BS [deg] of each point; points on the BS take the bearing of `centre_m`."""
    bs = np.asarray(cfg.base_station.position_m, dtype=float)
    delta = points_m - bs
    at_bs = np.hypot(delta[:, 0], delta[:, 1]) < _ANCHOR_AT_BS_M
    delta[at_bs] = np.asarray(centre_m, dtype=float) - bs
    return bearing_deg(delta[:, 0], delta[:, 1])


def build_winner_field(cfg: ScenarioConfig) -> WinnerA1Field:
    """Draw the fields and the anchor drops of the scenario (``consistency: spatial``)."""
    width, height = cfg.workspace.size_m
    spacing = cfg.channel.drop_spacing_m
    origin = (-0.5 * spacing, -0.5 * spacing)
    n_ax = int(np.ceil((width + 0.5 * spacing) / spacing)) + 1
    n_ay = int(np.ceil((height + 0.5 * spacing) / spacing)) + 1
    ax = origin[0] + spacing * np.arange(n_ax)
    ay = origin[1] + spacing * np.arange(n_ay)
    large_scale = _draw_fields(cfg, (ax[0], ay[0], ax[-1], ay[-1]))
    gx, gy = np.meshgrid(ax, ay)
    positions = np.stack([gx.ravel(), gy.ravel()], axis=-1)
    bearings = _los_bearings(cfg, positions.copy(), (0.5 * width, 0.5 * height))
    bs = cfg.base_station
    drops = {}
    for c_index, cond in enumerate(CONDITIONS):
        table = A1_TABLES[cond]
        lsp = large_scale.fields[cond].lsp_at(positions[:, 0], positions[:, 1])
        weights, arrival = [], []
        for a in range(len(positions)):
            rng = _rng(cfg.seed, _DROP, c_index, a // n_ax, a % n_ax)
            drop = draw_small_scale(table, lsp.select(a), bearings[a : a + 1], rng)
            weights.append(
                scatter_weights(drop, bs.antennas, bs.spacing_wavelengths, cfg.radio.frequency_hz)[
                    0
                ]
            )
            arrival.append(unit_vector(drop.aoa_deg[0]).reshape(-1, 2))
        drops[cond] = _AnchorDrops(
            origin, spacing, (n_ay, n_ax), positions, np.asarray(weights), np.asarray(arrival)
        )
    los_phase = float(_rng(cfg.seed, _LOS_PHASE).uniform(-np.pi, np.pi))
    return WinnerA1Field(large_scale, drops, los_phase)


def _independent_grid(cfg: ScenarioConfig, x_m: np.ndarray, y_m: np.ndarray) -> dict:
    """WINNER-native map: one independent drop per cell at dr = 0, seeded per grid row."""
    width, height = cfg.workspace.size_m
    large_scale = _draw_fields(cfg, (0.0, 0.0, width, height))
    bs = cfg.base_station
    freq = cfg.radio.frequency_hz
    nx = len(x_m)
    rows = []
    for iy, y in enumerate(y_m):
        rng = _rng(cfg.seed, _ROW, iy)
        ls = large_scale.at(x_m, np.full(nx, y), los_uniform=rng.random(nx))
        points = np.stack([x_m, np.full(nx, y)], axis=-1)
        bearings = _los_bearings(cfg, points.copy(), (0.5 * width, 0.5 * height))
        scattered = np.zeros((nx, bs.antennas), dtype=complex)
        los_ray = np.zeros((nx, bs.antennas), dtype=complex)
        for cond, selected in (("los", ls.los), ("nlos", ~ls.los)):
            if not selected.any():
                continue
            chosen = ls.lsp[cond].select(selected)
            drop = draw_small_scale(A1_TABLES[cond], chosen, bearings[selected], rng, arrival=False)
            scattered[selected] = scatter_at_origin(drop, bs.antennas, bs.spacing_wavelengths, freq)
            los_array = steering_vector(
                np.sin(np.radians(drop.los_aod_deg)), bs.antennas, bs.spacing_wavelengths, freq
            )
            los_ray[selected] = np.exp(1j * drop.los_phase_rad)[:, None] * los_array
        rows.append(_arrays(ls, _combine(ls, scattered, los_ray), (1, nx)))
    return {name: np.concatenate([row[name] for row in rows]) for name in rows[0]}


def local_mean_snr_db(
    h: np.ndarray,
    large_scale_gain: np.ndarray,
    resolution_m: float,
    radius_m: float,
    tx_power_dbm: float,
    noise_power_dbm: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Local-mean SNR maps (reference antenna, ZF) [dB]: ``G_ls <gain / G_ls>_disc``.

    The normalised small-scale power is averaged over the cells whose centres lie within
    `radius_m` of each cell centre (cells outside the room do not count).
    """
    from scipy.signal import fftconvolve

    reach = int(np.floor(radius_m / resolution_m))
    offsets = np.arange(-reach, reach + 1) * resolution_m
    disc = (offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius_m**2 * (1 + 1e-12)).astype(
        float
    )
    count = fftconvolve(np.ones(large_scale_gain.shape), disc, mode="same")
    maps = []
    for gain in (reference_gain(h), zf_gain(h)):
        mean = fftconvolve(gain / large_scale_gain, disc, mode="same") / count
        maps.append(
            gain_to_snr_db(np.maximum(mean, 0.0) * large_scale_gain, tx_power_dbm, noise_power_dbm)
        )
    return maps[0], maps[1]


def winner_a1_channel(cfg: ScenarioConfig, ws) -> dict:
    """The ``winner2_a1`` entry of :data:`hpfcan.radio.channel.CHANNEL_MODELS` (registered below).

    Returns the model arrays plus ``sampling`` (``exact`` with the field as ``evaluator`` in
    spatial mode, ``nearest`` in independent mode), ``plan_map`` and, for ``local_mean``, the
    maps ``snr_mean_db`` and ``snr_zf_mean_db``.
    """
    channel = cfg.channel
    lam = wavelength_m(cfg.radio.frequency_hz)
    if channel.consistency == "spatial":
        field = build_winner_field(cfg)
        arrays = {**field.on_grid(ws.x_m, ws.y_m), "sampling": "exact", "evaluator": field}
        if channel.plan_map == "instantaneous" and ws.resolution_m > lam / 4:
            warnings.warn(
                f"workspace.resolution_m = {ws.resolution_m:g} m is coarser than lambda/4 = "
                f"{lam / 4:.3f} m at {cfg.radio.frequency_hz / 1e9:g} GHz: the instantaneous SNR "
                "map aliases the small-scale fading the planner plans on. Use resolution_m <= "
                f"{lam / 4:.3f} or channel.plan_map: local_mean",
                ChannelAliasingWarning,
                stacklevel=2,
            )
    else:
        arrays = {**_independent_grid(cfg, ws.x_m, ws.y_m), "sampling": "nearest"}
    arrays["plan_map"] = channel.plan_map
    if channel.plan_map == "local_mean":
        gain = 10.0 ** ((-arrays["path_loss_db"] + arrays["shadow_fading_db"]) / 10.0)
        arrays["snr_mean_db"], arrays["snr_zf_mean_db"] = local_mean_snr_db(
            arrays["h"],
            gain,
            ws.resolution_m,
            channel.local_mean_radius_m,
            cfg.radio.tx_power_dbm,
            cfg.radio.noise_power_dbm,
        )
    return arrays


register_channel_model("winner2_a1", winner_a1_channel)
