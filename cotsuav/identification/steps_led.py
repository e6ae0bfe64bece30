"""The first order refitted led by the steps, through the limiter (beyond the paper).

Through an autopilot's command shaping the linear part is fitted on the sines and the limits
on the steps holding it (:mod:`.limits`), one after the other, and along the limits' valley
the linear part's lag trades with the jerk limiter's. The steps see both. So where the axis
has a limiter, the first order's parameters are fitted again on the sines and the steps
together, the steps' residuals weighed :data:`~.slow_pair.STEP_LEAD` times (as the dipole's
led fit), through the limits as estimated; :func:`~.identify._dipole_by_steps` keeps the refit
where its step error, simulated through the limiter, is below ``STEP_ORDER_GAIN`` times the
chosen first order's, or ``LED_OVER_ORDER_GAIN`` times another order's the steps chose
(ArduCopter SITL's x at ``WPNAV_ACCEL=500``: K 0.95 -> 0.99, d 0.15 -> 0.11 s, its steps
4.3 -> 2.0 % MAPD, the sines' rms log error 0.10 -> 0.15).

Each step's command is shaped once, at the sines' gain ``K0``: the shaper is homogeneous
(shaping ``K u`` with ``(a, j)`` is ``K`` times shaping ``u`` with ``(a/K, j/K)``), so while
the refit's gain moves by a few per cent its steps see the same reference; the refit's step
error is then simulated exactly.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from ..kinematics import shape_series
from .entry import linear_entry
from .fit import Fit, bounds, pack, sine_residual, unpack
from .hammerstein import shaper_lag
from .slow_pair import FIT_TOL, STEP_LEAD, StepData, step_residuals

#: The orders refitted so (the dipole has its own led fit, :mod:`.slow_pair`). The second
#: order was tried too: on ArduCopter SITL's z it cut the steps' error and validated worse
#: once the limits were estimated again on it (``tests/data/arducopter_sitl_z_quick``: 3.8 ->
#: 4.4 % MAPD, its limit 1.10 -> 1.22 m/s^2 for 1.0).
REFITTED = ("first_order",)
#: The refit may cost the sines this much of the order's rms log error, no more: the steps
#: move the fit within the structure's own misfit, not off the sines (ArduCopter SITL:
#: 1.4-2.05 x, the 2.05 at ``WPNAV_ACCEL=500`` with the limiter's lag held in its band,
#: :mod:`.limits`, where without the refit its x validated at 4.2 % against 0.9 %; an exact
#: first order behind a clipped command, whose clip the limits read as an acceleration
#: limit: tau 0.50 -> 0.35 s, 25 x).
SINE_COST = 2.5


def refit_led(
    fit: Fit,
    data: list[StepData],
    sines: tuple[np.ndarray, np.ndarray, np.ndarray],
    limits: dict,
) -> Fit | None:
    """``fit``'s parameters fitted again on the sines ``(omega, log_h, weight)`` and the step
    runs ``data`` through ``limits`` (``accel_limit_mps2``, ``jerk_limit_mps3``; module
    docstring). None for another structure, without an acceleration limit, or where the
    refit costs the sines more than :data:`SINE_COST`."""
    accel, jerk = limits.get("accel_limit_mps2"), limits.get("jerk_limit_mps3")
    if fit.structure not in REFITTED or not accel:
        return None
    k0 = float(fit.params["gain"])
    lag = shaper_lag(limits, np.array([accel]), None if jerk is None else np.array([jerk]))
    shaped = []
    for d in data:
        dt = float(d.t[1] - d.t[0])
        ref = shape_series(k0 * d.cmd, dt, accel, jerk, ref0=k0 * d.start_cmd)
        shaped.append(replace(d, cmd=ref / k0))
    sine_f = sine_residual(fit.structure, *sines)
    lo, hi = (np.array(b, dtype=float) for b in bounds(fit.structure))

    def entry(x: np.ndarray) -> dict:
        e = linear_entry(Fit(fit.structure, unpack(fit.structure, x), 0.0))
        if lag is not None:  # the shaper's small-signal lag divided out, as the chain does
            e["num"] = list(np.polymul(e["num"], [float(lag[0]), 1.0]))
        return e

    def f(x: np.ndarray) -> np.ndarray:
        return np.concatenate([sine_f(x), STEP_LEAD * step_residuals(entry(x), shaped)])

    x0 = np.clip(pack(fit.structure, fit.params), lo + 1e-9, hi - 1e-9)
    res = least_squares(f, x0, bounds=(lo, hi), diff_step=1e-3, ftol=FIT_TOL, xtol=FIT_TOL)
    params = {k: float(v) for k, v in unpack(fit.structure, res.x).items()}
    sine_mse = float(np.mean(sine_f(res.x) ** 2) * 2)  # real and imaginary parts
    if sine_mse > SINE_COST**2 * fit.mse:
        return None
    return Fit(fit.structure, params, sine_mse, fit.fixed)
