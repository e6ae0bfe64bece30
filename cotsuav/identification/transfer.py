"""A fitted structure (:mod:`.fit`) as a transfer function: its coefficients in python-control
order, its real time constants, the first order of the same first moment, and the tracking
loop's stability. Parameters by :mod:`.fit`'s names (``gain``, ``tau``, ``wn``, ...)."""

from __future__ import annotations

import numpy as np


def tracking_stable(p: dict[str, float]) -> bool:
    """Whether a tracking loop's ``T s^3 + s^2 + kv s + kv kp`` is stable (Routh: ``T kp < 1``)."""
    return bool(p["accel_lag"] * p["kp"] < 1.0)


def equivalent_time_constant(structure: str, p: dict[str, float]) -> float:
    """The first-order time constant with the same first moment (mean delay of the impulse
    response): ``tau``, ``2 zeta / wn``, or ``tau + b - a`` for the dipole.

    A lead pair (``a > b``) overshoots: its first moment is shorter than its rise, down to
    below zero, so it is the fast ``tau`` instead (what the rise shows; the time-optimal bound
    and the tables read it)."""
    if structure == "first_order":
        return p["tau"]
    if structure == "first_order_dipole":
        return max(p["tau"] + p["slow"] - p["zero"], p["tau"])
    if structure == "second_order_zero":
        return max(2 * p["zeta"] / p["wn"] - p["zero"], 1e-3)
    if structure == "tracking_loop":  # the loop tracks with no mean lag: its reference's
        return p["lag"]
    return 2 * p["zeta"] / p["wn"]


def time_constants(structure: str, p: dict[str, float]) -> list[float]:
    """Real pole time constants (s), slowest first; under-damped: the equivalent one."""
    if structure == "first_order":
        return [p["tau"]]
    if structure == "first_order_dipole":
        return sorted([p["tau"], p["slow"]], reverse=True)
    if structure == "tracking_loop":
        poles = np.roots(denominator(structure, p))
        real = [-1.0 / float(r.real) for r in poles if abs(r.imag) <= 1e-9 * abs(r) and r.real < 0]
        return sorted(real, reverse=True)
    wn, z = p["wn"], p["zeta"]
    if z < 1.0:
        return [2 * z / wn]
    r = np.sqrt(z * z - 1.0)
    return sorted([1.0 / (wn * (z - r)), 1.0 / (wn * (z + r))], reverse=True)


def numerator(structure: str, p: dict[str, float]) -> list[float]:
    """Numerator coefficients (python-control order) that go with :func:`denominator`."""
    if structure in ("first_order_dipole", "second_order_zero"):
        return [p["gain"] * p["zero"], p["gain"]]
    if structure == "tracking_loop":  # N / (kv kp), constant term 1
        kvkp = p["kv"] * p["kp"]
        return [p["gain"] / kvkp, p["gain"] / p["kp"], p["gain"]]
    return [p["gain"]]


def denominator(structure: str, p: dict[str, float]) -> list[float]:
    """Denominator coefficients (python-control order, constant term 1)."""
    if structure == "first_order":
        return [p["tau"], 1.0]
    if structure == "first_order_dipole":
        return [p["tau"] * p["slow"], p["tau"] + p["slow"], 1.0]
    if structure == "tracking_loop":  # (T s^3 + N)(1 + L s) / (kv kp)
        kvkp = p["kv"] * p["kp"]
        d3 = np.array([p["accel_lag"], 1.0, p["kv"], kvkp]) / kvkp
        return [float(c) for c in np.polymul(d3, [p["lag"], 1.0])]
    return [1.0 / p["wn"] ** 2, 2 * p["zeta"] / p["wn"], 1.0]
