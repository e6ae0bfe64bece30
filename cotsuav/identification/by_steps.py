"""The structure the step runs choose, among fits made on the sine runs alone.

No sine fit sees the step runs, so they are held-out data for every structure fitted on the
sines, and the judge of what a limiter, a slow pair or a tracking loop adds
(:func:`structure_by_steps`; :class:`~.identify.ModelIdentifier`'s step 2 and 3).
Each richer structure must cut the steps' error by its margin below.
"""

from __future__ import annotations

import numpy as np

from .authority import fit_authority
from .fit import ORDER_GAIN, ZERO_MAX_ZETA, Fit, fit_structure, pack, significant_dipole, unpack
from .slow_pair import (
    AT_BOUND,
    fit_slow_pair,
    led_box,
    step_data,
    step_error,
    step_gate,
    with_pair,
)
from .steps_led import SINE_FLOOR_LOG, refit_led, tracking_led

#: The order the steps overrule the sines' choice with needs this share of its step error.
STEP_ORDER_GAIN = 0.9
#: The slow dipole the steps show is kept when its step error is below this share of the
#: chosen order's. It is fitted on those steps, so it needs a margin, though a smaller one
#: than :data:`~.fit.ORDER_GAIN`: its pair must also be significant, and the
#: loops it stands for are made of it (PX4 SIH's z velocity PID on its drag, a pair of 0.88;
#: at 0.8 one recording's z, whose dipole cut the step error by 11 %, was a first order of
#: K 0.91 for a loop with an integrator, 5.5 / 7.7 % MAPD against 4.8 / 5.9 % with the pair).
DIPOLE_STEP_GAIN = 0.9
OTHER_ORDER = {"first_order": "second_order", "second_order": "first_order"}
#: Through a limiter the first order led by the steps replaces another order the steps chose
#: only below this share of its step error: the limits are estimated again on whichever is
#: kept, and a led first order cutting the error 2.0 x validated worse than the second
#: order it replaced (ArduCopter SITL z, ``tests/data/arducopter_sitl_z_quick``: 3.9 ->
#: 5.0 % MAPD); cutting it 3.3-3.5 x, better (x at ``WPNAV_ACCEL=450``: 3.3 -> 1.2 %; z at
#: ``WPNAV_ACCEL_Z=60``: 2.9 -> 2.0 %).
LED_OVER_ORDER_GAIN = 0.4
#: The tracking loop led by the steps through the limiter replaces the structure kept where its
#: step error is below this share of that one's (the limits are then estimated again on it).
#: On the ArduCopter SITL recordings (README, "The tracking loop") the ratio is 0.04-0.90
#: where it is kept; those at 0.87-0.90 moved the MAPD by -0.2 to +0.1 points (max +0.48),
#: those below 0.6 cut it by up to 4.2 points (random tune 103's z: 6.55 -> 2.39 %).
TRACKING_STEP_GAIN = STEP_ORDER_GAIN
#: Where a shaper is found, the first order behind the vehicle's own authority, without it,
#: replaces the structure kept through it where its step error is below this share of that
#: one's (the shaper is then dropped: the authority explains the steps' slowness) ...
AUTHORITY_OVER_SHAPER = STEP_ORDER_GAIN
#: ... and it costs the sines at most this many times the sines' first order's rms log error
#: (or :data:`~.steps_led.SINE_FLOOR_LOG`): a jerk-limited shaper's smooth onset, which no
#: bound on the vehicle's acceleration makes, is bought with a dead time the sines refuse.
#: PX4 SIH's x behind its tilt, where the authority is kept: 1.14-2.25 x; ArduCopter SITL's
#: x and y behind its shaper: 4.9-11.3 x (at ``WPNAV_ACCEL=200``, ``PSC_JERK_XY=4``: d 0.16 ->
#: 0.28 s, 11.3 x, its step error at 0.92-1.0 of the tracking loop's).
AUTHORITY_SINE_COST = 3.5
#: ... and its dead time is at most this much (s) longer than the sines' first order's: a
#: shaper's jerk ramp delays a step's onset, a bound on the vehicle's acceleration does not.
#: Over every recording on hand where a shaper was found, the authority's dead time less the
#: sines' (s): PX4 SIH -0.06 to -0.03 (its dipole behind the authority -0.05 to -0.03);
#: ArduCopter SITL -0.13 to +0.29, and its dipole behind the authority +0.09 to +0.27.
AUTHORITY_DELAY_MARGIN_S = 0.03
#: Where no shaper is found, the dipole behind the authority may be a lead pair too, its zero
#: up to this many times its pole: a velocity PI whose integrator overshoots each step and
#: decays over seconds to its level, while the tilt bounds the rise (PX4 SIH at
#: ``MPC_XY_VEL_I_ACC=1.84`` over ``_P_ACC=1.72``, 36 deg: peaks 1.15 x the command; x 5.04 /
#: 5.62 -> 4.02 / 4.78 % MAPD, ratio 1.26). Not through a shaper: ArduCopter's z behind one
#: took a lead pair over its second order and lost the shaper's limit. The built-in
#: vehicle's own lead pair (1.13, the paper's unmodelled dynamics) has no authority.
LEAD_RATIO_MAX = 1.5
#: The pair ``(b in s, a / b)`` a bounded first order starts its dipole from: a creep of a
#: sixth over some seconds (PX4 SIH's z velocity integrator on its drag).
PAIR_START = (3.0, 0.85)


