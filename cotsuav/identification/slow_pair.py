"""A slow pole-zero pair fitted on the step runs, below the sine band (beyond the paper).

A velocity loop with an integrator behind a fast inner loop answers a step with a fast rise to
part of its end value and a creep over seconds for the rest (PX4 SIH: 0.72 of a 1 m/s step
after 1.5 s, 0.87 after 5 s). That is the dipole of
``K (1 + a s) e^{-d s} / ((1 + tau s)(1 + b s))`` with ``1/b`` below the campaign's lowest
sine (0.4 rad/s): the sines see only ``K a / b`` and ``tau``, and only the steps see ``b``
and ``a``. So:

1. the pair ``(b, a/b)`` is fitted on the step runs by least squares on their velocity
   (relative to each run's start level, per unit of step height, through the limiter where
   one is given), holding the sines' ``K a / b``, ``tau`` and ``d``;
2. all five are fitted again from there, in three ways: on sines and steps together as
   their residuals come (where that runs the pair to its slowest bound and step 1 did not,
   step 1's pair stands: the pull is the sines' few degrees of phase at their lowest
   frequency, which cannot see a pair below them); the same led by the steps (the steps'
   residuals weighed :data:`STEP_LEAD` times), its pole held within :data:`LED_POLE_HOLDS`
   longest step holds;
   and the pair on the steps and the band on the sines in turn. The one
   whose steps fit better is kept (preferring a significant pair left PX4 SIH's x on
   another tune at 4.0 % where the best on its steps, a close 1/1.0999, validates at 2.95 %).

The step runs are held out of the sine fit, so their error is the criterion: the dipole is
chosen when its step error is below ``DIPOLE_STEP_GAIN`` times the chosen structure's and its
pair is significant (:func:`~cotsuav.identification.fit.significant_dipole`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from ..dataset import Run, step_changes, step_levels
from .bootstrap import Linearized
from .entry import linear_entry
from .fit import Fit, bounds, pack, sine_residual, unpack
from .hammerstein import hold, simulate_runs, uniform_grid

#: Step runs are compared on this period at most (s): the pair is slow.
STEP_FIT_DT_S = 0.04
#: Slowest dipole pole the steps may give, in step holds: a pole much slower than the steps
#: are held looks like a ramp, and its time constant is not in the data. A fit at this bound
#: is no pair (:func:`fit_slow_pair` returns None). The fastest pole is ``1 / omega_min``: the
#: pair lies below the sine band (within it, the sines would have seen it).
SLOWEST_POLE_HOLDS = 2.0
AT_BOUND = 0.95
#: Weight of the steps' residuals in the steps-led joint fit (:func:`fit_slow_pair`): the
#: steps lead, the sines shape what the steps leave free (16-256 gave the same fits within
#: 0.1 % MAPD on PX4 SIH's tune in wind; 1-8 left its z at 5.1 %).
STEP_LEAD = 32.0
#: The steps-led joint fit's slowest pole, in step holds: a soft velocity loop creeps past
#: its hold (PX4 SIH's z at MPC_Z_VEL_P_ACC 3.09: a pole near 5 s on 4 s holds, K 1.03; held
#: within one hold the fit ended at its bound, and the first order left validated at 4.6 %
#: against 2.5 % with the pair); much slower, its gain is the steps' extrapolation (PX4 SIH's
#: z at its defaults: K 1.08 at 8.3 s on a 5 s hold, against the integrator's 1).
LED_POLE_HOLDS = 1.5
#: Window before a step's command next changes over which its level is read (s).
LEVEL_WINDOW_S = 1.0
#: A step run whose level falls more than this below the smallest step's is not linear.
STEP_GAIN_DROP = 0.2
#: A level whose velocity still moves by more than this fraction of its step over its window
#: is no level: an acceleration limit is still ramping it (the z reversal of an autopilot
#: campaign at ``WPNAV_ACCEL_Z`` 50-100), which says nothing of saturation.
LEVEL_MOVING = 0.1
#: Relative tolerance of the step fits: a step's error is noise below this.
FIT_TOL = 1e-5
#: Within this (log) of both upper bounds (slowest pole, zero on its pole) the steps' pair
#: is no pair.
NO_PAIR_LOG = 1e-3
#: Starts of the pair: (b in s, a / b), clipped to the bounds.
STARTS = ((3.0, 0.75), (8.0, 0.75), (3.0, 0.5))


@dataclass(frozen=True)
class StepData:
    """One step run on a coarse uniform grid, with its start levels."""

    t: np.ndarray
    cmd: np.ndarray
    rel: np.ndarray  # measured velocity minus its start level (m/s)
    onset: int
    start_cmd: float
    amplitude: float
    hold_s: float  # the longest the command stays at one level after the step (s)


def step_data(runs: list[Run]) -> list[StepData]:
    """The step runs prepared for :func:`step_error` (non-uniform times resampled)."""
    out = []
    for r in runs:
        grid, dt, uniform = uniform_grid(r.t)
        cmd = r.cmd if uniform else hold(r.t, r.cmd, grid)
        vel = r.vel if uniform else np.interp(grid, r.t, r.vel)
        k = max(1, int(STEP_FIT_DT_S / dt + 1e-9))
        onset, exp_start, start_cmd = step_levels(replace(r, t=grid, cmd=cmd, vel=vel), 1.0)
        changes = [i for i, _ in step_changes(cmd, r.amplitude, onset)]
        edges = np.array([onset, *changes, len(grid) - 1])
        hold_s = float(np.max(np.diff(grid[edges])))
        out.append(
            StepData(
                grid[::k],
                cmd[::k],
                (vel - exp_start)[::k],
                onset // k,
                start_cmd,
                r.amplitude,
                hold_s,
            )
        )
    return out


def step_gate(runs: list[Run]) -> tuple[list[Run], dict[str, str]]:
    """The step runs in the linear range, and the others with why.

    A step's level is its mean response over the :data:`LEVEL_WINDOW_S` before its command
    next changes (or before its end), per unit of the step; a saturation or a limit only lowers
    it, and the more the larger the step. A run whose level is more than
    :data:`STEP_GAIN_DROP` below the smallest step's is out of the linear range; one still
    moving at the end of its window (:data:`LEVEL_MOVING`) is kept, unjudged.
    """
    levels = {}
    ramping = set()
    for r in runs:
        onset, exp_start, start_cmd = step_levels(r, 1.0)
        held = r.cmd[onset]
        moved = np.flatnonzero(np.abs(r.cmd[onset:] - held) >= 0.5 * r.amplitude)
        end = onset + int(moved[0]) if moved.size else len(r.t)
        window = (r.t >= r.t[end - 1] - LEVEL_WINDOW_S) & (np.arange(len(r.t)) < end)
        window[:onset] = False
        if held == start_cmd or not window.any():
            continue
        # the command the level answers: the step's, or a later stair's within half its height
        height = float(np.mean(r.cmd[window])) - start_cmd
        if window.sum() >= 3:
            slope = np.polyfit(r.t[window], r.vel[window], 1)[0]
            if abs(slope) * LEVEL_WINDOW_S > LEVEL_MOVING * abs(height):
                ramping.add(r.run)
                continue
        levels[r.run] = float(np.mean(r.vel[window]) - exp_start) / height
    if not levels:
        return [r for r in runs if r.run in ramping], {}
    smallest = min((r for r in runs if r.run in levels), key=lambda r: r.amplitude)
    ref = levels[smallest.run]
    out = {
        run: f"step level {lv:.2f} is {1 - lv / ref:.0%} below the smallest step's {ref:.2f}"
        for run, lv in levels.items()
        if lv < (1 - STEP_GAIN_DROP) * ref
    }
    return [r for r in runs if r.run in ramping or (r.run in levels and r.run not in out)], out


def step_residuals(entry: dict, data: list[StepData]) -> np.ndarray:
    """The step runs' velocity errors (m/s per m/s of step) of the axis entry ``entry``
    simulated on their commands (with its limits, if it has any) from their onsets, each run
    weighed by the root of its length."""
    gain = float(entry["gain"])
    sims = simulate_runs(entry, [(d.t, d.cmd, gain * d.start_cmd) for d in data])
    parts = []
    for d, sim in zip(data, sims, strict=True):
        rel = sim - gain * d.start_cmd
        parts.append((rel[d.onset :] - d.rel[d.onset :]) / d.amplitude / np.sqrt(len(rel)))
    return np.concatenate(parts)


def run_groups(sine_runs: int, data: list[StepData]) -> np.ndarray:
    """The run of each residual of a least squares on ``sine_runs`` sine runs (their real
    parts, then their imaginary parts: :func:`~.fit.sine_residual`) and the step runs
    ``data`` (:func:`step_residuals`), numbered sine runs first."""
    sines = np.tile(np.arange(sine_runs), 2)
    steps = [np.full(len(d.rel) - d.onset, sine_runs + k) for k, d in enumerate(data)]
    return np.concatenate([sines, *steps])


def step_error(fit: Fit, data: list[StepData], limits: dict | None) -> float:
    """Mean squared velocity error of the fit on the step runs from their onsets, per unit of
    step height squared (each run weighed alike)."""
    r = step_residuals(linear_entry(fit, limits), data)
    return float(np.sum(r**2) / len(data))


def with_pair(base: Fit, slow: float, ratio: float) -> Fit:
    """The first-order fit ``base`` in the sine band with the pair ``(slow, ratio)`` below it:
    the band sees ``K a / b``, so ``K`` is ``base``'s gain over ``a / b``."""
    p = base.params
    params = {
        "gain": p["gain"] / ratio,
        "tau": p["tau"],
        "slow": slow,
        "zero": ratio * slow,
        "delay": p["delay"],
    }
    return Fit("first_order_dipole", params, base.mse, ("slow", "ratio"))


