"""The acceleration and jerk limits an autopilot puts in front of its stabilizer, from data.

A run is **limited** when the vehicle's peak acceleration falls short of what the linear model
(the axis entry without limits, with its dead time) predicts on the same command by more than
:data:`LIMITED_FRACTION`: a large step, or a fast large sine (which a rate limit turns into a
triangle whose slope is the limit). Accelerations are Savitzky-Golay derivatives of the
velocity (window :data:`SG_WINDOW_S`, at most a sixth of a sine's period), applied alike to
the data and to the model.

**The fit.** Where any run's peak falls below :data:`SEARCH_FRACTION` of the linear model's,
or the linear model scores the steps above :data:`SEARCH_MAPD_PCT` MAPD (a jerk limit slows
onsets, not peaks), all the step runs (where they do not pin the limit down, the most
limited sines: their triangles are fitted worse) are fitted together, since one vehicle has
one pair of limits. All of them, not the limited ones only: a step below the limit says
where it is not, and a jerk-limited shaper whose acceleration limit is barely reached slows
its steps less than the peak test sees (ArduCopter SITL at ``WPNAV_ACCEL_Z=300``: its z steps' peaks
0.81-0.84 of the linear model's, none limited; the one limited sine left the limit
unreached, and without a limiter those steps validated at 13.5 % MAPD against 1.8 % with
the steps' 3.05 m/s^2 and 4.6 m/s^3, for 3.0 and ``PSC_JERK_Z`` 5). The fit:
the Hammerstein model of :mod:`~cotsuav.identification.hammerstein` (the entry's linear part
and dead time, a limiter ``a``, ``j`` in front) is simulated on every run's command for a grid
of candidate pairs around the highest peak acceleration, all in one batch; each run's mean
squared velocity error is divided by its amplitude squared (small and large runs weigh alike)
and the errors are summed over the runs.

**A valley, not a point.** On an autopilot's steps the error can have a long valley in
``(a, j)``: a lower acceleration limit with a lower jerk limit explains a few steps about as
well as a higher one with a higher jerk, because the linear part's lag trades with the jerk
limiter's (ArduCopter SITL, WPNAV_ACCEL 2 m/s^2, steps of 1 and 2 m/s: fits within 25 % of
the least error from 1.7 to 2.4 m/s^2, and the least-error point fell at either end from one
flight to the next; a 3 m/s step, 2.5 s at the limit, pins it). The estimate is the least
error (refined by a parabola in ``log a``), the jerk limit the best one at that acceleration
(refined in ``log j``). The accelerations whose best jerk explains the runs within
:data:`VALLEY_RATIO` of the least error (the stretch of the valley around it) are kept as
``accel_limit_consistent_mps2``: what the data cannot tell apart. The 95 % interval is the
percentiles of the same fit over runs drawn with replacement (:data:`BOOTSTRAP_SAMPLES`,
seeded), computed from the per-run errors without new simulations, widened to that stretch.
Each run's own best pair is kept as evidence.

**The limiter's lag.** Near its target the jerk-limited shaper is a first-order lag of
``a / j`` (:mod:`~cotsuav.identification.hammerstein`), part of the small-signal lag ``T``
the sines measure (:func:`linear_lag`: the linear part's group delay at zero frequency, dead
time included), and the identified entries keep it inside their linear part (``linear_part``
``small_signal``). So ``a / j`` is searched within :data:`LAG_BAND` of ``T``, the jerk as
``k = j / a`` (1/s): at most ``T``, since what follows the limiter,
``G(s) (1 + (a/j) s) / K``, cannot lead it; at least three quarters of it, since an
autopilot's shaper is the slow part of its small-signal response, its loops tracking the
shaped reference within tens of milliseconds (ArduCopter SITL: ``WPNAV_ACCEL / PSC_JERK_XY``
and ``WPNAV_ACCEL_Z / PSC_JERK_Z`` are 0.7-1.1 of ``T`` on twelve campaigns). Outside the
band, along the valley, a limiter lag of seconds and the lead that divides it out explained
the steps as well as the real one: ArduCopter SITL at ``WPNAV_ACCEL=400``,
``PSC_JERK_XY=4`` (``T`` 1.06 s) read 4.74 m/s^2 with 0.5 m/s^3, in the band 3.65 with 3.6.
A rate limit alone (no jerk, no lag) stays a candidate, taken only where it lowers the
summed error by more than :data:`RATE_ONLY_GAIN` against the band's best: it trades with a
higher limit (``WPNAV_ACCEL=500``: 6.29 m/s^2 without a jerk, 4.19 with 4.8 m/s^3 in the
band, for 5.0 and 5). Where a shaper is much faster than the vehicle behind it the band is
wrong, and the jerk with it: the shaped built-in vehicle (``a / j`` 0.5 s, ``T`` 1.42 s)
reads 2.45 m/s^2 for 2.85 (its 2.5 on the command, times its gain 1.14), and 2.3 m/s^3
for 5.7. A linear part given as the dynamics after
the limiter (``after_limiter``) holds none of its lag: there the jerk itself is searched,
over :data:`JERK_GRID`.

**Reached or not.** Runs can be limited by the jerk, or by the dynamics, without reaching the
acceleration limit. The grid therefore also holds limits far above anything seen
(:data:`UNREACHED_ACCEL`); the limit is pinned down only when the best of those explains the
runs at least :data:`PINNED_RATIO` times worse than the best reached one. In the band an
unreached limit still has a jerk, ``a k``, and a jerk limit shapes every onset, reached or
not; so there the candidates go on past the peaks (:data:`ONSET_ACCEL`, up to 8 x the peak;
its top is no limiter at all), and where the least error of all lies at or above the top of
the reached grid (2 x the peak) and below the grid's top, and is :data:`PINNED_RATIO` times
below the best reached one's or the no limiter's, the steps' onsets set the limit
(``limits_evidence.set_by_onsets``). ArduCopter SITL at ``PSC_JERK_Z=2.92``,
``WPNAV_ACCEL_Z=4.96`` (``a / j`` 1.7 s; ``tests/data/arducopter_sitl_z_slow_shaper``): steps
of 1.25-1.5 m/s peak near 1.6 m/s^2, the unreached candidates explained them at 0.1-0.25
of the reached ones' error, and z validated at 4.45 / 5.95 % with no limiter (its log at
8.8 / 15.1 %); from the onsets 4.88 m/s^2 with 2.93 m/s^3 and 0.71 / 0.89 % (log: 4.55,
3.6 / 5.7 %). At ``WPNAV_ACCEL=763``, ``PSC_JERK_XY=2.18`` (``a / j`` 3.5 s;
``..._xy_slow_shaper``) the least error of the first estimate sat at 2 x the peak, the next
candidate 1.18 x above it and no limiter 5.0 x: a dipole took the shaper's lag, and x/y
validated at 3.8 / 5.9 and 9.7 / 15.8 % with no limit; from the onsets 6.82 m/s^2 and 2.02
m/s^3, 1.5 / 1.8 and 1.4 / 1.8 %. A flat profile sets nothing (PX4 SIH's x,
``px4_sih_x_overshoot``: within 0.98-1.17 of the best reached one from 2.45 to 8 x). Such a
limit must also earn its place in :mod:`.shaper_check`. And its jerk must take at least
:data:`ONSET_RAMP_S` to build the steps' highest acceleration: a multirotor builds its
acceleration by tilting within about a tenth of a second, which a first-order linear part
does not hold, and that rounding of the onsets alone reads as a "limit" 3-7 x above the
peaks (the built-in vehicle, RotorPy and a soft PX4 SIH z: 8-34 m/s^2 built in 0.04-0.08 s;
the ArduCopter shapers above took 0.5-1.3 s). Otherwise, and where no run is limited, the
limit is None and the highest acceleration seen is a lower bound.

**Jerk.** In the band the jerk is reported with the limit (it carries the limiter's lag),
unless the rate limit alone was taken. Over :data:`JERK_GRID` it is reported only where it
changes the response: at the estimated acceleration, the best finite jerk must lower the
summed error by more than :data:`JERK_SHOWN_GAIN` against no jerk limit, below the top of the
grid; else None.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from ..dataset import Run, iter_runs
from ..errors import DataError
from .hammerstein import SMALL_SIGNAL, hold, simulate_runs, uniform_grid
from .limit_valley import valley_estimate

#: A run is limited when its peak acceleration is below this fraction of the linear model's.
LIMITED_FRACTION = 0.8
#: The limits are fitted where any run's peak is below this fraction of the linear model's
#: (a jerk limit whose acceleration limit is barely reached lowers them less than
#: :data:`LIMITED_FRACTION`: ArduCopter SITL's z at ``WPNAV_ACCEL_Z=300``, 0.81-0.84; at
#: ``WPNAV_ACCEL_Z=350``, 0.91-0.92, where at 0.9 no limit was fitted and z validated at 12.3 %
#: MAPD); above it everywhere (the built-in vehicle without limits: 0.97 and up), nothing is
#: fitted.
SEARCH_FRACTION = 0.95
#: The limits are also fitted where the linear part alone scores the step runs above this
#: mean MAPD (%): a jerk limit whose acceleration limit is not reached slows the steps' onsets
#: but leaves their peaks (ArduCopter SITL at ``PSC_JERK_Z=7.3``, ``WPNAV_ACCEL_Z=4.25``,
#: 4.6 kg: peaks 0.95-1.0 of the linear model's, and the steps at 9.5 % MAPD without a limiter).
#: A shaper the steps do no better with is set aside afterwards
#: (:mod:`~cotsuav.identification.shaper_check`).
SEARCH_MAPD_PCT = 3.0
#: Savitzky-Golay window of the acceleration estimate (s) and its polynomial order.
SG_WINDOW_S = 0.4
SG_ORDER = 2
#: Candidate accelerations, as multiples of the highest peak acceleration of the fitted runs.
ACCEL_GRID = tuple(np.geomspace(0.6, 2.0, 21))
#: Candidate accelerations of a limit the runs do not reach (multiples of the peak): the limit
#: is pinned down only when the best of these explains the runs at least
#: :data:`PINNED_RATIO` times worse (squared error) than the best reached one.
UNREACHED_ACCEL = (3.0, 4.5, 6.5)
PINNED_RATIO = 1.25
#: Further unreached candidates (multiples of the peak) where the onsets may set the limit.
ONSET_ACCEL = (2.45, 3.7, 5.4, 8.0)
#: Least time (s) the onsets' jerk may take to build the steps' highest acceleration for the
#: onsets to set a limit: a multirotor builds its acceleration by tilting, within about a
#: tenth of a second, and a jerk faster than that is the tilt's rounding of the onsets, which
#: the linear part does not hold (module docstring, "Reached or not").
ONSET_RAMP_S = 0.2
#: Accelerations whose best jerk explains the runs within this ratio of the least summed
#: squared error are consistent with the runs (``accel_limit_consistent_mps2``).
VALLEY_RATIO = 1.25
#: Candidate jerk limits (m/s^3) where the entry's linear part follows the limiter
#: (``linear_part`` ``after_limiter``): it holds no lag of the limiter's to bound it; ``inf``
#: is no jerk limit, reported only where a finite one lowers the summed squared error by
#: more than :data:`JERK_SHOWN_GAIN`.
JERK_GRID = (*np.geomspace(0.5, 40.0, 17), np.inf)
JERK_SHOWN_GAIN = 0.2
#: The limiter's small-signal lag ``a / j`` is searched within these fractions of the linear
#: part's own, ``T`` (module docstring, "The limiter's lag"), at :data:`LAG_POINTS` points.
LAG_BAND = (0.75, 1.0)
LAG_POINTS = 7
#: Least ``T`` (s) the band uses (a linear part with a lead at DC leaves the limiter no lag).
MIN_LAG_S = 0.02
#: The rate limit alone (no jerk limit, no lag) is taken only where it lowers the summed
#: squared error by more than this fraction against the best jerk in the band (its errors
#: are weighed up by ``1 / (1 - RATE_ONLY_GAIN)``, also in ``jerk_error_reduction``).
RATE_ONLY_GAIN = 0.2
#: Sample period (s) the candidates are simulated and scored at, at most (decimated to it).
FIT_DT_S = 0.04
#: Sine runs fitted per axis at most (the most limited), and the seconds of each used.
MAX_SINE_RUNS = 6
SINE_FIT_S = 8.0
BOOTSTRAP_SAMPLES = 2000


def estimate_limits(
    step_runs: Iterable[Run] | pd.DataFrame,
    entry: dict,
    sine_runs: Iterable[Run] | pd.DataFrame | None = None,
    rng: int | np.random.Generator | None = 0,
    onsets: bool = False,
) -> dict:
    """Acceleration (and jerk) limit of one axis from its step and sine runs.

    Parameters
    ----------
    step_runs : iterable of Run or DataFrame
        The axis's step runs (a dataset table is read with
        :func:`~cotsuav.dataset.iter_runs`; its sine runs are ignored here).
    entry : dict
        Model-file axis entry of the linear part: ``num``, ``den``, ``gain``, ``delay_s`` (s).
    sine_runs : iterable of Run or DataFrame, optional
        Sine runs of the axis (those the LTI check rejects are the useful ones).
    rng : int or Generator, optional
        Seed of the bootstrap over runs.
    onsets : bool, optional
        Let the steps' onsets set a limit they do not reach (module docstring, "Reached or
        not"); off by default, the identification asks it.

    Returns
    -------
    dict
        Keys for the axis entry: ``accel_limit_mps2`` (m/s^2 or None: not reached),
        ``accel_limit_ci95`` ([lo, hi] or None), ``jerk_limit_mps3`` (m/s^3 or None: not
        shown), ``jerk_limit_ci95``, ``accel_limit_lower_bound_mps2`` (the highest
        acceleration seen when the limit is not reached, else None) and ``limits_evidence``:
        ``runs`` (per run: peak accelerations measured and predicted by the linear model,
        m/s^2, whether limited, its own best limits), ``limited_runs`` and ``fitted_runs``
        (ids), ``max_accel_seen_mps2``, the fit's error ratios and a ``note``.
    """
    steps = [r for r in _runs(step_runs) if r.kind == "step"]
    sines = [r for r in _runs(sine_runs) if r.kind == "sine"] if sine_runs is not None else []
    if not steps and not sines:
        raise DataError("estimate_limits: no step or sine runs given")
    axes = sorted({r.axis for r in steps + sines})
    if len(axes) > 1:
        raise DataError(f"estimate_limits: runs on axes {', '.join(axes)}; give one axis's runs")
    rows = [_peaks(r, entry) for r in steps + sines]
    limited = [i for i, row in enumerate(rows) if row["limited"]]
    sine_lim = sorted((i for i in limited if rows[i]["kind"] == "sine"), key=_ratio(rows))
    # Where any run falls short: every step run (those below the limit say where it is not);
    # where they do not pin it, the most limited sines (their triangles fit worse).
    short = any(
        row["peak_accel_mps2"] < SEARCH_FRACTION * row["linear_peak_accel_mps2"] for row in rows
    )
    # A jerk limit can slow the onsets and not the peaks: the steps then score badly without it.
    linear_mapd = _linear_steps_mapd(steps, entry) if steps else None
    short = short or (linear_mapd is not None and linear_mapd > SEARCH_MAPD_PCT)
    runs = steps + sines
    fit, fit_idx = None, []
    for idx in (list(range(len(steps))) if short else [], sine_lim[:MAX_SINE_RUNS]):
        if not idx:
            continue
        peaks = np.array([rows[i]["peak_accel_mps2"] for i in idx])
        fit = _fit_runs([runs[i] for i in idx], peaks, entry, np.random.default_rng(rng), onsets)
        fit_idx = idx
        if fit["accel"] is not None:
            break
    if fit is not None:
        for i, (a, j) in zip(fit_idx, fit.pop("per_run"), strict=True):
            rows[i]["fit_accel_mps2"] = a
            rows[i]["fit_jerk_mps3"] = j if np.isfinite(j) else None
    out = _summary(rows, fit, fit_idx)
    out["limits_evidence"]["linear_steps_mapd_pct"] = linear_mapd
    return out


def _linear_steps_mapd(steps: list[Run], entry: dict) -> float:
    """Mean MAPD (%) of the step runs under the linear part alone, scored as ``validate``
    scores them."""
    from .step_score import steps_mapd  # it simulates through hammerstein, as this module

    return float(np.mean([score for score, _ in steps_mapd(entry, steps, limits=False)]))


def _runs(runs: Iterable[Run] | pd.DataFrame | None) -> list[Run]:
    if runs is None:
        return []
    return list(iter_runs(runs)) if isinstance(runs, pd.DataFrame) else list(runs)


def _ratio(rows: list[dict]):
    return lambda i: rows[i]["peak_accel_mps2"] / rows[i]["linear_peak_accel_mps2"]


def _uniform(r: Run) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The run on a uniform grid: times (s), command (m/s), velocity (m/s), period (s)."""
    grid, dt, uniform = uniform_grid(r.t)
    if uniform:
        return r.t, r.cmd, r.vel, dt
    return grid, hold(r.t, r.cmd, grid), np.interp(grid, r.t, r.vel), dt


