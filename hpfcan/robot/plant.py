"""The differential-drive plant (eq. 21) and its exact zero-order-hold step.

Plant (eq. 21), state ``(x, y, theta, v)`` [m, m, rad, m/s], inputs turn rate ``u`` [rad/s]
and acceleration ``a`` [m/s^2]::

    xdot = v cos theta,   ydot = v sin theta,   thetadot = u,   vdot = a.

Integration: a sampled-data (digital) controller. The inputs are held over each control
period dt (zero-order hold) and the plant is integrated *exactly* over the period
(:func:`zoh_step`, closed-form arcs), so the only approximation is the sampling itself, as on a
real robot. ``dt = min(control_period_s, h / (4 v_max))``: the guidance is sampled at least
four times per grid cell (the streamline tracer's step rule), and ``k dt <= 0.5`` (enforced
by the config) keeps each sampled loop ``e_{n+1} = e_n - k dt sin e_n`` close to the
continuous design. Halving dt moves the path by a fraction of a cell (tested).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["zoh_step"]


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


#: Below this turn per step |u tau| [rad] the exact arc is replaced by its chord.
_STRAIGHT_ARC = 1e-4