def structure_by_steps(
    fit: Fit,
    full: dict[str, Fit],
    sines: tuple,
    steps: list,
    limits: dict,
    with_limits: bool = True,
) -> tuple[Fit, dict, dict]:
    """The order the step runs in the linear range prefer (``fit``, the sines' choice, or the
    other order of ``full``, also fitted on the sines alone), then it or the slow dipole they show,
    whichever their error prefers (:mod:`.slow_pair`); through a limiter, then the tracking
    loop led by the steps when they prefer it by :data:`TRACKING_STEP_GAIN`
    (:func:`.steps_led.tracking_led`); the first order (or the dipole) behind its own
    authority in its place (:mod:`.authority`, without the shaper) when the steps prefer it
    by :data:`STEP_ORDER_GAIN`, or where a shaper was found as :func:`_authority_over_shaper`
    says (the caller then drops the shaper). Returns the fit, the step errors (with the runs set
    aside) and the authority's entry fields ({} without one)."""
    shaping = {k: limits.get(k) for k in ("accel_limit_mps2", "jerk_limit_mps3")}
    steps, nonlinear = step_gate(steps)
    if not steps:
        return fit, {"steps_out_of_linear_range": nonlinear}, {}
    data = step_data(steps)
    errors = {fit.structure: step_error(fit, data, shaping)}
    # Both orders are fitted on the sines alone, so the steps are held out of both: the one
    # they prefer is kept, the sines' choice on a tie (:data:`STEP_ORDER_GAIN`).
    other = full[OTHER_ORDER[fit.structure]]
    errors[other.structure] = step_error(other, data, shaping)
    chosen = other if errors[other.structure] < STEP_ORDER_GAIN * errors[fit.structure] else fit
    # The second order with a zero, on the sines alone too: the steps must prefer it over both,
    # and its damping be off its bound (at it the data want real poles: a pair, left to the
    # dipole below or, small, to the first order's gain as the paper's unmodelled dynamics).
    zero = min(
        (
            fit_structure("second_order_zero", *sines, start=start)
            for start in _zero_starts(full["second_order"])
        ),
        key=lambda f: f.mse,
    )
    errors[zero.structure] = step_error(zero, data, shaping)
    peaked = zero.params["zeta"] < AT_BOUND * ZERO_MAX_ZETA
    if peaked and errors[zero.structure] < STEP_ORDER_GAIN * errors[chosen.structure]:
        chosen = zero
    fit = chosen
    # Through a limiter, the first order led by the steps (:mod:`.steps_led`): kept on the
    # same margin where the first order was chosen, on LED_OVER_ORDER_GAIN where another
    # was; the order's own error stays under its name, the refit's as "steps_led".
    other = fit.structure != "first_order"
    led = refit_led(full["first_order"] if other else fit, data, sines, shaping, with_limits)
    fit_error = errors[fit.structure]
    if led is not None:  # judged through the limits it was fitted through
        led, led_limits = led
        errors["steps_led"] = step_error(led, data, led_limits)
        if errors["steps_led"] < (LED_OVER_ORDER_GAIN if other else STEP_ORDER_GAIN) * fit_error:
            fit, fit_error = led, errors["steps_led"]
    # Fitted without the limiter (each simulation of it costs a Python step per sample), and
    # judged with it: where there is one, the steps' own pair must first beat the order.
    judge = (shaping, fit_error) if shaping["accel_limit_mps2"] else None
    pair = fit_slow_pair(full["first_order"], data, sines, None, judge)
    if pair is not None:  # None: no pair the steps pin down
        errors["first_order_dipole"] = step_error(pair, data, shaping)
    if nonlinear:
        errors["steps_out_of_linear_range"] = nonlinear
    if pair is not None:
        # A pair closer than DIPOLE_MIN_RATIO is kept too when it cuts the steps' error by the
        # richer structure's margin: its creep is then what the steps show (PX4 SIH, mass
        # 1.3 kg and MPC_XY_VEL_I_ACC 0.8: x's pair of 1/1.07 cut it by 46 %, and the first
        # order in its place, K 0.90, validated at 7.0 / 7.9 %).
        cut = errors["first_order_dipole"] / fit_error
        significant = significant_dipole(pair.params)
        # ... but not one slower than the steps are held: there a close pair is a ramp,
        # a far slower pole's creep, which the order's gain holds (a pole of 40 s on 6 s
        # holds came out 7.5 s, 1/1.07)
        close_ok = pair.params["slow"] <= max(d.hold_s for d in data)
        if cut < (DIPOLE_STEP_GAIN if significant else ORDER_GAIN if close_ok else 0.0):
            fit, fit_error = pair, errors["first_order_dipole"]
    if shaping["accel_limit_mps2"]:  # the shaper found explains the steps' slowness
        # ... and a tracking loop behind it may explain the rest (:func:`.steps_led.tracking_led`;
        # not on x and y's first pass, which only decides whether they share)
        track = tracking_led(data, sines, shaping) if with_limits else None
        if track is not None:
            errors["tracking_loop"] = step_error(track[0], data, track[1])
            if errors["tracking_loop"] < TRACKING_STEP_GAIN * fit_error:
                fit, fit_error = track[0], errors["tracking_loop"]
        # ... or the steps' slowness is the vehicle's own, no shaper's: a stabilizer that
        # saturates its tilt behind a raw setpoint (PX4's offboard velocity) is "limited" too
        # (not on x and y's first pass either: the tracking loop is not tried there)
        if with_limits:
            kept = _authority_over_shaper(full["first_order"], data, sines, errors, fit_error)
            if kept is not None:
                return kept[0], errors, kept[1]
        return fit, errors, {}
    # No shaping found: a first order saturating its own acceleration (:mod:`.authority`) ...
    first = fit if fit.structure == "first_order" else full["first_order"]
    sat = fit_authority(first, data, sines)
    if sat is not None:
        errors["authority"] = step_error(sat[0], data, sat[1])
    # ... or a dipole behind it: a velocity integrator's creep and a bound on the thrust
    # (PX4 SIH's z), from the dipole kept, or from the bounded first order with a pair
    if fit.structure == "first_order_dipole":
        start = fit
    else:  # the bounded first order's band, with a pair below it
        start = None if sat is None else with_pair(sat[0], *PAIR_START)
    paired = _dipole_authority(start, data, sines, lead=True)
    if paired is not None:
        errors["dipole_authority"] = step_error(paired[0], data, paired[1])
    best = min(
        (c for c in (("authority", sat), ("dipole_authority", paired)) if c[1] is not None),
        key=lambda c: errors[c[0]],
        default=None,
    )
    if best is None or errors[best[0]] >= STEP_ORDER_GAIN * fit_error:
        return fit, errors, {}
    if best[0] == "dipole_authority" and sat is not None and fit.structure != paired[0].structure:
        # the pair over the bounded first order: the dipole's own margin, significant
        if errors["dipole_authority"] >= DIPOLE_STEP_GAIN * errors["authority"]:
            best = ("authority", sat)
    return best[1][0], errors, best[1][1]