def acceleration(r: Run, vel: np.ndarray, dt: float) -> np.ndarray:
    """Savitzky-Golay derivative (m/s^2) of ``vel`` (m/s) sampled every ``dt`` (s) in run ``r``."""
    window_s = SG_WINDOW_S
    if r.kind == "sine":
        window_s = min(window_s, 2 * np.pi / r.omega / 6)
    n = max(int(round(window_s / dt)) | 1, 5)  # odd, above the polynomial order
    n = min(n, len(vel) if len(vel) % 2 else len(vel) - 1)
    if n <= SG_ORDER:
        return np.gradient(vel, dt)
    return savgol_filter(vel, n, SG_ORDER, deriv=1, delta=dt, axis=0)


def _start(entry: dict, cmd: np.ndarray) -> float:
    """The model's start velocity (m/s): steady state at the run's first command."""
    return float(entry["gain"]) * float(cmd[0])


def _peaks(r: Run, entry: dict) -> dict:
    """Peak accelerations (m/s^2) of run ``r``, measured and as the linear model predicts."""
    t, cmd, vel, dt = _uniform(r)
    lin = simulate_runs(entry, [(t, cmd, _start(entry, cmd))], limits=False)[0]
    meas = float(np.max(np.abs(acceleration(r, vel, dt))))
    pred = float(np.max(np.abs(acceleration(r, lin, dt))))
    return {
        "run": r.run,
        "kind": r.kind,
        "peak_accel_mps2": meas,
        "linear_peak_accel_mps2": pred,
        "limited": bool(meas < LIMITED_FRACTION * pred),
    }


