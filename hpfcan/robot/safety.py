"""The safety filter: braking caps that keep the robot's body out of obstacles.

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
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hpfcan.planning.trajectory import _segment_free
from hpfcan.robot.plant import zoh_step

__all__ = ["SAFETY_BRAKE_SHARE", "SAFETY_TARGET_SHARE"]

#: Share of max_accel_m_s2 the safety cap may rely on for braking; the rest stays available
#: to the speed loop.
SAFETY_BRAKE_SHARE = 0.8


#: Share of the braking cap the speed loop aims at (the cap itself is a hard limit).
SAFETY_TARGET_SHARE = 0.8


#: Turn rates the safety filter tries when the law's u is unsafe:
#: ``_FALLBACK_U[k] u + _FALLBACK_UMAX[k] u_max`` (u/2, 0, +-u_max/2, +-u_max).
_FALLBACK_U = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0)


_FALLBACK_UMAX = (0.0, 0.0, 0.5, -0.5, 1.0, -1.0)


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
def _cap_after(blocked, h, x, y, theta, v, u, dt, margin, a_safe, reach):
    """Braking speed cap at the position and heading reached after one period at turn rate u."""
    qx, qy, heading, _ = zoh_step(x, y, theta, v, u, 0.0, dt)
    return _approach_speed_cap(
        blocked, h, qx, qy, math.cos(heading), math.sin(heading), margin, a_safe, reach
    )


@njit(cache=True)
def _body_free(blocked, h, x0, y0, x1, y1, radius):
    if radius <= 0.0:
        return _segment_free(blocked, h, x0, y0, x1, y1)
    return _clearance(blocked, h, x1, y1, 2.0 * radius) >= radius