def fit_slow_pair(
    base: Fit,
    data: list[StepData],
    sines: tuple[np.ndarray, np.ndarray, np.ndarray],
    limits: dict | None,
    judge: tuple[dict, float] | None = None,
) -> Fit | None:
    """The dipole of the module docstring, from the first-order sine fit ``base``, the step
    runs ``data`` and the sine runs ``(omega, log_h, weight)``: the pair first, on the
    steps, holding the sines' band; then three candidates from there, all five parameters on
    sines and steps together (as their residuals come, then led by the steps), and the steps
    and the sines in turn (pair, then band, twice); whichever their steps fit better. None:
    no pair the steps pin.

    ``judge`` = ``(shaping, error)``: the pair is fitted through ``limits`` (None: none) and
    judged through ``shaping`` against the chosen structure's step ``error``; where the
    steps' own pair, judged so, does not beat it, their shape is the limiter's and not a
    pair's, and None is returned without the joint fits (the cost)."""
    lo_all, hi_all = (np.array(b, dtype=float) for b in bounds("first_order_dipole"))
    slowest = SLOWEST_POLE_HOLDS * max(d.hold_s for d in data)
    lo_all[2], hi_all[2] = -np.log(np.min(sines[0])), np.log(slowest)
    if lo_all[2] >= hi_all[2]:  # steps too short to see anything below the sine band
        return None
    lo, hi = lo_all[2:4], hi_all[2:4]
    best = _pair_on_steps(base, data, limits, (lo, hi), STARTS)
    if np.all(best.x >= hi - NO_PAIR_LOG):
        # The steps want no pair at all (its zero on its pole, at the slowest bound): the
        # sines, whose band is above it, cannot make one; the joint fit (the cost) is skipped.
        return None
    paired = with_pair(base, *np.exp(best.x))
    if judge is not None and step_error(paired, data, judge[0]) >= judge[1]:
        # ArduCopter SITL's steps through its limiter: the steps' pair 17 times the first
        # order's error there, and the joint fits' no better (no pair in any recording).
        return None
    sine_f = sine_residual("first_order_dipole", *sines)

    x0 = np.clip(pack("first_order_dipole", paired.params), lo_all + 1e-9, hi_all - 1e-9)
    box = (lo_all, hi_all)
    params = _joint(x0, sine_f, data, limits, box, 1.0)
    joined = None
    if params["slow"] < AT_BOUND * slowest:
        joined = _dipole(params, sine_f)
    elif paired.params["slow"] < AT_BOUND * slowest:
        # The steps pinned a pair and the sines pulled it to the slowest bound: a few degrees
        # of phase at their lowest frequency, which a pair far below them cannot be told by
        # (PX4 SIH, x: the steps' pole at 13 s, the joint fit's at its 20 s bound and no
        # pair, and the first order left in its place, K 0.74, validated at 10.1 / 10.7 %).
        # The steps' own pair stands, on the sines' band.
        joined = _dipole(paired.params, sine_f)
    # The steps leading: where the sines' band and the steps disagree (PX4 SIH's z: the
    # sines' phase at 8 rad/s asks for a delay of 0.066 s, the steps' rise for 0.026 s), the
    # joint fit settles between them (5.1 % MAPD on the tune's z steps against 2.7 % led by
    # them, the sines' rms log error 0.05 -> 0.14).
    led = _steps_led(x0, sine_f, data, limits, led_box(data, sines[0]))
    # The other way to share the work: the steps own the pair, the sines the band, in turn.
    # In the joint fit the sines weigh about 40 times the steps and can move a pair far below
    # them (PX4 SIH's x, another tune: 17.9 / 16.7 s against the steps' 4.8 s / 0.9, 4.9 %
    # MAPD against 3.2 % this way); near the band they see it, and there the joint fit does
    # better (PX4 SIH's z). The one whose steps fit better is kept (by_steps then asks a
    # close pair for more).
    turns = _alternated(best.x, base, data, sine_f, limits, box, slowest)
    found = [f for f in (joined, led, turns) if f is not None]
    if not found:
        return None
    chosen = min(found, key=lambda f: step_error(f, data, limits))
    return _linearized(chosen, sine_f, data, limits, box, len(sines[0]))