def _fit_runs(
    runs: list[Run], peaks: np.ndarray, entry: dict, rng: np.random.Generator, onsets: bool
) -> dict:
    """Least-squares limits shared by the limited runs (module docstring)."""
    data = []
    for r in runs:
        t, cmd, vel, dt = _uniform(r)
        if r.kind == "sine":
            keep = t - t[0] <= SINE_FIT_S
            t, cmd, vel = t[keep], cmd[keep], vel[keep]
        # Fitted at FIT_DT_S at most: the limiter's ramps last tenths of a second, and the
        # candidates' simulation costs a Python step per sample (50 Hz telemetry: half).
        k = max(1, int(FIT_DT_S / dt + 1e-9))
        data.append((t[::k], cmd[::k], vel[::k], r))
    n = len(ACCEL_GRID)
    banded = entry.get("linear_part", SMALL_SIGNAL) == SMALL_SIGNAL
    unreached = np.sort(UNREACHED_ACCEL + (ONSET_ACCEL if onsets and banded else ()))
    pin = n + np.searchsorted(unreached, UNREACHED_ACCEL)  # the pinned test's, as ever
    accels = peaks.max() * np.concatenate([ACCEL_GRID, unreached])
    if banded:
        # The jerk searched as the limiter's small-signal rate k = j / a (1/s), its lag 1 / k
        # in the band of the linear part's; inf (a rate limit alone) last, its error weighed up.
        lag = max(linear_lag(entry), MIN_LAG_S)
        rates = 1.0 / np.geomspace(LAG_BAND[1] * lag, LAG_BAND[0] * lag, LAG_POINTS)
        rates = np.append(rates, np.inf)
        weigh = np.append(np.ones(LAG_POINTS), 1.0 / (1.0 - RATE_ONLY_GAIN))
        a_g, k_g = np.meshgrid(accels, rates, indexing="ij")
        err = _errors(entry, data, a_g, a_g * k_g) * weigh  # (runs, na, nk)
    else:  # the jerk itself searched, its axis the same for every acceleration
        rates = np.asarray(JERK_GRID)
        a_g, k_g = np.meshgrid(accels, rates, indexing="ij")
        err = _errors(entry, data, a_g, k_g)
    total = err.sum(axis=0)
    profile = total.min(axis=1)  # least error at each acceleration
    best_reached = profile[:n].min()
    pinned_by = float(profile[pin].min() / best_reached) if best_reached > 0 else np.inf
    # Beyond the peaks: in the band an unreached limit still has a jerk, ``a k``, and it
    # shapes every onset; where the least error of all lies at or above the top of the reached
    # grid, below the grid's top (no limiter), and clearly below the best reached one's or the
    # no limiter's, the onsets set it (module docstring, "Reached or not").
    least = int(np.argmin(profile))
    beyond = bool(
        onsets
        and banded
        and n - 1 <= least < len(profile) - 1
        and max(best_reached, profile[-1]) >= PINNED_RATIO * profile[least]
    )
    span = slice(None) if beyond else slice(0, n)
    accel, rate, valley, gain = valley_estimate(
        total[None, span], a_g[span, 0], rates, VALLEY_RATIO
    )
    jerk = accel * rate if banded else rate
    if beyond and not peaks.max() / jerk[0] >= ONSET_RAMP_S:
        # A jerk that builds the steps' peak faster than a multirotor tilts is the tilt's
        # rounding of the onsets, not a shaper's (module docstring, "Reached or not").
        beyond, span = False, slice(0, n)
        accel, rate, valley, gain = valley_estimate(
            total[None, span], a_g[span, 0], rates, VALLEY_RATIO
        )
        jerk = accel * rate
    reached = beyond or bool(pinned_by >= PINNED_RATIO and accel[0] < a_g[n - 1, 0])
    reduction = float(gain[0])
    shown = bool(
        np.isfinite(rate[0]) and (banded or (reduction > JERK_SHOWN_GAIN and rate[0] < rates[-2]))
    )
    counts = np.stack([np.bincount(d, minlength=len(runs)) for d in _draws(len(runs), rng)])
    boot = np.tensordot(counts, err[:, span], axes=1)  # (draws, na, nk): each draw's error
    b_accel, b_rate, *_ = valley_estimate(boot, a_g[span, 0], rates, VALLEY_RATIO)
    b_jerk = b_accel * b_rate if banded else b_rate
    per_run = [
        (float(a[0]), float(a[0] * k[0] if banded else k[0]))
        for a, k, *_ in (
            valley_estimate(e[None, span], a_g[span, 0], rates, VALLEY_RATIO) for e in err
        )
    ]
    lo, hi = valley[0]
    ci = _interval(b_accel)
    return {
        "accel": float(accel[0]) if reached else None,
        "accel_ci95": [min(ci[0], lo), max(ci[1], hi)] if reached else None,
        "accel_consistent": [float(lo), float(hi)] if reached else None,
        "jerk": float(jerk[0]) if shown and reached else None,
        "jerk_ci95": _interval(b_jerk) if shown and reached else None,
        "jerk_error_reduction": reduction,
        "unreached_error_ratio": pinned_by if np.isfinite(pinned_by) else None,  # JSON
        "set_by_onsets": beyond,
        "per_run": per_run,
    }


