"""Time-optimal bound: the fastest rest-to-rest move under the same velocity saturation.

For ``y' = (K u - y) / tau`` with ``|u| <= U`` the minimum-time rest-to-rest move over a
distance ``D`` is bang-bang with one switch (Pontryagin; the system is first order in ``y``
plus the integrator to position): ``u = +U`` for ``t1``, then ``u = -U`` until ``y = 0``
after a further ``t2 = tau ln(2 - exp(-t1/tau))``. With ``V = K U``::

    D(t1) = V (t1 - tau (1 - exp(-t1/tau))) - V t2 + (y1 + V) tau (1 - exp(-t2/tau)),
    y1 = V (1 - exp(-t1/tau))

``D(t1)`` grows monotonically, so ``t1`` follows by root finding. Axes move independently
with their own saturation, so a 3-D move's bound is the slowest axis's.

A vehicle whose autopilot also limits the acceleration to ``a`` cannot beat the rest-to-rest
time of a double integrator with ``|v| <= V`` and ``|v'| <= a`` either:
``D / V + V / a`` when ``D >= V^2 / a`` (it reaches ``V``), else ``2 sqrt(D / a)``. With an
acceleration limit the bound is the larger of the two, each a time no vehicle with both
limits can beat.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..control.design import AXES


def _distance(t1: float, v: float, tau: float) -> tuple[float, float]:
    y1 = v * (1.0 - math.exp(-t1 / tau))
    t2 = tau * math.log(2.0 - math.exp(-t1 / tau))
    d1 = v * (t1 - tau * (1.0 - math.exp(-t1 / tau)))
    d2 = -v * t2 + (y1 + v) * tau * (1.0 - math.exp(-t2 / tau))
    return d1 + d2, t2


def min_time_1d(
    distance: float, gain: float, tau: float, u_max: float, accel_limit: float | None = None
) -> float:
    """Minimum time (s) to move ``|distance|`` (m) from rest to rest on ``K/(1+tau s)`` with
    ``|u| <= u_max`` (m/s) and, if given, ``|y'| <= accel_limit`` (m/s^2)."""
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    v = gain * u_max
    hi = d / v + 10 * tau
    t1 = brentq(lambda t: _distance(t, v, tau)[0] - d, 1e-12, hi, xtol=1e-10)
    first_order = t1 + _distance(t1, v, tau)[1]
    if accel_limit is None:
        return first_order
    a = float(accel_limit)
    double_integrator = d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)
    return max(first_order, double_integrator)


def min_time_3d(
    delta: np.ndarray,
    gains: np.ndarray,
    taus: np.ndarray,
    u_max: np.ndarray,
    accel_limits: np.ndarray | None = None,
) -> float:
    """Bound (s) of a 3-D move ``delta`` (m): the slowest axis (``accel_limits`` per axis,
    m/s^2, None or NaN for none)."""

    def limit(i: int) -> float | None:
        if accel_limits is None or not np.isfinite(accel_limits[i]):
            return None
        return float(accel_limits[i])

    return max(min_time_1d(delta[i], gains[i], taus[i], u_max[i], limit(i)) for i in range(3))


def move_bound(
    model: dict,
    ctrl_section: dict,
    delta: np.ndarray,
    accel_limits: np.ndarray | None = None,
) -> float:
    """:func:`min_time_3d` of a move ``delta`` (m) for a model file's axes (``gain``,
    ``time_constant_s``) under a controller section's velocity limits (``u_max``, m/s)."""
    u_max = np.array([float(ctrl_section[a]["u_max"]) for a in AXES])
    gains = np.array([model["axes"][a]["gain"] for a in AXES])
    taus = np.array([model["axes"][a]["time_constant_s"] for a in AXES])
    return min_time_3d(np.asarray(delta, dtype=float), gains, taus, u_max, accel_limits)