def _linearized(fit: Fit, sine_f, data: list[StepData], limits, box, sine_runs: int) -> Fit:
    """``fit`` with the least squares led by the steps linearized at it, for its bootstrap
    over the sine and the step runs (:class:`~.bootstrap.Linearized`; whichever way it was
    found, its intervals are those of the fit led by the steps, about it)."""
    lo, hi = box
    x = np.clip(pack("first_order_dipole", fit.params), lo, hi)

    def f(z: np.ndarray) -> np.ndarray:
        dip = linear_entry(Fit("first_order_dipole", unpack("first_order_dipole", z), 0.0), limits)
        return np.concatenate([sine_f(z), STEP_LEAD * step_residuals(dip, data)])

    base = f(x)
    h = 1e-3 * np.maximum(1.0, np.abs(x))
    h = np.where(x + h > hi, -h, h)
    jac = np.stack([(f(x + np.eye(len(x))[i] * h[i]) - base) / h[i] for i in range(len(x))], 1)
    groups = run_groups(sine_runs, data)
    return replace(fit, linearized=Linearized(x, len(x), base, jac, groups, sine_runs, lo, hi))


def led_box(data: list[StepData], omega: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Bounds of the packed dipole led by the steps: its pole below the sine band (``omega``,
    rad/s) and within :data:`LED_POLE_HOLDS` times the longest step hold; None where that is
    below the band."""
    lo, hi = (np.array(b, dtype=float) for b in bounds("first_order_dipole"))
    lo[2] = max(lo[2], -np.log(np.min(omega)))
    hi[2] = min(hi[2], np.log(LED_POLE_HOLDS * max(d.hold_s for d in data)))
    return None if lo[2] >= hi[2] else (lo, hi)


def _steps_led(x0, sine_f, data: list[StepData], limits, box) -> Fit | None:
    """The joint fit led by the steps (:data:`STEP_LEAD`) in ``box`` (:func:`led_box`).
    None where the fit ends at its slowest pole, or there is no box (the hold is below the
    sine band)."""
    if box is None:
        return None
    lo, hi = box
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    led = _dipole(_joint(x0, sine_f, data, limits, box, STEP_LEAD), sine_f)
    return None if led.params["slow"] > AT_BOUND * np.exp(hi[2]) else led


def _joint(x0, sine_f, data: list[StepData], limits, box, step_weight: float) -> dict:
    """All five dipole parameters fitted on sines and steps together from ``x0`` (packed),
    the steps' residuals weighed ``step_weight`` times."""

    def f(x: np.ndarray) -> np.ndarray:
        fit = Fit("first_order_dipole", unpack("first_order_dipole", x), 0.0)
        steps = step_residuals(linear_entry(fit, limits), data)
        return np.concatenate([sine_f(x), step_weight * steps])

    res = least_squares(f, x0, bounds=box, diff_step=1e-3, ftol=FIT_TOL, xtol=FIT_TOL)
    return {k: float(v) for k, v in unpack("first_order_dipole", res.x).items()}


def _dipole(params: dict[str, float], sine_f) -> Fit:
    """The dipole of ``params`` with its sine error."""
    params = {k: float(v) for k, v in params.items()}
    x = pack("first_order_dipole", params)
    sine_mse = float(np.mean(sine_f(x) ** 2) * 2)  # real and imaginary parts per frequency
    return Fit("first_order_dipole", params, sine_mse, ("slow", "ratio"))


def _pair_on_steps(band: Fit, data: list[StepData], limits: dict | None, box, starts):
    """The least-squares pair ``(log b, log a/b)`` on the steps holding the first-order band
    ``band`` (``K a / b``, ``tau``, ``d``), best of ``starts``."""
    lo, hi = box
    best = None
    for b0, r0 in starts:
        res = least_squares(
            lambda x: step_residuals(linear_entry(with_pair(band, *np.exp(x)), limits), data),
            np.clip(np.log([b0, r0]), lo + 1e-9, hi - 1e-9),
            bounds=(lo, hi),
            diff_step=1e-3,
            ftol=FIT_TOL,
            xtol=FIT_TOL,
        )
        if best is None or res.cost < best.cost:
            best = res
    return best


def _band_on_sines(pair: np.ndarray, band: Fit, sine_f, box) -> Fit:
    """``K``, ``tau`` and ``d`` refitted on the sines holding the pair ``(log b, log a/b)``;
    returned as the first-order band the steps see it through (``K a / b``, ``tau``, ``d``)."""
    free = [0, 1, 4]
    lo, hi = box
    x0 = pack("first_order_dipole", with_pair(band, *np.exp(pair)).params)
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)

    def f(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = z
        return sine_f(x)

    x0[free] = least_squares(f, x0[free], bounds=(lo[free], hi[free]), diff_step=1e-3).x
    p = unpack("first_order_dipole", x0)
    gain = p["gain"] * p["zero"] / p["slow"]
    return Fit("first_order", {"gain": gain, "tau": p["tau"], "delay": p["delay"]}, 0.0)


def _alternated(pair, base, data, sine_f, limits, box, slowest) -> Fit | None:
    """The pair on the steps and the band on the sines in turn, from the steps' first pair
    ``pair``; None where the steps put it at the slowest bound, first or then."""
    lo, hi = box[0][2:4], box[1][2:4]
    if np.exp(pair[0]) >= AT_BOUND * slowest:  # the steps pinned no pair to begin with
        return None
    band = _band_on_sines(pair, base, sine_f, box)
    again = _pair_on_steps(band, data, limits, (lo, hi), (tuple(np.exp(pair)),)).x
    if np.exp(again[0]) >= AT_BOUND * slowest or np.all(again >= hi - NO_PAIR_LOG):
        return None
    band = _band_on_sines(again, band, sine_f, box)
    return _dipole(with_pair(band, *np.exp(again)).params, sine_f)