def linear_lag(entry: dict) -> float:
    """Small-signal lag (s) of an axis entry's linear part: its group delay at zero
    frequency, ``den'(0)/den(0) - num'(0)/num(0)``, plus its dead time."""
    num = np.trim_zeros(np.asarray(entry["num"], dtype=float), "f")
    den = np.trim_zeros(np.asarray(entry["den"], dtype=float), "f")
    lead = num[-2] / num[-1] if len(num) > 1 else 0.0
    lag = den[-2] / den[-1] if len(den) > 1 else 0.0
    return float(lag - lead + float(entry.get("delay_s") or 0.0))


def _draws(n: int, rng: np.random.Generator) -> np.ndarray:
    """Run indices of the bootstrap draws (with replacement), one row a draw."""
    return rng.integers(0, n, size=(BOOTSTRAP_SAMPLES, n))


def _interval(values: np.ndarray) -> list[float | None]:
    """The 2.5 and 97.5 percentiles of ``values`` (None for an end at ``inf``: no limit)."""
    ends = np.percentile(values, [2.5, 97.5], method="nearest")
    return [float(v) if np.isfinite(v) else None for v in ends]


def _errors(entry: dict, data: list, accel: np.ndarray, jerk: np.ndarray) -> np.ndarray:
    """Mean squared velocity error of each run for each candidate, relative to the run's
    amplitude squared (so small and large runs weigh alike): shape (runs, *accel.shape)."""
    n_cand = accel.size
    sims = simulate_runs(
        entry,
        [(t, cmd, _start(entry, cmd)) for t, cmd, _, _ in data for _ in range(n_cand)],
        accel=np.tile(accel.reshape(-1), len(data)),
        jerk=np.tile(jerk.reshape(-1), len(data)),
    )
    err = np.empty((len(data), n_cand))
    for k, (_, _, vel, r) in enumerate(data):
        sim = np.stack(sims[k * n_cand : (k + 1) * n_cand], axis=1)
        err[k] = np.mean((sim - vel[:, None]) ** 2, axis=0) / r.amplitude**2
    return err.reshape((len(data), *accel.shape))


