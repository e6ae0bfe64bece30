"""The first order and the tracking loop refitted led by the steps, through the limiter
(beyond the paper).

Through an autopilot's command shaping the linear part is fitted on the sines and the limits
on the steps holding it (:mod:`.limits`), one after the other, and along the limits' valley
the linear part's lag trades with the jerk limiter's. The steps see both. So where the axis
has a limiter, the first order's parameters are fitted again on the sines and the steps
together, the steps' residuals weighed :data:`~.slow_pair.STEP_LEAD` times (as the dipole's
led fit), through the limits as estimated; :func:`~.by_steps.structure_by_steps` keeps the refit
where its step error, simulated through the limiter, is below ``STEP_ORDER_GAIN`` times the
chosen first order's, or ``LED_OVER_ORDER_GAIN`` times another order's the steps chose
(ArduCopter SITL's x at ``WPNAV_ACCEL=500``: K 0.95 -> 0.99, d 0.15 -> 0.11 s, its steps
4.3 -> 2.0 % MAPD, the sines' rms log error 0.10 -> 0.15).

Each step's command is shaped once, at the sines' gain ``K0``: the shaper is homogeneous
(shaping ``K u`` with ``(a, j)`` is ``K`` times shaping ``u`` with ``(a/K, j/K)``), so while
the refit's gain moves by a few per cent its steps see the same reference; the refit's step
error is then simulated exactly.

**With the limits.** Holding the limits as estimated on the sines' first order leaves a fixed
point: the limits fitted holding a linear part, that linear part refitted holding them. Where
the limiter has a jerk limit (its lag ``a / j`` part of the linear part's), the refit then
goes on to fit the acceleration limit and that lag with the linear part, the steps simulated
through the limiter at each step of the search (:func:`_refit_with_limits`; the lag held in
:data:`~.limits.LAG_BAND` of the held refit's own, as :mod:`.limits` holds it). The limits
in the model file are then estimated again on the linear part kept, as before. ArduCopter
SITL's x, every recording on hand (README, "The limits fitted with the linear part"): with
the limits held, ``WPNAV_ACCEL`` 3.5-6 m/s^2 read 5-16 % low (at ``WPNAV_ACCEL=600``,
``PSC_JERK_XY=6``: ``tau`` 0.945 s, 5.29 m/s^2 and 5.3 m/s^3); fitted together, 7 % low to
4 % high (there 1.02 s, 6.14 and 6.1). The joint refit is kept where it costs the sines no
more than :data:`SINE_COST`; else the refit with the limits held (ArduCopter SITL's z at
``WPNAV_ACCEL_Z=60``, whose first order the joint refit bends 2.7 x off the sines).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from ..kinematics import shape_series
from .bootstrap import Linearized
from .entry import linear_entry
from .fit import Fit, bounds, fit_structure, pack, sine_residual, unpack
from .hammerstein import shaper_lag
from .limits import LAG_BAND, linear_lag
from .slow_pair import FIT_TOL, STEP_LEAD, StepData, run_groups, step_residuals
from .transfer import tracking_stable

#: The orders refitted so (the dipole has its own led fit, :mod:`.slow_pair`). The second
#: order was tried too: on ArduCopter SITL's z it cut the steps' error and validated worse
#: once the limits were estimated again on it (``tests/data/arducopter_sitl_z_quick``: 3.8 ->
#: 4.4 % MAPD, its limit 1.10 -> 1.22 m/s^2 for 1.0).
REFITTED = ("first_order", "tracking_loop")
#: The refit may cost the sines this much of the order's rms log error, no more: the steps
#: move the fit within the structure's own misfit, not off the sines (ArduCopter SITL:
#: 1.4-2.05 x, the 2.05 at ``WPNAV_ACCEL=500`` with the limiter's lag held in its band,
#: :mod:`.limits`, where without the refit its x validated at 4.2 % against 0.9 %; an exact
#: first order behind a clipped command, whose clip the limits read as an acceleration
#: limit: tau 0.50 -> 0.35 s, 25 x).
SINE_COST = 2.5
#: ... or this rms log error (0.17 dB, 1.1 deg), whichever is more: a structure that fits the
#: sines within their own precision leaves its refit no room at any multiple of that. The
#: tracking loop does so where a low limit gates all but the lowest sines: 0.2-0.8 % rms on 9
#: of 49 ArduCopter SITL recordings, which the steps then lead (``WPNAV_ACCEL_Z=50``, three
#: recordings: 2.9-3.5 / 4.9-5.6 -> 1.0-1.7 / 1.25-2.45 % MAPD); and on a simulated loop
#: (``tests/test_tracking_loop.py``: 0.08 %) the shaper simulated at the data's period lags
#: ``a / j - dt / 2`` in the small signal (0.481 s for 0.5 there), which the chain's ``a / j``
#: cannot meet both ways: the led refit costs the sines 1.4 % rms.
SINE_FLOOR_LOG = 0.02
#: The joint refit's acceleration limit stays within this factor of the one it starts from
#: (the limits' estimate on the sines' first order), and its tolerances (relative): each of
#: its steps simulates the limiter, a Python step per sample.
ACCEL_SPAN = 2.0
JOINT_TOL = 1e-3
#: Relative step of its Jacobian's forward differences.
FD_STEP = 1e-3


def refit_led(
    fit: Fit,
    data: list[StepData],
    sines: tuple[np.ndarray, np.ndarray, np.ndarray],
    limits: dict,
    with_limits: bool = True,
    from_sines: bool = False,
) -> tuple[Fit, dict] | None:
    """``fit``'s parameters fitted again on the sines ``(omega, log_h, weight)`` and the step
    runs ``data`` through ``limits`` (``accel_limit_mps2``, ``jerk_limit_mps3``; module
    docstring), and the limits it was fitted through: with a jerk limit, fitted with it, else
    ``limits``'. None for another structure, without an acceleration limit, or where the
    refit costs the sines more than :data:`SINE_COST` (or :data:`SINE_FLOOR_LOG`).
    ``from_sines``: the joint refit starts from ``fit`` itself first, and only where that
    one is not kept from the refit holding the limits (which is then fitted)."""
    accel, jerk = limits.get("accel_limit_mps2"), limits.get("jerk_limit_mps3")
    if fit.structure not in REFITTED or not accel:
        return None
    sine_f = sine_residual(fit.structure, *sines)
    lo, hi = (np.array(b, dtype=float) for b in bounds(fit.structure))
    x0 = np.clip(pack(fit.structure, fit.params), lo + 1e-9, hi - 1e-9)
    held = {"accel_limit_mps2": accel, "jerk_limit_mps3": jerk}
    groups = run_groups(len(sines[0]), data)
    n = len(sines[0])

    def kept(x: np.ndarray, used: dict, lin: Linearized) -> tuple[Fit, dict] | None:
        sine_mse = float(np.mean(sine_f(x) ** 2) * 2)  # real and imaginary parts
        if sine_mse > max(SINE_COST**2 * fit.mse, SINE_FLOOR_LOG**2):
            return None
        params = {k: float(v) for k, v in unpack(fit.structure, x).items()}
        return Fit(fit.structure, params, sine_mse, fit.fixed, lin), used

    lag = None if jerk is None else shaper_lag(limits, np.array([accel]), np.array([jerk]))
    joint = with_limits and lag is not None  # a jerk limit whose lag the linear part holds

    def fitted_with_limits(start: np.ndarray) -> tuple[Fit, dict] | None:
        x, used, res, (jlo, jhi) = _refit_with_limits(
            fit.structure, start, data, sine_f, accel, jerk
        )
        return kept(x, used, _linearized(res, len(x0), groups, n, jlo, jhi))

    if joint and from_sines:
        found = fitted_with_limits(x0)
        if found is not None:
            return found
    held_res = _refit_held(fit, x0, data, sine_f, held)
    if joint:  # fitted together, from the held refit
        found = fitted_with_limits(held_res.x)
        if found is not None:
            return found
    return kept(held_res.x, held, _linearized(held_res, len(x0), groups, n, lo, hi))


def tracking_led(
    data: list[StepData],
    sines: tuple[np.ndarray, np.ndarray, np.ndarray],
    limits: dict,
) -> tuple[Fit, dict] | None:
    """The tracking loop (:mod:`.fit`) fitted on the sines ``(omega, log_h, weight)``, then
    led by the step runs ``data`` through ``limits`` (:func:`refit_led`), and the limits it
    was fitted through. None where a fit is unstable or every refit costs the sines more than
    :data:`SINE_COST` (or :data:`SINE_FLOOR_LOG`).

    The loop is an autopilot's position controller tracking its shaped reference with the
    reference's acceleration fed forward (ArduCopter's ``AC_PosControl``), so the sines alone
    see it behind the shaper's small-signal lag, which the limits' jerk shares: the steps lead
    both, as they lead the first order."""
    track = fit_structure("tracking_loop", *sines)
    if not tracking_stable(track.params):
        return None
    led = refit_led(track, data, sines, limits, from_sines=True)
    return led if led is not None and tracking_stable(led[0].params) else None


def _linearized(res, n: int, groups: np.ndarray, sine_runs: int, lo, hi) -> Linearized:
    """A least-squares result at its solution, for the bootstrap (:class:`Linearized`)."""
    return Linearized(res.x, n, res.fun, np.asarray(res.jac), groups, sine_runs, lo, hi)


def _refit_held(fit: Fit, x0: np.ndarray, data: list[StepData], sine_f, limits: dict):
    """The least squares of the packed parameters refitted from ``x0`` with ``limits`` held:
    each step's command shaped once, at the sines' gain (module docstring)."""
    accel, jerk = limits["accel_limit_mps2"], limits["jerk_limit_mps3"]
    k0 = float(fit.params["gain"])
    lag = shaper_lag(limits, np.array([accel]), None if jerk is None else np.array([jerk]))
    shaped = []
    for d in data:
        dt = float(d.t[1] - d.t[0])
        ref = shape_series(k0 * d.cmd, dt, accel, jerk, ref0=k0 * d.start_cmd)
        shaped.append(replace(d, cmd=ref / k0))
    lo, hi = (np.array(b, dtype=float) for b in bounds(fit.structure))

    def entry(x: np.ndarray) -> dict:
        e = linear_entry(Fit(fit.structure, unpack(fit.structure, x), 0.0))
        if lag is not None:  # the shaper's small-signal lag divided out, as the chain does
            e["num"] = list(np.polymul(e["num"], [float(lag[0]), 1.0]))
        return e

    def f(x: np.ndarray) -> np.ndarray:
        return np.concatenate([sine_f(x), STEP_LEAD * step_residuals(entry(x), shaped)])

    return least_squares(f, x0, bounds=(lo, hi), diff_step=1e-3, ftol=FIT_TOL, xtol=FIT_TOL)


def _refit_with_limits(
    structure: str,
    x0: np.ndarray,
    data: list[StepData],
    sine_f,
    accel: float,
    jerk: float,
) -> tuple[np.ndarray, dict, object, tuple[np.ndarray, np.ndarray]]:
    """The packed parameters and the limits fitted together from ``x0`` and ``(accel,
    jerk)`` (module docstring, "With the limits"): the parameters, the limits in the axis
    entry's keys, the least-squares result and its bounds.

    The search's vector is ``x``, then ``ln`` of the acceleration limit in command units
    (``a / K``: the shaper is homogeneous, so the shaped commands do not move with ``K``) and
    of the limiter's rate ``k = j / a`` (1/s), its lag ``1 / k`` in :data:`~.limits.LAG_BAND`
    of the starting linear part's. So only the last two move the shaping: the Jacobian's
    columns for the others reuse the shaping at ``x``.
    """
    n = len(x0)
    shaper = _Shaper(data)

    def residuals(x: np.ndarray, shaped: list[StepData]) -> np.ndarray:
        e = linear_entry(Fit(structure, unpack(structure, x[:n]), 0.0))
        e["num"] = list(np.polymul(e["num"], [float(np.exp(-x[n + 1])), 1.0]))  # lag out
        return np.concatenate([sine_f(x[:n]), STEP_LEAD * step_residuals(e, shaped)])

    lo, hi = (np.array(b, dtype=float) for b in bounds(structure))
    lo, hi = np.minimum(lo, x0 - 1e-9), np.maximum(hi, x0 + 1e-9)
    k0 = float(unpack(structure, x0)["gain"])
    lag0 = linear_lag(linear_entry(Fit(structure, unpack(structure, x0), 0.0)))
    log_a, span = np.log(accel / k0), np.log(ACCEL_SPAN)
    rate_lo, rate_hi = -np.log(LAG_BAND[1] * lag0), -np.log(LAG_BAND[0] * lag0)
    lo = np.append(lo, [log_a - span, rate_lo])
    hi = np.append(hi, [log_a + span, rate_hi])
    start = np.clip(np.append(x0, [log_a, np.log(jerk / accel)]), lo + 1e-9, hi - 1e-9)

    def moved(x: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """``x`` moved along each axis by its forward-difference step (inside the bounds)."""
        h = FD_STEP * np.maximum(1.0, np.abs(x))
        h = np.where(x + h > hi, -h, h)
        return [x + np.eye(len(x))[i] * h[i] for i in range(len(x))], h

    def shaped(x: np.ndarray) -> list[list[StepData]]:
        """The steps shaped at ``x`` and at its two limit-moved neighbours, in one pass: the
        Jacobian at an accepted point then shapes nothing (the pass costs the same for 3)."""
        pairs = [(m[n], m[n + 1]) for m in [x, *moved(x)[0][n:]]]
        return shaper.get(pairs)

    def f(x: np.ndarray) -> np.ndarray:
        return residuals(x, shaped(x)[0])

    def jac(x: np.ndarray) -> np.ndarray:
        steps, h = moved(x)
        at = shaped(x)
        base = residuals(x, at[0])
        cols = [residuals(m, at[0]) for m in steps[:n]]
        cols += [residuals(m, sh) for m, sh in zip(steps[n:], at[1:], strict=True)]
        return np.stack([(c - base) / hk for c, hk in zip(cols, h, strict=True)], axis=1)

    res = least_squares(f, start, jac=jac, bounds=(lo, hi), ftol=JOINT_TOL, xtol=JOINT_TOL)
    gain, a_cmd, rate = float(unpack(structure, res.x[:n])["gain"]), *np.exp(res.x[n:])
    accel_fit = gain * float(a_cmd)
    used = {"accel_limit_mps2": accel_fit, "jerk_limit_mps3": accel_fit * float(rate)}
    return res.x[:n], used, res, (lo, hi)


class _Shaper:
    """The step runs' commands shaped by the limiter, in command units (``a / K``, with the
    rate ``k = j / a``), for many pairs ``(ln a, ln k)`` in one pass, and remembered."""

    def __init__(self, data: list[StepData]) -> None:
        self.data = data
        self.groups: dict[float, list[int]] = {}  # runs by sample period: one pass each
        for i, d in enumerate(data):
            dt = float(d.t[1] - d.t[0])
            key = next((k for k in self.groups if abs(k - dt) <= 1e-9 * dt), dt)
            self.groups.setdefault(key, []).append(i)
        self.done: dict[tuple[float, float], list[StepData]] = {}

    def get(self, pairs: list[tuple[float, float]]) -> list[list[StepData]]:
        todo = list(dict.fromkeys(p for p in pairs if p not in self.done))
        if todo:
            out: list[dict[int, np.ndarray]] = [{} for _ in todo]
            a = np.exp([p[0] for p in todo])
            j = a * np.exp([p[1] for p in todo])
            for dt, idx in self.groups.items():
                length = max(len(self.data[i].cmd) for i in idx)
                cmd = np.stack(
                    [
                        np.pad(self.data[i].cmd, (0, length - len(self.data[i].cmd)), "edge")
                        for i in idx
                    ],
                    axis=1,
                )
                start = np.array([self.data[i].start_cmd for i in idx])
                m = len(idx)
                ref = shape_series(
                    np.tile(cmd, (1, len(todo))),
                    dt,
                    np.repeat(a, m),
                    np.repeat(j, m),
                    ref0=np.tile(start, len(todo)),
                )
                for c in range(len(todo)):
                    for col, i in enumerate(idx):
                        out[c][i] = ref[: len(self.data[i].cmd), c * m + col]
            for c, p in enumerate(todo):
                self.done[p] = [replace(d, cmd=out[c][i]) for i, d in enumerate(self.data)]
        return [self.done[p] for p in pairs]
