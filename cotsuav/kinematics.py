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

:func:`shape_step` is that shaping, one sample at a time: the reference velocity moves toward
the target with its acceleration limited by ``accel`` (m/s^2) and, with a jerk limit, the
acceleration itself changing by at most ``jerk`` (m/s^3) a sample and asked for along
:func:`braking_curve` (so it falls to zero as the reference arrives, without overshoot).
The built-in vehicle shapes its commands with it and the Hammerstein model of
:mod:`cotsuav.identification.hammerstein` simulates an autopilot's limits with it;
:func:`shape_series` runs it over a whole series.
"""

from __future__ import annotations

import math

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


def shape_step(
    ref: np.ndarray,
    ref_accel: np.ndarray,
    target: np.ndarray,
    dt: float,
    accel: np.ndarray,
    jerk: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One sample of the command shaping (module docstring), elementwise.

    Parameters
    ----------
    ref, ref_accel : ndarray
        Reference velocity (m/s) and its acceleration (m/s^2) after the previous sample.
    target : ndarray
        Velocity the reference moves toward (m/s).
    dt : float
        Sample period (s).
    accel : ndarray
        Acceleration limit (m/s^2), > 0.
    jerk : ndarray, optional
        Jerk limit (m/s^3), > 0; ``inf`` where an element has none. None: no jerk limit
        anywhere (the reference then moves at most ``accel * dt`` a sample).

    Returns
    -------
    ref, ref_accel : ndarray
        The new reference (m/s) and its acceleration (m/s^2).
    """
    if jerk is None:
        step = accel * dt
        new = ref + np.clip(target - ref, -step, step)
        return new, (new - ref) / dt
    finite = np.isfinite(jerk)
    j = jerk if finite.all() else np.where(finite, jerk, 1.0)
    # Acceleration wanted: what still lets it fall to zero at the jerk limit by the time
    # the reference reaches the target (slope jerk/accel near zero, as autopilots use).
    wanted = np.clip(braking_curve(target - ref, j / accel, j), -accel, accel)
    jstep = j * dt
    new_accel = ref_accel + np.clip(wanted - ref_accel, -jstep, jstep)
    new = ref + new_accel * dt
    if finite.all():
        return new, new_accel
    rate_ref, rate_accel = shape_step(ref, ref_accel, target, dt, accel)
    return np.where(finite, new, rate_ref), np.where(finite, new_accel, rate_accel)