def _summary(rows: list[dict], fit: dict | None, fit_idx: list[int]) -> dict:
    seen = max(row["peak_accel_mps2"] for row in rows)
    accel = None if fit is None else fit["accel"]
    if accel is not None and fit is not None and fit["set_by_onsets"]:
        note = (
            f"limit from the onsets of {len(fit_idx)} run(s): not reached (peaks up to "
            f"{seen:.3g} m/s^2), its jerk shapes them"
        )
    elif accel is not None:
        note = f"limit from {len(fit_idx)} run(s)"
    elif fit is not None:
        note = (
            f"limit >= {seen:.3g} m/s^2 not reached: a limit that {len(fit_idx)} fitted "
            "run(s) do not reach explains them as well"
        )
    else:
        note = f"limit >= {seen:.3g} m/s^2 not reached"
    return {
        "accel_limit_mps2": accel,
        "accel_limit_ci95": None if fit is None else fit["accel_ci95"],
        "accel_limit_lower_bound_mps2": seen if accel is None else None,
        "accel_limit_consistent_mps2": None if fit is None else fit["accel_consistent"],
        "jerk_limit_mps3": None if fit is None else fit["jerk"],
        "jerk_limit_ci95": None if fit is None else fit["jerk_ci95"],
        "limits_evidence": {
            "runs": rows,
            "limited_runs": [row["run"] for row in rows if row["limited"]],
            "fitted_runs": [rows[i]["run"] for i in fit_idx],
            "max_accel_seen_mps2": seen,
            "jerk_error_reduction": None if fit is None else fit["jerk_error_reduction"],
            "unreached_error_ratio": None if fit is None else fit["unreached_error_ratio"],
            "set_by_onsets": False if fit is None else fit["set_by_onsets"],
            "limited_fraction": LIMITED_FRACTION,
            "note": note,
        },
    }
