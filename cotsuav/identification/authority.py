"""The first order (or first-order dipole) behind the vehicle's own acceleration authority,
led by the steps.

Beyond the paper. A large step can be slower than the linear part without any command
shaping (:mod:`.limits`): the stabilizer saturates its actuators. A heavy vehicle
climbs no faster than its spare thrust allows and descends no faster than gravity less its
least thrust, so the bound differs up and down (PX4 SIH at 1.5 kg, ``MPC_Z_VEL_P_ACC=6``:
climbs at about 2.3 m/s^2 where its first order asks 7.5, brakes at 7-9 m/s^2 where it
asks 15-20). :mod:`.hammerstein` simulates it as the first order's own state rate clipped
(``authority_up_mps2``, ``authority_down_mps2``).

:func:`fit_authority` fits the first order and both bounds together on the sines and the
steps, the steps' residuals weighed :data:`~.slow_pair.STEP_LEAD` times (as the led fits of
:mod:`.steps_led` and :mod:`.slow_pair`), the bounds as logs, from the steps' own peak
accelerations. A bound is searched only in a direction the steps' commands jump in (by at
least :data:`DIRECTION_SHARE` of their largest jump): a campaign of steps up from rest says
nothing of how fast the vehicle can slow down, and the built-in vehicle's, without one,
was explained by a "bound" of 0.76 m/s^2 down shaping its small overshoot. A bound is kept
only where the steps ride on it: their peak acceleration that way at least :data:`REACHED`
times it (a saturated first order's acceleration is its bound while saturated); one the
fit runs to the top of its search (:data:`UNREACHED_PEAKS` times the peak) is not reached.
The bounded fit is tried only where some step is slower than the first order led by the
steps without bounds asks, its peak acceleration that way below :data:`SATURATED` of the
lead's. The bounds must also explain the steps: with them the steps' squared error is below
:data:`BOUND_GAIN` times that of the same first order led by the steps without them (on the
built-in vehicle, linear, the led first order alone cut its x steps' error 7 x and a bound
of 8.9 m/s^2 rode on it); the identification then keeps the fit where its step error is
below :data:`~.by_steps.STEP_ORDER_GAIN` times the chosen structure's. Where a shaper was
found, the fit is tried too, without it, and replaces the structure kept through the shaper
where its step error is below :data:`~.by_steps.AUTHORITY_OVER_SHAPER` times that one's and
it costs the sines at most :data:`~.by_steps.AUTHORITY_SINE_COST` times the first order's: a
stabilizer that saturates behind an unshaped setpoint is slower than its linear part too,
and the limits' estimator cannot tell where the bound sits (PX4 SIH's x at a stiff velocity
loop: its tilt read as a shaper of 8.3 m/s^2 and 25 m/s^3).

A tilt bound meets the air's drag as well: what the tilt gives is spent on the drag at
speed, so a large step levels short of its command and the reversal after it brakes harder
than it rose (:mod:`.hammerstein`: ``up - c v`` rising, ``down + c v`` falling). Where both
bounds are searched and reached, the fit is tried again with the drag ``c`` (a log, in
:data:`DRAG_RANGE` from :data:`DRAG_START`) and kept where it is found inside its range (at
neither end), both bounds still reached (as above), and it cuts the steps' squared error below
:data:`DRAG_GAIN` times the bounded fit's (a first order of K 1 and tau 0.45 s, bounds 3.0 /
7.4 m/s^2 less 0.79 /s flown through the autopilot campaign: 0.59 / 0.72 % mean / max MAPD
with its drag, 7.2 / 18.7 % without).

A velocity loop with an integrator creeps on after the bound as well (:mod:`.slow_pair`): the
dipole behind the authority (:func:`~.hammerstein.authority_parts`: the lead-lag first, the
bound on the fast first order) is fitted the same way, from the dipole kept or from the
bounded first order with a pair (:func:`~.by_steps.structure_by_steps`; PX4 SIH's z at
``MPC_Z_VEL_P_ACC=4.78``: 3.06 -> 2.61 % mean MAPD).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from .bootstrap import Linearized
from .entry import linear_entry
from .fit import Fit, bounds, pack, sine_residual, unpack
from .hammerstein import AUTHORITY_KEYS, DRAG_KEY, simulate_runs
from .slow_pair import FIT_TOL, STEP_LEAD, StepData, run_groups, step_residuals

#: The bounds are searched from this many times the steps' peak acceleration (each way) ...
LOWEST_PEAKS = 0.3
#: ... up to this many: a bound fitted within :data:`AT_TOP` of it (in log) is not reached.
UNREACHED_PEAKS = 6.0
AT_TOP = 0.05
#: A direction's bound is searched where the commands jump that way by this share of the
#: largest jump, and kept where the steps' peak that way is at least REACHED times it.
DIRECTION_SHARE = 0.25
REACHED = 0.75
#: The bounds are fitted only where the steps' peak acceleration some way is below this share
#: of what the first order led by the steps asks there (the built-in vehicle: 0.9 and up).
SATURATED = 0.8
#: The bounds kept must bring the steps' squared error below this share of the same first
#: order's led by the steps without them (one bound or two: what the saturation explains).
BOUND_GAIN = 0.9
#: The linear parts an authority acts through (:func:`~.hammerstein.authority_parts`).
STRUCTURES = ("first_order", "first_order_dipole")
#: The drag that spends the bounds at speed (1/s) is searched in this range from DRAG_START,
#: and kept where it cuts the bounded fit's squared step error below DRAG_GAIN times.
DRAG_RANGE = (0.01, 5.0)
DRAG_START = 0.3
DRAG_GAIN = 0.7
#: The starting bounds, as multiples of the peaks (a saturated first order's output peaks
#: at its bound; a little above it the fit starts on the right side of a flat valley).
START_PEAKS = 1.2


def step_peaks(data: list[StepData], rels: list[np.ndarray] | None = None) -> tuple[float, float]:
    """The steps' largest rising and falling accelerations (m/s^2), from their velocities
    on the coarse grid (central differences of a 3-point mean: the peak of a ramp, not of
    its noise); ``rels``: other velocities on the same grids (a model's)."""
    up = down = 0.0
    for i, d in enumerate(data):
        v = np.convolve(d.rel if rels is None else rels[i], np.ones(3) / 3, mode="valid")
        if len(v) < 3:
            continue
        a = np.gradient(v, float(d.t[1] - d.t[0]))
        up, down = max(up, float(a.max())), max(down, float(-a.min()))
    return up, down


def step_jumps(data: list[StepData]) -> tuple[float, float]:
    """The steps' largest command jumps up and down (m/s, both positive)."""
    jumps = np.concatenate([np.diff(d.cmd) for d in data])
    return float(max(jumps.max(initial=0.0), 0.0)), float(max(-jumps.min(initial=0.0), 0.0))


def fit_authority(
    fit: Fit,
    data: list[StepData],
    sines: tuple[np.ndarray, np.ndarray, np.ndarray],
    limits: dict | None = None,
    box: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[Fit, dict] | None:
    """``fit`` (a first order, or a first-order dipole) fitted again with the authority up
    and down on the sines ``(omega, log_h, weight)`` and the step runs ``data`` (module
    docstring), through the command ``limits`` if any (``accel_limit_mps2`` alone: a rate
    limit), its packed parameters within ``box`` (default: the structure's bounds).

    Returns
    -------
    (Fit, dict) or None
        The refit (its ``linearized`` carrying the bounds, and the drag where kept, for the
        bootstrap) and the axis entry's ``authority_up_mps2`` / ``authority_down_mps2``
        (m/s^2, None: not searched or not reached) and, where kept,
        ``authority_drag_per_s`` (1/s); None for another structure, for steps that show no
        acceleration, or where neither bound is reached.
    """
    if fit.structure not in STRUCTURES or not data:
        return None
    limits = {k: v for k, v in (limits or {}).items() if v is not None}
    if limits.get("jerk_limit_mps3") is not None:
        return None  # its lag lives in the linear part, which is then no first order
    peaks = np.array(step_peaks(data))
    jumps = np.array(step_jumps(data))
    ways = np.flatnonzero((jumps >= DIRECTION_SHARE * jumps.max()) & (peaks > 0))
    if not len(ways):
        return None
    keys = tuple(AUTHORITY_KEYS[i] for i in ways)
    sine_f = sine_residual(fit.structure, *sines)
    lo, hi = (np.array(b, dtype=float) for b in (box or bounds(fit.structure)))
    n = len(lo)
    x0 = np.clip(pack(fit.structure, fit.params), lo + 1e-9, hi - 1e-9)
    top = np.log(UNREACHED_PEAKS * peaks[ways])
    lo = np.append(lo, np.log(LOWEST_PEAKS * peaks[ways]))
    hi = np.append(hi, top)
    start = np.append(x0, np.log(START_PEAKS * peaks[ways]))

    def entry(x: np.ndarray, names: tuple[str, ...] = keys) -> dict:
        e = linear_entry(Fit(fit.structure, unpack(fit.structure, x[:n]), 0.0), limits)
        e.update(zip(names, np.exp(x[n:]).tolist(), strict=True))
        return e

    def f(x: np.ndarray, names: tuple[str, ...] = keys) -> np.ndarray:
        steps = step_residuals(entry(x, names), data)
        return np.concatenate([sine_f(x[:n]), STEP_LEAD * steps])

    # The same first order led by the steps without bounds: what the bounds must beat.
    led = least_squares(
        lambda x: f(np.append(x, top)),
        x0,
        bounds=(lo[:n], hi[:n]),
        diff_step=1e-3,
        ftol=FIT_TOL,
        xtol=FIT_TOL,
    )
    start[:n] = led.x
    # No step slower than the lead asks, by SATURATED: nothing for a bound to explain (and
    # the bounded fit, a Python step per sample, is the costly part)
    e_led = entry(np.append(led.x, top))
    sims = simulate_runs(e_led, [(d.t, d.cmd, e_led["gain"] * d.start_cmd) for d in data])
    rels = [sim - e_led["gain"] * d.start_cmd for d, sim in zip(data, sims, strict=True)]
    asked = np.array(step_peaks(data, rels))[ways]
    if np.all(peaks[ways] >= SATURATED * asked):
        return None
    res = least_squares(f, start, bounds=(lo, hi), diff_step=1e-3, ftol=FIT_TOL, xtol=FIT_TOL)
    fitted = np.exp(res.x[n:])
    reached = (res.x[n:] < top - AT_TOP) & (peaks[ways] >= REACHED * fitted)
    if not reached.any():
        return None
    values = dict.fromkeys(AUTHORITY_KEYS)
    values.update({k: float(v) for k, v, r in zip(keys, fitted, reached, strict=True) if r})
    # the step residuals of both least squares are their residuals after the sines'
    m = len(sine_f(led.x))
    steps_without = led.fun[m:] / STEP_LEAD
    if reached.all():
        steps_with = res.fun[m:] / STEP_LEAD
    else:  # a bound not reached is none: simulated at the top of its search, as reported
        res.x[n:] = np.where(reached, res.x[n:], top)
        steps_with = step_residuals(entry(res.x), data)
    if np.sum(steps_with**2) >= BOUND_GAIN * np.sum(steps_without**2):
        return None  # the bounds do not explain the steps: the lead alone does as well
    if len(ways) == 2 and reached.all():  # the drag that spends both bounds at speed
        names = (*keys, DRAG_KEY)
        lo_d, hi_d = np.append(lo, np.log(DRAG_RANGE[0])), np.append(hi, np.log(DRAG_RANGE[1]))
        start_d = np.clip(np.append(res.x, np.log(DRAG_START)), lo_d + 1e-9, hi_d - 1e-9)
        res_d = least_squares(
            lambda x: f(x, names),
            start_d,
            bounds=(lo_d, hi_d),
            diff_step=1e-3,
            ftol=FIT_TOL,
            xtol=FIT_TOL,
        )
        cut = np.sum((res_d.fun[m:] / STEP_LEAD) ** 2) / np.sum(steps_with**2)
        inside = lo_d[-1] + AT_TOP < res_d.x[-1] < hi_d[-1] - AT_TOP  # not at either end
        bounds_d = res_d.x[n:-1]
        ridden = np.all(bounds_d < top - AT_TOP) and np.all(
            peaks[ways] >= REACHED * np.exp(bounds_d)
        )
        if inside and ridden and cut < DRAG_GAIN:
            res, keys, lo, hi = res_d, names, lo_d, hi_d
            values.update(zip(keys, np.exp(res.x[n:]).tolist(), strict=True))
    groups = run_groups(len(sines[0]), data)
    lin = Linearized(res.x, n, res.fun, np.asarray(res.jac), groups, len(sines[0]), lo, hi, keys)
    sine_mse = float(np.mean(sine_f(res.x[:n]) ** 2) * 2)  # real and imaginary parts
    params = {k: float(v) for k, v in unpack(fit.structure, res.x[:n]).items()}
    refit = Fit(fit.structure, params, sine_mse, fit.fixed, lin)
    return refit, values
