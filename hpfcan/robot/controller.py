"""Law A: the velocity-attractor controller that tracks the HPF guidance field.

Guidance: the paper's virtual velocity attractor
``G(p) = s(p) d(p)`` with the direction ``d = -grad phi / |grad phi|`` of the interpolated
staggered gradient (the kernels of :mod:`hpfcan.planning.trajectory`) and a desired speed ``s(p) >=
0``.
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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hpfcan.planning.trajectory import _interp_faces, _is_free, _segment_free
from hpfcan.robot.plant import _wrap
from hpfcan.robot.safety import (
    _FALLBACK_U,
    _FALLBACK_UMAX,
    SAFETY_BRAKE_SHARE,
    SAFETY_TARGET_SHARE,
    _cap_after,
)

__all__ = ["CURVATURE_BASE_CELLS", "FEEDFORWARD_BASE_CELLS"]

#: Bends are measured as the heading change over this many cells of streamline: shorter windows
#: count the kinks of the cell-wise bilinear interpolation as bends (with 2 cells the desired
#: speed jumped by a third from one period to the next on the shipped scenario).
CURVATURE_BASE_CELLS = 4


#: The feedforward derivative of theta_d along the heading is a difference over this many cells.
FEEDFORWARD_BASE_CELLS = 1.0


#: Preview steps per bend-measuring base.
_STEPS_PER_BASE = 4


#: Share of max_accel_m_s2 the bend preview plans to brake with.
_BRAKE_SHARE = 0.5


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
