"""A differential-drive robot (eq. 21) that tracks the HPF guidance field with Law A.

Plant (eq. 21), state ``(x, y, theta, v)`` [m, m, rad, m/s], inputs turn rate ``u`` [rad/s]
and acceleration ``a`` [m/s^2]::

    xdot = v cos theta,   ydot = v sin theta,   thetadot = u,   vdot = a.

Guidance (`../shared/reference/hpf-vva.md` sec. 1.5): the paper's virtual velocity attractor
``G(p) = s(p) d(p)`` with the direction ``d = -grad phi / |grad phi|`` of the interpolated
staggered gradient (the kernels of :mod:`hpfcan.trajectory`) and a desired speed ``s(p) >= 0``.
Inside the start circle S (radius `launch_radius_m`) d is the launch ray towards the chosen
point of S (eq. 8), since the point source makes grad phi meaningless there; the robot starts
at rest at the start, heading along that ray. Wall ramp: the component of d towards a closed
face of the cell holding p falls linearly to zero within half a cell of the face (the Neumann
condition, no flow through walls, which the bilinear interpolant meets only in the middle of
a closed face); only the heading of d is used, so d turns parallel to a wall as p nears it.

Law A (sec. 1.3), with ``theta_d = atan2(d_y, d_x)``, heading error ``e = wrap(theta - theta_d)``,
``m = (cos theta, sin theta)`` and desired speed ``v_d = s(p) max(cos e, 0)`` (no forward
motion while facing away)::

    u = sat_umax( thetadot_d - k_theta sin e ),      a = sat_amax( -k_v (v - v_d) ),

with the feedforward ``thetadot_d = v (theta_d(p + l m) - theta_d(p)) / l`` (the derivative of
theta_d along the motion, ``l`` = :data:`FEEDFORWARD_BASE_CELLS` cells, at most half the way
to the goal). Default gains (scenario section ``robot``): ``k_theta = 4 1/s``,
``k_v = 2 1/s``; limits ``v_max = 0.5 m/s``, ``a_max = 0.5 m/s^2``, ``u_max = 2 rad/s``.
`a` is also clipped so that ``0 <= v <= v_max`` after every period (no reversing).

Stability (Lyapunov). ``W = (1 - cos e) + (v - v_d)^2 / 2`` gives, without saturation,
``Wdot = sin e (u - thetadot_d) + (v - v_d)(a - vdot_d)
= -k_theta sin^2 e - k_v (v - v_d)^2 - (v - v_d) vdot_d``.
The heading part decays exponentially (``e = pi`` is the unstable maximum of W: almost-global)
and the speed loop is input-to-state stable, ``|v - v_d| -> <= sup |vdot_d| / k_v``: vdot_d
is not fed forward because s is only piecewise smooth (a minimum of caps), and its profile
never asks for more than ``a_max / 2`` (bends) or ``v_max^2 / r_slow <= a_max`` (goal).
Saturation keeps the heading part non-increasing while ``|thetadot_d| <= u_max``: sat is
monotone, so ``sat(thetadot_d - k sin e) - thetadot_d`` has the sign of ``-sin e``; the bend
cap keeps ``|thetadot_d| = v |kappa| <= bend_turn_fraction u_max``. With ``e = 0``, ``v = v_d``
the motion ``pdot = s(p) d(p)`` is a time-rescaled gradient flow, ``phidot = -s |grad phi| < 0``
wherever ``s > 0``, and the HPF has no local minima, so the robot reaches the goal.

Desired speed ``s(p) = min(v_max, v_max d_goal / r_slow, s_bend(p))``:

- goal taper: linear inside `slow_radius_m` (the config requires ``r_slow >= v_max^2 / a_max``);
- bends: the streamline ahead is previewed over ``v_max^2 / a_max`` in steps of
  ``base / 4``, ``base`` = :data:`CURVATURE_BASE_CELLS` cells; a window that turns by
  ``dtheta`` over one base at a distance ``s_k`` ahead caps
  ``s_bend <= sqrt(v_k^2 + a_max s_k)``, ``v_k = bend_turn_fraction u_max base / dtheta``:
  slow enough to turn in time, and reachable braking at ``a_max / 2``.

Safety filter (keeps the body out of obstacles; idle away from them). For every blocked cell
and room border i within reach, at distance d_i in the unit direction n_i, braking along m at
``a_s = SAFETY_BRAKE_SHARE a_max`` covers ``(m . n_i) v^2 / (2 a_s)`` towards i, so
``v <= sqrt(2 a_s (d_i - delta) / (m . n_i))`` for ``m . n_i > 0``, with the margin
``delta = radius_m + 2 a_s dt^2`` (the overshoot of one sampled step). The cap is evaluated at
the position and heading after the period; a is limited so v meets it, the speed loop aims at
``SAFETY_TARGET_SHARE`` of it, and if braking at a_max cannot meet it the filter uses the turn
rate closest to the law's among u/2, 0, +-u_max/2, +-u_max that can (minimal intervention).
Invariance: with the heading kept, the cap falls at most at rate a_s (``d cap/dt >= -a_s v /
cap`` for walls and corners alike) and ``a_s < a_max``, so a safe choice always exists, and an
obstacle enters the search reach with a cap of at least v_max. The filter acts where the
discretised guidance points into walls (staircase boundaries, SNR steps at the border);
elsewhere Law A runs unchanged.

Integration: a sampled-data (digital) controller. The inputs are held over each control
period dt (zero-order hold) and the plant is integrated *exactly* over the period
(:func:`zoh_step`, closed-form arcs), so the only approximation is the sampling itself, as on a
real robot. ``dt = min(control_period_s, h / (4 v_max))``: the guidance is sampled at least
four times per grid cell (the streamline tracer's step rule), and ``k dt <= 0.5`` (enforced
by the config) keeps each sampled loop ``e_{n+1} = e_n - k dt sin e_n`` close to the
continuous design. Halving dt moves the path by a fraction of a cell (tested).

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

from hpfcan.config import RobotConfig
from hpfcan.potential import PotentialField
from hpfcan.trajectory import _interp_faces, _is_free, _segment_free

__all__ = [
    "RobotRun",
    "ROBOT_STATUS",
    "ROBOT_COLUMNS",
    "CURVATURE_BASE_CELLS",
    "FEEDFORWARD_BASE_CELLS",
    "SAFETY_BRAKE_SHARE",
    "SAFETY_TARGET_SHARE",
    "STALL_WINDOW_S",
    "control_period_s",
    "simulate_robot",
    "run_robot_on_planner",
    "zoh_step",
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
#: Bends are measured as the heading change over this many cells of streamline: shorter windows
#: count the kinks of the cell-wise bilinear interpolation as bends (with 2 cells the desired
#: speed jumped by a third from one period to the next on the shipped scenario).
CURVATURE_BASE_CELLS = 4
#: The feedforward derivative of theta_d along the heading is a difference over this many cells.
FEEDFORWARD_BASE_CELLS = 1.0
#: A robot that moves less than two cells within this time is ``stalled`` [s].
STALL_WINDOW_S = 10.0
#: Reach of the clearance search when reporting the smallest clearance along a run [m].
CLEARANCE_REPORT_CAP_M = 1.0
#: Share of max_accel_m_s2 the safety cap may rely on for braking; the rest stays available
#: to the speed loop.
SAFETY_BRAKE_SHARE = 0.8
#: Share of the braking cap the speed loop aims at (the cap itself is a hard limit).
SAFETY_TARGET_SHARE = 0.8
#: Turn rates the safety filter tries when the law's u is unsafe:
#: ``_FALLBACK_U[k] u + _FALLBACK_UMAX[k] u_max`` (u/2, 0, +-u_max/2, +-u_max).
_FALLBACK_U = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
_FALLBACK_UMAX = (0.0, 0.0, 0.5, -0.5, 1.0, -1.0)
#: Preview steps per bend-measuring base.
_STEPS_PER_BASE = 4
#: Share of max_accel_m_s2 the bend preview plans to brake with.
_BRAKE_SHARE = 0.5
#: Below this turn per step |u tau| [rad] the exact arc is replaced by its chord.
_STRAIGHT_ARC = 1e-4


@njit(cache=True)
def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def zoh_step(x, y, theta, v, u, a, tau):
    """Exact solution of eq. 21 after `tau` [s] under constant inputs `u`, `a`.

    ``theta(tau) = theta + u tau``, ``v(tau) = v + a tau`` and, for ``u != 0``,
    ``x(tau) = x + (v1 sin th1 - v sin th) / u + a (cos th1 - cos th) / u^2``,
    ``y(tau) = y - (v1 cos th1 - v cos th) / u + a (sin th1 - sin th) / u^2``; for
    ``|u tau| < 1e-4`` the midpoint-heading chord (error below 1e-9 of the step length).
    """
    th1 = theta + u * tau
    v1 = v + a * tau
    if abs(u * tau) < _STRAIGHT_ARC:
        dist = v * tau + 0.5 * a * tau * tau
        mid = theta + 0.5 * u * tau
        return x + dist * math.cos(mid), y + dist * math.sin(mid), th1, v1
    s0, c0 = math.sin(theta), math.cos(theta)
    s1, c1 = math.sin(th1), math.cos(th1)
    x1 = x + (v1 * s1 - v * s0) / u + a * (c1 - c0) / (u * u)
    y1 = y - (v1 * c1 - v * c0) / u + a * (s1 - s0) / (u * u)
    return x1, y1, th1, v1


@njit(cache=True)
def _nearest_obstacle(blocked, h, x, y, cap):
    """(distance [m], unit vector towards it) of the nearest blocked cell or border point.

    Only obstacles closer than `cap` are searched; beyond it returns ``(cap, 0, 0)``.
    """
    ny, nx = blocked.shape
    best, ux, uy = cap, 0.0, 0.0
    for dist, bx, by in (
        (x, -1.0, 0.0),
        (nx * h - x, 1.0, 0.0),
        (y, 0.0, -1.0),
        (ny * h - y, 0.0, 1.0),
    ):
        if dist < best:
            best, ux, uy = max(dist, 0.0), bx, by
    if best <= 0.0:
        return 0.0, 0.0, 0.0
    reach = int(math.ceil(best / h)) + 1
    i0 = int(x / h)
    j0 = int(y / h)
    for j in range(max(j0 - reach, 0), min(j0 + reach + 1, ny)):
        for i in range(max(i0 - reach, 0), min(i0 + reach + 1, nx)):
            if blocked[j, i]:
                dx = min(max(x, i * h), (i + 1) * h) - x
                dy = min(max(y, j * h), (j + 1) * h) - y
                dist = math.hypot(dx, dy)
                if dist < best:
                    if dist <= 0.0:
                        return 0.0, 0.0, 0.0
                    best, ux, uy = dist, dx / dist, dy / dist
    return best, ux, uy


@njit(cache=True)
def _approach_speed_cap(blocked, h, x, y, mx, my, margin, a_safe, reach):
    """Largest speed [m/s] along heading m that can still stop short of every obstacle.

    Braking along m at `a_safe` covers ``v^2 / (2 a_safe)``, of which ``(m . n_i)`` times that
    towards obstacle i (a blocked cell or the room border within `reach`, at distance d_i in
    the unit direction n_i), so ``v <= sqrt(2 a_safe max(d_i - margin, 0) / (m . n_i))``.
    """
    ny, nx = blocked.shape
    cap = np.inf
    for dist, bx, by in (
        (x, -1.0, 0.0),
        (nx * h - x, 1.0, 0.0),
        (y, 0.0, -1.0),
        (ny * h - y, 0.0, 1.0),
    ):
        approach = mx * bx + my * by
        if dist < reach and approach > 0.0:
            cap = min(cap, math.sqrt(2.0 * a_safe * max(dist - margin, 0.0) / approach))
    cells = int(math.ceil(reach / h)) + 1
    i0 = int(x / h)
    j0 = int(y / h)
    for j in range(max(j0 - cells, 0), min(j0 + cells + 1, ny)):
        for i in range(max(i0 - cells, 0), min(i0 + cells + 1, nx)):
            if blocked[j, i]:
                dx = min(max(x, i * h), (i + 1) * h) - x
                dy = min(max(y, j * h), (j + 1) * h) - y
                dist = math.hypot(dx, dy)
                if dist <= 0.0:
                    return 0.0
                approach = (mx * dx + my * dy) / dist
                if dist < reach and approach > 0.0:
                    room = max(dist - margin, 0.0)
                    cap = min(cap, math.sqrt(2.0 * a_safe * room / approach))
    return cap


@njit(cache=True)
def _clearance(blocked, h, x, y, cap):
    """Distance [m] from (x, y) to the nearest blocked cell or the room border, at most `cap`."""
    return _nearest_obstacle(blocked, h, x, y, cap)[0]


@njit(cache=True)
def _clearance_many(blocked, h, xy, cap):
    out = np.empty(xy.shape[0])
    for k in range(xy.shape[0]):
        out[k] = _clearance(blocked, h, xy[k, 0], xy[k, 1], cap)
    return out


@njit(cache=True)
def _wall_ramp(blocked, i, j, dist, h):
    """1 away from a closed face, falling linearly to 0 on it within half a cell."""
    ny, nx = blocked.shape
    if i < 0 or j < 0 or i >= nx or j >= ny or blocked[j, i]:
        return min(max(dist / (0.5 * h), 0.0), 1.0)
    return 1.0


@njit(cache=True)
def _direction(gx, gy, blocked, h, x, y, sx, sy, lx, ly, r_launch):
    """Guidance direction d(p) (the launch ray inside S); ok=False where it vanishes.

    d is the unit vector, except that its component towards a closed face of the cell holding
    p is ramped to zero within half a cell of that face (the Neumann condition: no flow through
    walls; the bilinear interpolant of the staggered gradient meets it only in the middle of a
    closed face). The ramped vector is not renormalised, so its heading turns parallel to the
    wall as p approaches it; only the heading of d is used.
    """
    if (x - sx) ** 2 + (y - sy) ** 2 < r_launch * r_launch:
        dx, dy = lx, ly
    else:
        vx, vy = _interp_faces(gx, gy, h, x, y)
        norm = math.hypot(vx, vy)
        if norm < 1e-300:
            return 0.0, 0.0, False
        dx, dy = -vx / norm, -vy / norm
    i = int(math.floor(x / h))
    j = int(math.floor(y / h))
    if dx > 0.0:
        dx *= _wall_ramp(blocked, i + 1, j, (i + 1) * h - x, h)
    elif dx < 0.0:
        dx *= _wall_ramp(blocked, i - 1, j, x - i * h, h)
    if dy > 0.0:
        dy *= _wall_ramp(blocked, i, j + 1, (j + 1) * h - y, h)
    elif dy < 0.0:
        dy *= _wall_ramp(blocked, i, j - 1, y - j * h, h)
    if dx == 0.0 and dy == 0.0:
        return 0.0, 0.0, False
    return dx, dy, True


@njit(cache=True)
def _bend_speed(
    gx, gy, blocked, h, x, y, sx, sy, lx, ly, r_launch, xg, yg, tol, turn_cap, a_brake, preview_m
):
    """Speed cap [m/s] from the bends of the streamline previewed ahead of (x, y)."""
    base = CURVATURE_BASE_CELLS * h
    ds = base / _STEPS_PER_BASE
    steps = int(preview_m / ds) + _STEPS_PER_BASE
    ring = np.empty(_STEPS_PER_BASE + 1)
    cap = np.inf
    px, py = x, y
    for k in range(steps + 1):
        dx, dy, ok = _direction(gx, gy, blocked, h, px, py, sx, sy, lx, ly, r_launch)
        if not ok:
            break
        heading = math.atan2(dy, dx)
        ring[k % (_STEPS_PER_BASE + 1)] = heading
        if k >= _STEPS_PER_BASE:
            turn = abs(_wrap(heading - ring[(k - _STEPS_PER_BASE) % (_STEPS_PER_BASE + 1)]))
            if turn > 1e-12:
                v_bend = turn_cap * base / turn
                ahead = (k - _STEPS_PER_BASE) * ds
                cap = min(cap, math.sqrt(v_bend * v_bend + 2.0 * a_brake * ahead))
        if math.hypot(px - xg, py - yg) <= tol:
            break
        mx, my, ok = _direction(
            gx,
            gy,
            blocked,
            h,
            px + 0.5 * ds * math.cos(heading),
            py + 0.5 * ds * math.sin(heading),
            sx,
            sy,
            lx,
            ly,
            r_launch,
        )
        if not ok:
            break
        mid = math.atan2(my, mx)
        qx = px + ds * math.cos(mid)
        qy = py + ds * math.sin(mid)
        if not _is_free(blocked, h, qx, qy):
            break
        px, py = qx, qy
    return cap


@njit(cache=True)
def _desired_speed(gx, gy, blocked, h, x, y, sx, sy, lx, ly, r_launch, xg, yg, tol, par):
    v_max, a_max, u_max, r_slow, bend = par[0], par[1], par[2], par[5], par[6]
    taper = v_max * min(1.0, math.hypot(x - xg, y - yg) / r_slow)
    bend_cap = _bend_speed(
        gx,
        gy,
        blocked,
        h,
        x,
        y,
        sx,
        sy,
        lx,
        ly,
        r_launch,
        xg,
        yg,
        tol,
        bend * u_max,
        _BRAKE_SHARE * a_max,
        v_max * v_max / a_max,
    )
    return min(v_max, taper, bend_cap)


@njit(cache=True)
def _cap_after(blocked, h, x, y, theta, v, u, dt, margin, a_safe, reach):
    """Braking speed cap at the position and heading reached after one period at turn rate u."""
    qx, qy, heading, _ = zoh_step(x, y, theta, v, u, 0.0, dt)
    return _approach_speed_cap(
        blocked, h, qx, qy, math.cos(heading), math.sin(heading), margin, a_safe, reach
    )


@njit(cache=True)
def _control(gx, gy, blocked, h, x, y, theta, v, sx, sy, lx, ly, r_launch, xg, yg, tol, dt, par):
    """Law A and the safety filter at one sample: returns (u, a, e, v_d, ok)."""
    v_max, a_max, u_max, k_theta, k_v = par[0], par[1], par[2], par[3], par[4]
    dx, dy, ok = _direction(gx, gy, blocked, h, x, y, sx, sy, lx, ly, r_launch)
    if not ok:
        return 0.0, 0.0, 0.0, 0.0, False
    theta_d = math.atan2(dy, dx)
    e = _wrap(theta - theta_d)
    gate = max(math.cos(e), 0.0)
    s_now = _desired_speed(gx, gy, blocked, h, x, y, sx, sy, lx, ly, r_launch, xg, yg, tol, par)
    theta_d_rate = 0.0
    # feedforward: v times the derivative of theta_d along the heading, as a difference over
    # FEEDFORWARD_BASE_CELLS (at most half the way to the goal, where d turns fast)
    base = min(FEEDFORWARD_BASE_CELLS * h, 0.5 * math.hypot(x - xg, y - yg))
    px = x + base * math.cos(theta)
    py = y + base * math.sin(theta)
    if v > 0.0 and _segment_free(blocked, h, x, y, px, py):
        pdx, pdy, pok = _direction(gx, gy, blocked, h, px, py, sx, sy, lx, ly, r_launch)
        if pok:
            theta_d_rate = v * _wrap(math.atan2(pdy, pdx) - theta_d) / base
    v_d = s_now * gate
    u = min(max(theta_d_rate - k_theta * math.sin(e), -u_max), u_max)
    a = -k_v * (v - v_d)
    # safety filter: keep v below the braking cap at the position and heading after this
    # period; turn less (down to not at all, then away) when braking at a_max could not
    # meet that cap
    a_safe = SAFETY_BRAKE_SHARE * a_max
    margin = par[7] + 2.0 * a_safe * dt * dt
    reach = margin + v_max * v_max / (2.0 * a_safe)
    need = max(v - a_max * dt, a_max * dt)
    best_u = u
    best_cap = _cap_after(blocked, h, x, y, theta, v, u, dt, margin, a_safe, reach)
    if best_cap < need:
        # minimal intervention: the feasible turn rate closest to the law's, else the safest
        fallback_u, fallback_cap, closest = best_u, best_cap, np.inf
        for k in range(len(_FALLBACK_U)):
            trial = _FALLBACK_U[k] * u + _FALLBACK_UMAX[k] * u_max
            cap = _cap_after(blocked, h, x, y, theta, v, trial, dt, margin, a_safe, reach)
            if cap >= need and abs(trial - u) < closest:
                best_u, best_cap, closest = trial, cap, abs(trial - u)
            if cap > fallback_cap:
                fallback_u, fallback_cap = trial, cap
        if closest == np.inf:
            best_u, best_cap = fallback_u, fallback_cap
    u = best_u
    # the speed loop aims below the cap, so that the hard limit on a rarely has to act
    if SAFETY_TARGET_SHARE * best_cap < v_d:
        v_d = SAFETY_TARGET_SHARE * best_cap
        a = -k_v * (v - v_d)
    a = min(a, (best_cap - v) / dt)
    a = min(max(a, -a_max), a_max)
    a = min(max(a, -v / dt), (v_max - v) / dt)
    return u, a, e, v_d, True


@njit(cache=True)
def _body_free(blocked, h, x0, y0, x1, y1, radius):
    if radius <= 0.0:
        return _segment_free(blocked, h, x0, y0, x1, y1)
    return _clearance(blocked, h, x1, y1, 2.0 * radius) >= radius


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
        (capped at :data:`CLEARANCE_REPORT_CAP_M`) [m].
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
    return min(cfg.control_period_s, resolution_m / (4.0 * cfg.max_speed_m_s))


def simulate_robot(
    field: PotentialField,
    start_m,
    goal_m,
    heading_rad: float,
    cfg: RobotConfig,
    goal_tolerance_m: float,
    max_time_s: float,
    launch_radius_m: float = 0.0,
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
    """
    op = field.operator
    h = op.resolution_m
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
            cfg.radius_m,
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
        cfg.radius_m,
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