def shape_series(
    target: np.ndarray,
    dt: float,
    accel: np.ndarray,
    jerk: np.ndarray | None = None,
    ref0: np.ndarray | float = 0.0,
) -> np.ndarray:
    """The shaped reference (m/s) for a target series, started at rest at ``ref0``.

    Parameters
    ----------
    target : ndarray, shape (T, ...)
        Target velocity (m/s) per sample; the trailing axes are independent series.
    dt : float
        Sample period (s).
    accel, jerk : ndarray
        Limits (m/s^2, m/s^3) as in :func:`shape_step`, broadcast against ``target[0]``.
    ref0 : ndarray or float
        Reference before the first sample (m/s), at rest.

    Returns
    -------
    ndarray, shape (T, ...)
        The reference after each sample (what :func:`shape_step` returns for it).
    """
    target = np.asarray(target, dtype=float)
    if jerk is not None and target.ndim == 2:
        finite = np.isfinite(np.broadcast_to(jerk, target.shape[1:]))
        if not finite.all() and finite.any():  # each group alone: one branch a sample
            out = np.empty_like(target)
            width = target.shape[1:]
            a, j, r0 = (np.broadcast_to(np.asarray(v, float), width) for v in (accel, jerk, ref0))
            out[:, finite] = shape_series(target[:, finite], dt, a[finite], j[finite], r0[finite])
            out[:, ~finite] = shape_series(target[:, ~finite], dt, a[~finite], None, r0[~finite])
            return out
    out = np.empty_like(target)
    ref = np.broadcast_to(np.asarray(ref0, dtype=float), target.shape[1:]).copy()
    ref_accel = np.zeros_like(ref)
    width = ref.shape
    a = np.broadcast_to(np.asarray(accel, dtype=float), width)
    if ref.size == 1:  # one series: Python floats, a tenth of numpy's cost per operation
        j1 = None if jerk is None else float(np.asarray(jerk, dtype=float).reshape(-1)[0])
        one = _shape_one(target.reshape(-1).tolist(), dt, float(a.reshape(-1)[0]), j1, ref)
        return np.asarray(one, dtype=float).reshape(target.shape)
    # shape_step's arithmetic with its constants taken out of the loop and every operation
    # written into buffers allocated once: the same values in the same order, so the same
    # numbers (a Python step per sample is what the identification's limit fits pay for,
    # and on a few dozen columns it is numpy's per-call overhead that costs, not the work).
    if jerk is not None and not np.isfinite(jerk).any():
        jerk = None  # shape_step's rate limit where no element has a jerk limit
    if jerk is None:
        step = a * dt
        low = -step
        x = np.empty_like(ref)
        for k in range(len(target)):
            np.subtract(target[k], ref, out=x)
            np.maximum(x, low, out=x)
            np.minimum(x, step, out=x)
            ref += x
            out[k] = ref
        return out
    if not np.isfinite(jerk).all():  # a mix within one series (only ndim != 2 gets here)
        for k in range(len(target)):
            ref, ref_accel = shape_step(ref, ref_accel, target[k], dt, accel, jerk)
            out[k] = ref
        return out
    j = np.broadcast_to(np.asarray(jerk, dtype=float), width)
    k_lin = j / a
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        corner = j / k_lin**2
        offset = (j / k_lin) ** 2
    jstep = j * dt
    low_a, low_j, two_j = -a, -jstep, 2.0 * j
    x, size, brake, wanted = (np.empty_like(ref) for _ in range(4))
    outer = np.empty(width, dtype=bool)
    for k in range(len(target)):
        # braking_curve(x, k_lin, j) clipped to +-a, as shape_step asks for it
        np.subtract(target[k], ref, out=x)
        np.abs(x, out=size)
        np.multiply(two_j, size, out=brake)
        brake -= offset
        np.maximum(brake, 0.0, out=brake)
        np.sqrt(brake, out=brake)
        np.copysign(brake, x, out=brake)  # np.sign(x) * brake where it is used (x != 0)
        np.greater(size, corner, out=outer)
        np.multiply(k_lin, x, out=wanted)
        np.copyto(wanted, brake, where=outer)
        np.maximum(wanted, low_a, out=wanted)
        np.minimum(wanted, a, out=wanted)
        # the acceleration toward it by at most the jerk step, then the reference
        wanted -= ref_accel
        np.maximum(wanted, low_j, out=wanted)
        np.minimum(wanted, jstep, out=wanted)
        ref_accel += wanted
        np.multiply(ref_accel, dt, out=wanted)
        ref += wanted
        out[k] = ref
    return out


def _shape_one(
    target: list[float], dt: float, accel: float, jerk: float | None, ref0: np.ndarray
) -> list[float]:
    """:func:`shape_series` of one series in Python floats: the same operations in the same
    order as its array loop (IEEE doubles both), so the same numbers. The value clipped goes
    first in every ``max`` and ``min``: Python's keep a NaN there, as numpy's do anywhere."""
    ref, ref_accel = float(ref0.reshape(-1)[0]), 0.0
    out = []
    if jerk is None or not math.isfinite(jerk):
        step = accel * dt
        for value in target:
            ref = ref + min(max(value - ref, -step), step)
            out.append(ref)
        return out
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # accel may be inf
        k_lin = np.float64(jerk) / accel
        corner, offset = float(jerk / k_lin**2), float((jerk / k_lin) ** 2)
    k_lin = float(k_lin)
    jstep, two_j = jerk * dt, 2.0 * jerk
    for value in target:
        x = value - ref
        size = abs(x)
        brake = math.sqrt(max(two_j * size - offset, 0.0))
        brake = brake if x > 0 else -brake if x < 0 else 0.0 * brake  # np.sign(x) * brake
        wanted = brake if size > corner else k_lin * x
        wanted = min(max(wanted, -accel), accel)
        ref_accel = ref_accel + min(max(wanted - ref_accel, -jstep), jstep)
        ref = ref + ref_accel * dt
        out.append(ref)
    return out
