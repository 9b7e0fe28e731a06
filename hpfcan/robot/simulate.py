"""Simulate the robot on a potential field: the sampled loop, its statuses and its record.

Termination (status): ``reached`` once ``d_goal + v^2 / (2 a_max) <= tol``; the robot then
brakes at a_max with ``u = 0`` and stops within the tolerance. ``stalled`` if the guidance
vanishes under the robot or it moves less than two cells in :data:`STALL_WINDOW_S` (a
streamline into a stagnation point, or a body too wide for the planned passage).
``collision`` if the next period would take the body (a point for ``radius_m = 0``, else a
disc) into a blocked cell or across the border: the run stops before contact (the filter
makes this unreachable in exact arithmetic). ``timeout`` after `max_time_s`;
``start_blocked`` if the planner found no free point of S or the body does not fit at the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hpfcan.planning.potential import PotentialField
from hpfcan.robot.controller import _control
from hpfcan.robot.plant import zoh_step
from hpfcan.robot.safety import _body_free, _clearance, _clearance_many
from hpfcan.scenario.config import RobotConfig

__all__ = [
    "RobotRun",
    "ROBOT_STATUS",
    "ROBOT_COLUMNS",
    "STALL_WINDOW_S",
    "control_period_s",
    "simulate_robot",
    "clearance_m",
]


ROBOT_STATUS = ("reached", "collision", "stalled", "timeout", "start_blocked")


#: Columns of ``robot.parquet``: row k holds the state at t_k and the inputs held on [t_k, t_k+1).
ROBOT_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "theta_rad",
    "v_m_s",
    "u_rad_s",
    "a_m_s2",
    "heading_error_rad",
    "v_desired_m_s",
)


#: A robot that moves less than two cells within this time is ``stalled`` [s].
STALL_WINDOW_S = 10.0


#: Reach of the clearance search when reporting the smallest clearance along a run [m].
CLEARANCE_REPORT_CAP_M = 1.0


@njit(cache=True)
def _record(out, n, t, x, y, theta, v, u, a, e, v_d):
    out[n, 0] = t
    out[n, 1] = x
    out[n, 2] = y
    out[n, 3] = theta
    out[n, 4] = v
    out[n, 5] = u
    out[n, 6] = a
    out[n, 7] = e
    out[n, 8] = v_d


@njit(cache=True)
def _simulate(
    gx,
    gy,
    blocked,
    h,
    sx,
    sy,
    theta0,
    r_launch,
    xg,
    yg,
    tol,
    dt,
    radius,
    max_steps,
    stall_steps,
    par,
    out,
):
    """Fill `out` (rows of ROBOT_COLUMNS); return (rows, status code into ROBOT_STATUS)."""
    a_max = par[1]
    lx, ly = math.cos(theta0), math.sin(theta0)
    x, y, theta, v, t = sx, sy, theta0, 0.0, 0.0
    n = 0
    if radius > 0.0 and _clearance(blocked, h, x, y, 2.0 * radius) < radius:
        _record(out, n, t, x, y, theta, v, 0.0, 0.0, 0.0, 0.0)
        return 1, 4
    for _ in range(max_steps):
        if math.hypot(x - xg, y - yg) + v * v / (2.0 * a_max) <= tol:
            while v > 0.0:  # brake on a straight line to a standstill
                tau = min(dt, v / a_max)
                _record(out, n, t, x, y, theta, v, 0.0, -a_max, 0.0, 0.0)
                n += 1
                xn, yn, theta, _ = zoh_step(x, y, theta, v, 0.0, -a_max, tau)
                if not _body_free(blocked, h, x, y, xn, yn, radius):
                    out[n - 1, 6] = 0.0
                    return n, 1
                x, y, v, t = xn, yn, max(v - a_max * tau, 0.0), t + tau
                if v <= 1e-12:
                    v = 0.0
            _record(out, n, t, x, y, theta, 0.0, 0.0, 0.0, 0.0, 0.0)
            return n + 1, 0
        u, a, e, v_d, ok = _control(
            gx, gy, blocked, h, x, y, theta, v, sx, sy, lx, ly, r_launch, xg, yg, tol, dt, par
        )
        _record(out, n, t, x, y, theta, v, u, a, e, v_d)
        n += 1
        if not ok:
            out[n - 1, 5] = 0.0
            out[n - 1, 6] = 0.0
            return n, 2
        xn, yn, thn, vn = zoh_step(x, y, theta, v, u, a, dt)
        if not _body_free(blocked, h, x, y, xn, yn, radius):
            out[n - 1, 5] = 0.0
            out[n - 1, 6] = 0.0
            return n, 1
        x, y, theta, v, t = xn, yn, thn, min(max(vn, 0.0), par[0]), t + dt
        if n > stall_steps and n % stall_steps == 0:
            back = n - stall_steps
            if math.hypot(x - out[back, 1], y - out[back, 2]) < 2.0 * h:
                _record(out, n, t, x, y, theta, v, 0.0, 0.0, e, v_d)
                return n + 1, 2
    _record(out, n, t, x, y, theta, v, 0.0, 0.0, 0.0, 0.0)
    return n + 1, 3


@dataclass(frozen=True, eq=False)
class RobotRun:
    """A simulated robot run.

    Attributes
    ----------
    states : (T, 9) ndarray
        Rows of :data:`ROBOT_COLUMNS`: time [s], position [m], heading [rad, unwrapped],
        speed [m/s], inputs u [rad/s] and a [m/s^2] held until the next row, heading error e
        [rad] and desired speed v_d [m/s]. The last row is the final state with zero inputs.
    status : str
        One of :data:`ROBOT_STATUS`.
    control_period_s : float
        The sampling period dt actually used [s].
    radius_m : float
        Body radius [m] (0: point robot).
    min_clearance_m : float
        Smallest distance from the robot centre to a blocked cell or the border along the run
        (capped at :data:`CLEARANCE_REPORT_CAP_M`) [m]; the ``aware_robot`` method
        (:func:`hpfcan.methods.aware_robot.run_robot_on_planner`) replaces it by the exact
        distance to the physical obstacles, its field's cells being the grown ones.
    final_goal_distance_m : float
        Distance from the final position to the goal [m].
    """

    states: np.ndarray
    status: str
    control_period_s: float
    radius_m: float
    min_clearance_m: float
    final_goal_distance_m: float

    def column(self, name: str) -> np.ndarray:
        """One column of :data:`ROBOT_COLUMNS` (T,)."""
        return self.states[:, ROBOT_COLUMNS.index(name)]

    @property
    def t_s(self) -> np.ndarray:
        """Sample times (T,) [s]."""
        return self.states[:, 0]

    @property
    def xy_m(self) -> np.ndarray:
        """Realised positions (T, 2) [m]."""
        return self.states[:, 1:3]

    @property
    def duration_s(self) -> float:
        """Time from the start to the final state [s]."""
        return float(self.states[-1, 0])

    @property
    def reached(self) -> bool:
        """True when the robot stopped within tolerance of the goal."""
        return self.status == "reached"

    def frame(self):
        """The run as a DataFrame with :data:`ROBOT_COLUMNS` (``robot.parquet``)."""
        import pandas as pd

        return pd.DataFrame(self.states, columns=list(ROBOT_COLUMNS))

    def summary(self) -> str:
        """One line for the CLI."""
        v = self.column("v_m_s")
        return (
            f"robot {self.status} in {self.duration_s:.1f} s (dt {self.control_period_s:g} s), "
            f"mean speed {np.mean(v):.2f} m/s, min clearance {self.min_clearance_m:.3f} m, "
            f"final goal distance {self.final_goal_distance_m:.3f} m"
        )


def control_period_s(cfg: RobotConfig, resolution_m: float) -> float:
    """Sampling period: `control_period_s`, shortened to a quarter cell at full speed [s]."""
    return cfg.sampling_period_s(resolution_m)


def simulate_robot(
    field: PotentialField,
    start_m,
    goal_m,
    heading_rad: float,
    cfg: RobotConfig,
    goal_tolerance_m: float,
    max_time_s: float,
    launch_radius_m: float = 0.0,
    body_margin_m: float | None = None,
) -> RobotRun:
    """Drive the robot from rest at `start_m` (heading `heading_rad`) along `field` to `goal_m`.

    Parameters
    ----------
    field : PotentialField
        The guidance potential; its operator's region defines the free space.
    heading_rad : float
        Initial heading [rad] and, inside `launch_radius_m` of the start, the guidance direction.
    goal_tolerance_m : float
        The robot must stop within this distance of the goal [m].
    max_time_s : float
        Simulated time limit [s].
    body_margin_m : float, optional
        Distance the robot's centre keeps from the cells outside the field's region [m]:
        the body radius (the default) on a physical grid, ``radius - inflation`` (at least 0)
        when the region is already the configuration space of obstacles grown by the inflation.
    """
    op = field.operator
    h = op.resolution_m
    margin = cfg.radius_m if body_margin_m is None else float(body_margin_m)
    dt = control_period_s(cfg, h)
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    blocked = ~op.in_region
    max_steps = int(math.ceil(max_time_s / dt))
    brake_rows = int(math.ceil(cfg.max_speed_m_s / (cfg.max_accel_m_s2 * dt))) + 2
    out = np.empty((max_steps + brake_rows, len(ROBOT_COLUMNS)))
    par = np.array(
        [
            cfg.max_speed_m_s,
            cfg.max_accel_m_s2,
            cfg.max_turn_rate_rad_s,
            cfg.heading_gain_1_s,
            cfg.speed_gain_1_s,
            cfg.slow_radius_m,
            cfg.bend_turn_fraction,
            margin,
        ]
    )
    rows, code = _simulate(
        field.grad_x,
        field.grad_y,
        blocked,
        h,
        start[0],
        start[1],
        float(heading_rad),
        float(launch_radius_m),
        goal[0],
        goal[1],
        float(goal_tolerance_m),
        dt,
        margin,
        max_steps,
        max(1, int(round(STALL_WINDOW_S / dt))),
        par,
        out,
    )
    states = out[:rows].copy()
    clearance = _clearance_many(
        blocked, h, np.ascontiguousarray(states[:, 1:3]), CLEARANCE_REPORT_CAP_M
    )
    return RobotRun(
        states=states,
        status=ROBOT_STATUS[code],
        control_period_s=dt,
        radius_m=cfg.radius_m,
        min_clearance_m=float(clearance.min()),
        final_goal_distance_m=float(np.hypot(*(states[-1, 1:3] - goal))),
    )


def clearance_m(field: PotentialField, xy_m: np.ndarray, cap_m: float = CLEARANCE_REPORT_CAP_M):
    """Distance (K,) [m] from points (K, 2) to the nearest cell outside the field's region."""
    op = field.operator
    pts = np.ascontiguousarray(np.asarray(xy_m, dtype=float).reshape(-1, 2))
    return _clearance_many(~op.in_region, op.resolution_m, pts, float(cap_m))
