"""Robots moving together: positions on a common clock, every robot's SINR at every instant.

Every robot starts at t = 0 and moves along its planned path at the constant speed
``v = robot.max_speed_m_s`` (arc length ``s_k(t) = min(v t, L_k)``); a robot that has arrived
stays at its goal (or at the end of a path that stopped short). The common clock samples
``t_j = j ds / v`` (``ds = planner.sample_spacing_m``) up to the last arrival, plus every
robot's own arrival time, so that each robot is sampled every ``ds`` of its own path and at its
end point, as a single robot's path is (:func:`~hpfcan.planning.trajectory.resample_by_arc_length`).

At every instant robot k's channel is ``h_k = sqrt(S_k) u_k``: ``S_k`` its single-user ZF
SNR read off the map at its position (:meth:`~hpfcan.radio.channel.ChannelMap.sample_snr_db`,
kind ``zf``), ``u_k`` the unit direction of :mod:`hpfcan.team.directions`. Its SINR uses every
robot's position at that instant (:func:`hpfcan.team.precoding.sinr`), floored at
:data:`SINR_FLOOR_DB`. Per-robot metrics cover its own journey, ``t <= arrival``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hpfcan.pipeline.metrics import path_metrics
from hpfcan.planning.trajectory import arc_length_m, point_at_arc_length
from hpfcan.team.directions import channel_directions
from hpfcan.team.precoding import power_split, precoder, sinr, zf_sinr

#: Reported SINR floor [dB]: a robot ZF cannot serve at all (its channel direction lies in the
#: others' span, e.g. on one bearing) has SINR 0, which dB means cannot average.
SINR_FLOOR_DB = -100.0

__all__ = [
    "AGENT_METRICS",
    "SINR_FLOOR_DB",
    "JointRun",
    "agent_metrics",
    "joint_clock",
    "run_jointly",
    "team_sinr_db",
]

#: Per-robot metrics: (column of agents.parquet, key of pipeline.metrics.path_metrics).
AGENT_METRICS = (
    ("length_m", "length_m"),
    ("mean_sinr_db", "mean_snr_db"),
    ("min_sinr_db", "min_snr_db"),
    ("dcz_fraction", "dcz_fraction"),
    ("mean_rate_bps_hz", "mean_cse_bps_hz"),
    ("upsilon", "upsilon"),
)


@dataclass(frozen=True, eq=False)
class JointRun:
    """Every robot of a team over the common clock, for one precoder.

    Attributes
    ----------
    t_s : (T,) ndarray
        Instants [s].
    s_m, xy_m, sinr_db : (K, T), (K, T, 2), (K, T) ndarray
        Arc length travelled [m], position [m] and SINR [dB] of each robot at each instant.
    arrival_s : (K,) ndarray
        When each robot reaches the end of its path [s].
    """

    precoder: str
    t_s: np.ndarray
    s_m: np.ndarray
    xy_m: np.ndarray
    sinr_db: np.ndarray
    arrival_s: np.ndarray

    def travelling(self, k: int) -> np.ndarray:
        """Mask (T,) of the instants of robot k's own journey (``t <= arrival``)."""
        return self.t_s <= self.arrival_s[k] + 1e-12


def joint_clock(lengths_m: np.ndarray, speed_m_s: float, spacing_m: float) -> np.ndarray:
    """The common instants (T,) [s]: every ``spacing / v`` up to the last arrival, and arrivals."""
    arrivals = np.asarray(lengths_m, dtype=float) / speed_m_s
    horizon = arrivals.max()
    count = int(np.floor(horizon * speed_m_s / spacing_m + 1e-9)) + 1
    regular = np.arange(count) * spacing_m / speed_m_s
    return np.unique(np.concatenate([regular, arrivals]))


def team_sinr_db(cfg, channel, xy_m: np.ndarray, precoder_kind: str) -> np.ndarray:
    """SINR [dB] (K, T) of K robots at positions `xy_m` (K, T, 2), precoder `precoder_kind`."""
    S = 10.0 ** (channel.sample_snr_db(xy_m, "zf") / 10.0)  # (K, T), full-power single-user SNR
    u = channel_directions(cfg, channel, xy_m)  # (K, T, n_T)
    H = np.moveaxis(np.sqrt(S)[..., None] * u, 0, -1)  # (T, n_T, K): channel columns
    powers = power_split(H, cfg.radio.power_allocation)
    if precoder_kind == "zf":
        gamma = zf_sinr(H, powers)
    else:
        gamma = sinr(H, precoder(precoder_kind, H), powers)
    with np.errstate(divide="ignore"):
        return np.maximum(10.0 * np.log10(gamma), SINR_FLOOR_DB).T


def run_jointly(cfg, channel, paths: list[np.ndarray], precoder_kind: str) -> JointRun:
    """Move the robots along `paths` (each (T_k, 2)) together; evaluate `precoder_kind`."""
    speed = cfg.robot.max_speed_m_s
    lengths = np.array([arc_length_m(p)[-1] for p in paths])
    t = joint_clock(lengths, speed, cfg.planner.sample_spacing_m)
    s = np.minimum(speed * t[None, :], lengths[:, None])
    # the sample at a robot's own arrival is its exact end point
    arrived_now = np.isclose(t[None, :], lengths[:, None] / speed, rtol=0, atol=1e-12)
    s = np.where(arrived_now, lengths[:, None], s)
    xy = np.stack([point_at_arc_length(p, s_k) for p, s_k in zip(paths, s, strict=True)])
    sinr_db = team_sinr_db(cfg, channel, xy, precoder_kind)
    return JointRun(precoder_kind, t, s, xy, sinr_db, lengths / speed)


def agent_metrics(run: JointRun, k: int, dcz_threshold_db: float) -> dict[str, float]:
    """Robot k's metrics over its own journey (columns of :data:`AGENT_METRICS`)."""
    mask = run.travelling(k)
    metrics = path_metrics(run.s_m[k, mask], run.sinr_db[k, mask], dcz_threshold_db)
    return {column: metrics[key] for column, key in AGENT_METRICS}