def run_robot_on_planner(ctx, planner_result, start_m, goal_m) -> RobotRun:
    """The robot of the scenario's ``robot`` section on one planner's field of a pair.

    It launches towards the planner's chosen point of S (the rho maximum, eq. 8);
    `ctx` is the :class:`~hpfcan.pipeline.PlanningContext`, `planner_result` a
    :class:`~hpfcan.pipeline.PlannerResult`.
    """
    cfg = ctx.cfg.robot
    path = planner_result.trajectory
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(goal_m, dtype=float)
    if path.status == "start_blocked":
        state = np.zeros((1, len(ROBOT_COLUMNS)))
        state[0, 1:3] = start
        return RobotRun(
            state,
            "start_blocked",
            control_period_s(cfg, ctx.workspace.resolution_m),
            cfg.radius_m,
            0.0,
            float(np.hypot(*(start - goal))),
        )
    tolerance = cfg.goal_tolerance_m or ctx.goal_tolerance_m
    max_time = cfg.max_time_s or ctx.max_length_m / cfg.max_speed_m_s
    return simulate_robot(
        planner_result.field,
        start,
        goal,
        math.radians(path.start_angle_deg),
        cfg,
        goal_tolerance_m=tolerance,
        max_time_s=max_time,
        launch_radius_m=ctx.cfg.planner.start_radius_m,
    )


def clearance_m(field: PotentialField, xy_m: np.ndarray, cap_m: float = CLEARANCE_REPORT_CAP_M):
    """Distance (K,) [m] from points (K, 2) to the nearest cell outside the field's region."""
    op = field.operator
    pts = np.ascontiguousarray(np.asarray(xy_m, dtype=float).reshape(-1, 2))
    return _clearance_many(~op.in_region, op.resolution_m, pts, float(cap_m))