def _authority_over_shaper(
    first: Fit, data: list, sines: tuple, errors: dict, fit_error: float
) -> tuple[Fit, dict] | None:
    """Where a shaper was found: the first order behind the vehicle's own authority, without
    the shaper, or the dipole behind it (a velocity integrator's creep after a saturated
    tilt: PX4 SIH's x at ``MPC_XY_VEL_I_ACC=0.39``) where it cuts the step error by
    :data:`DIPOLE_STEP_GAIN`; kept in place of the structure fitted through the shaper (error
    ``fit_error``) where its step error is below :data:`AUTHORITY_OVER_SHAPER` of that one's
    and below every other's tried through the shaper, it costs the sines at most
    :data:`AUTHORITY_SINE_COST` and its dead time is within
    :data:`AUTHORITY_DELAY_MARGIN_S` of the sines'. Adds its errors to ``errors``; returns
    the fit and its authority fields, or None (the shaper stays)."""
    # Every structure tried through the shaper, kept or not: one that explains the steps
    # better says the shaper is there (ArduCopter SITL's z at 4.4 kg: +-1.01 m/s^2, a
    # symmetric bound, on a shaper of 0.99 for 0.98 configured, beat the second order kept by
    # 0.73 and not the steps-led refit).
    through = min((v for v in errors.values() if _is_error(v)), default=np.inf)
    sat = fit_authority(first, data, sines)
    if sat is None:
        return None
    errors["authority"] = step_error(sat[0], data, sat[1])

    def onset_ok(fit: Fit) -> bool:
        return fit.params["delay"] <= first.params["delay"] + AUTHORITY_DELAY_MARGIN_S

    if not onset_ok(sat[0]):  # its dipole's dead time is the same within 0.03 s (README)
        return None
    error = errors["authority"]
    paired = _dipole_authority(with_pair(sat[0], *PAIR_START), data, sines)
    if paired is not None:
        errors["dipole_authority"] = step_error(paired[0], data, paired[1])
        if errors["dipole_authority"] < DIPOLE_STEP_GAIN * error:
            sat, error = paired, errors["dipole_authority"]
    on_sines = sat[0].mse <= max(AUTHORITY_SINE_COST**2 * first.mse, SINE_FLOOR_LOG**2)
    if on_sines and onset_ok(sat[0]) and error < min(AUTHORITY_OVER_SHAPER * fit_error, through):
        return sat
    return None


