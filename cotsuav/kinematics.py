"""Braking curves shared by the vehicles' command shapers and the controllers' surfaces.

:func:`braking_curve` is the speed from which a body can still stop within a distance when
it brakes with a constant deceleration, joined to a straight line near zero so it is smooth:

    f(x) = k x                                    for |x| <= a / k^2
    f(x) = sign(x) sqrt(2 a |x| - (a / k)^2)      beyond

Both pieces meet with the same value ``a / k`` and the same slope ``k`` at ``|x| = a / k^2``.
Following ``x' = -f(x)`` brakes at exactly ``a`` on the outer branch and decays at rate ``k``
on the inner one. Autopilots shape their velocity setpoints this way (acceleration toward the
target velocity, limited by the jerk), and the sliding surface of
:class:`~cotsuav.control.smc.SlidingModeController` bends the same way far from the target.
"""

from __future__ import annotations

import numpy as np


def _outer(x: np.ndarray, k: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """``x, k, a`` as float arrays of one shape, and where ``x`` is on the braking branch."""
    x = np.asarray(x, dtype=float)
    k = np.broadcast_to(np.asarray(k, dtype=float), x.shape)
    a = np.broadcast_to(np.asarray(a, dtype=float), x.shape)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        outer = np.isfinite(a) & (np.abs(x) > a / k**2)
    return x, k, a, outer


def braking_curve(x: np.ndarray, k: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``f(x)`` above (units of ``k x``), elementwise; ``a = inf`` gives the line ``k x``."""
    x, k, a, outer = _outer(x, k, a)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        brake = np.sign(x) * np.sqrt(np.maximum(2.0 * a * np.abs(x) - (a / k) ** 2, 0.0))
    return np.where(outer, brake, k * x)


def braking_slope(x: np.ndarray, k: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``f'(x)``: ``k`` on the line, ``a / |f(x)|`` on the braking branch."""
    x, k, a, outer = _outer(x, k, a)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        slope = a / np.abs(braking_curve(x, k, a))
    return np.where(outer, slope, k)