def _is_error(value: object) -> bool:
    """Whether an entry of the step errors is one (not a list of the runs set aside)."""
    return isinstance(value, float) and bool(np.isfinite(value))


def _dipole_authority(
    start: Fit | None, data: list, sines: tuple, lead: bool = False
) -> tuple[Fit, dict] | None:
    """The first-order dipole behind the vehicle's authority (:mod:`.authority`) from the
    dipole ``start``, its pole held as the steps-led dipole's (:func:`~.slow_pair.led_box`).
    ``lead``: a lead pair too (zero over pole up to :data:`LEAD_RATIO_MAX`; from a start of
    the inverse ratio as well), the better of the two kept. None: no start, no box, an
    insignificant pair."""
    box = led_box(data, sines[0])
    if start is None or box is None:
        return None
    lo, hi = box
    if lead:
        hi = hi.copy()
        hi[3] = np.log(LEAD_RATIO_MAX)  # the packed ratio's log (.fit.PACKED)
    starts = [start.params]
    if lead:  # the inverse ratio, at the same gain in the band (K a / b)
        p = start.params
        ratio = p["zero"] / p["slow"]
        starts.append({**p, "zero": p["slow"] / ratio, "gain": p["gain"] * ratio**2})
    best = None
    for params in starts:
        x0 = np.clip(pack(start.structure, params), lo + 1e-9, hi - 1e-9)
        begin = Fit(start.structure, unpack(start.structure, x0), start.mse)
        out = fit_authority(begin, data, sines, box=(lo, hi))
        if out is None or not significant_dipole(out[0].params):
            continue
        error = step_error(out[0], data, out[1])
        if best is None or error < best[0]:
            best = (error, out)
    return None if best is None else best[1]


def _zero_starts(second: Fit) -> list[dict[str, float]]:
    """Starts of the second order with a zero: the second order's fit (its damping within
    the zero's bound) with a zero of 0.2 and 1 times its time constant ``2 zeta / wn``."""
    p = second.params
    zeta = min(p["zeta"], 0.9 * ZERO_MAX_ZETA)
    return [{**p, "zeta": zeta, "zero": r * 2 * zeta / p["wn"]} for r in (0.2, 1.0)]
