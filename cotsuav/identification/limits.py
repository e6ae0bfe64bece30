"""The acceleration and jerk limits an autopilot puts in front of its stabilizer, from data.

A run is **limited** when the vehicle's peak acceleration falls short of what the linear model
(the axis entry without limits, with its dead time) predicts on the same command by more than
:data:`LIMITED_FRACTION`: a large step, or a fast large sine (which a rate limit turns into a
triangle whose slope is the limit). Accelerations are Savitzky-Golay derivatives of the
velocity (window :data:`SG_WINDOW_S`, at most a sixth of a sine's period), applied alike to
the data and to the model.

**The fit.** The limited steps (or, when no step is limited, the most limited sines: their
triangles are fitted worse) are fitted together, since one vehicle has one pair of limits:
the Hammerstein model of :mod:`~cotsuav.identification.hammerstein` (the entry's linear part
and dead time, a limiter ``a``, ``j`` in front) is simulated on every run's command for a grid
of candidate pairs around the highest peak acceleration, all in one batch, then on a finer
grid around the best; each run's mean squared velocity error is divided by its amplitude
squared (small and large runs weigh alike) and the errors are summed over the runs. The best
pair, refined by parabolas through the errors in ``log a`` and ``log j``, is the estimate;
its 95 % interval is the percentiles of the same fit over runs drawn with replacement
(:data:`BOOTSTRAP_SAMPLES`, seeded), computed from the per-run errors without new
simulations. Each run's own best pair is kept as evidence.

**Reached or not.** Runs can be limited by the jerk, or by the dynamics, without reaching the
acceleration limit. The grid therefore also holds limits far above anything seen
(:data:`UNREACHED_ACCEL`); the limit is pinned down only when the best of those explains the
runs at least :data:`PINNED_RATIO` times worse than the best reached one. Otherwise, and where
no run is limited, the limit is None and the highest acceleration seen is a lower bound.

**Jerk.** The jerk limit is reported only where it changes the response: the best finite jerk
must lower the summed error by more than :data:`JERK_SHOWN_GAIN` against the best fit without
one, below the top of the jerk grid; else None.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from ..dataset import Run, iter_runs
from ..errors import DataError
from .hammerstein import hold, simulate_runs, uniform_grid

#: A run is limited when its peak acceleration is below this fraction of the linear model's.
LIMITED_FRACTION = 0.8
#: Savitzky-Golay window of the acceleration estimate (s) and its polynomial order.
SG_WINDOW_S = 0.4
SG_ORDER = 2
#: Candidate accelerations, as multiples of a run's own peak acceleration (coarse grid), and
#: the fine grid around the best candidate (multiples of it).
COARSE_ACCEL = tuple(np.geomspace(0.6, 2.0, 11))
FINE_ACCEL = tuple(np.geomspace(0.8, 1.25, 15))
#: Candidate accelerations of a limit the runs do not reach (multiples of the peak): the limit
#: is pinned down only when the best of these explains the runs at least
#: :data:`PINNED_RATIO` times worse (squared error) than the best reached one.
UNREACHED_ACCEL = (3.0, 4.5, 6.5)
PINNED_RATIO = 1.25
#: Candidate jerk limits (m/s^3); ``inf`` is no jerk limit. Fine grid: multiples of the best.
COARSE_JERK = (*np.geomspace(0.5, 40.0, 11), np.inf)
FINE_JERK = tuple(np.geomspace(0.6, 1.67, 7))
#: A run shows the jerk limit when the best finite jerk cuts its squared error by this much.
JERK_SHOWN_GAIN = 0.2
#: Sine runs fitted per axis at most (the most limited), and the seconds of each used.
MAX_SINE_RUNS = 6
SINE_FIT_S = 8.0
BOOTSTRAP_SAMPLES = 2000


def estimate_limits(
    step_runs: Iterable[Run] | pd.DataFrame,
    entry: dict,
    sine_runs: Iterable[Run] | pd.DataFrame | None = None,
    rng: int | np.random.Generator | None = 0,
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
    # Steps when any is limited; else the most limited sines (their triangles fit worse).
    fit_idx = [i for i in limited if rows[i]["kind"] == "step"] or sine_lim[:MAX_SINE_RUNS]
    fit = None
    if fit_idx:
        runs = steps + sines
        peaks = np.array([rows[i]["peak_accel_mps2"] for i in fit_idx])
        fit = _fit_runs([runs[i] for i in fit_idx], peaks, entry, np.random.default_rng(rng))
        for i, (a, j) in zip(fit_idx, fit.pop("per_run"), strict=True):
            rows[i]["fit_accel_mps2"] = a
            rows[i]["fit_jerk_mps3"] = j if np.isfinite(j) else None
    return _summary(rows, fit, fit_idx)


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


def _fit_runs(runs: list[Run], peaks: np.ndarray, entry: dict, rng: np.random.Generator) -> dict:
    """Least-squares limits shared by the limited runs (module docstring)."""
    data = []
    for r in runs:
        t, cmd, vel, dt = _uniform(r)
        if r.kind == "sine":
            keep = t - t[0] <= SINE_FIT_S
            t, cmd, vel = t[keep], cmd[keep], vel[keep]
        data.append((t, cmd, vel, r))
    grid = np.asarray(COARSE_ACCEL + UNREACHED_ACCEL)
    a_c, j_c = np.meshgrid(peaks.max() * grid, COARSE_JERK, indexing="ij")
    coarse = _errors(entry, data, a_c, j_c)
    profile = coarse.sum(axis=0).min(axis=1)  # least error at each acceleration
    n = len(COARSE_ACCEL)
    ia = int(np.argmin(profile[:n]))
    ij = int(np.argmin(coarse.sum(axis=0)[ia]))
    pinned_by = float(profile[n:].min() / profile[:n].min()) if profile[:n].min() > 0 else np.inf
    reached = bool(ia < n - 1 and pinned_by >= PINNED_RATIO)
    a0, j0 = a_c[ia, ij], j_c[ia, ij]
    fine_j = np.asarray(FINE_JERK) * j0 if np.isfinite(j0) else np.array([np.inf])
    a_f, j_f = np.meshgrid(a0 * np.asarray(FINE_ACCEL), fine_j, indexing="ij")
    fine = _errors(entry, data, a_f, j_f)
    accel, jerk = _best(fine.sum(axis=0), a_f, j_f)
    no_jerk = float(coarse.sum(axis=0)[:, -1].min())
    reduction = 1.0 - float(fine.sum(axis=0).min()) / no_jerk if no_jerk > 0 else 0.0
    shown = bool(np.isfinite(jerk) and reduction > JERK_SHOWN_GAIN and j0 < COARSE_JERK[-2])
    counts = np.stack([np.bincount(d, minlength=len(runs)) for d in _draws(len(runs), rng)])
    boot = np.tensordot(counts, fine, axes=1)  # (draws, na, nj): the error of each draw
    draws = _best(boot, a_f, j_f)
    return {
        "accel": float(accel) if reached else None,
        "accel_ci95": _interval(draws[:, 0]) if reached else None,
        "jerk": float(jerk) if shown and reached else None,
        "jerk_ci95": _interval(draws[:, 1]) if shown and reached else None,
        "jerk_error_reduction": reduction,
        "unreached_error_ratio": pinned_by if np.isfinite(pinned_by) else None,  # JSON
        "per_run": _best(fine, a_f, j_f).tolist(),
    }


def _draws(n: int, rng: np.random.Generator) -> np.ndarray:
    """Run indices of the bootstrap draws (with replacement), one row a draw."""
    return rng.integers(0, n, size=(BOOTSTRAP_SAMPLES, n))


def _interval(values: np.ndarray) -> list[float]:
    """The 2.5 and 97.5 percentiles of ``values``."""
    return [float(np.percentile(values, 2.5)), float(np.percentile(values, 97.5))]


def _best(err: np.ndarray, a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Acceleration and jerk of the least error on the grid, each refined by a parabola
    in ``log``; ``err`` (..., na, nj) gives (..., 2)."""
    lead = err.shape[:-2]
    flat = err.reshape(-1, *a.shape)
    ia, ij = np.unravel_index(np.argmin(flat.reshape(len(flat), -1), axis=1), a.shape)
    rows = np.arange(len(flat))
    accel = np.exp(_parabola(np.log(a[:, 0]), flat[rows, :, ij], ia))
    jerk = j[0, ij].astype(float)
    finite = np.isfinite(jerk)
    if finite.any():
        log_j = np.log(np.where(np.isfinite(j[0]), j[0], 1.0))
        jerk = np.where(finite, np.exp(_parabola(log_j, flat[rows, ia, :], ij)), jerk)
    return np.stack([accel, jerk], axis=-1).reshape(*lead, 2)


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


def _parabola(x: np.ndarray, y: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Minimum of the parabola through the three points of each row of ``y`` (over ``x``)
    around index ``i`` of that row; ``x[i]`` at an edge or where it opens downward."""
    n = len(x)
    mid = np.clip(i, 1, n - 2) if n >= 3 else i
    if n < 3:
        return x[i]
    rows = np.arange(len(y))
    x0, x1, x2 = x[mid - 1], x[mid], x[mid + 1]
    y0, y1, y2 = y[rows, mid - 1], y[rows, mid], y[rows, mid + 1]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / den
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.clip(-b / (2 * a), x0, x2)
    inner = (i == mid) & (a > 0)
    return np.where(inner, vertex, x[i])


def _summary(rows: list[dict], fit: dict | None, fit_idx: list[int]) -> dict:
    seen = max(row["peak_accel_mps2"] for row in rows)
    accel = None if fit is None else fit["accel"]
    if accel is not None:
        note = f"limit from {len(fit_idx)} limited run(s)"
    elif fit is not None:
        note = (
            f"limit >= {seen:.3g} m/s^2 not reached: {len(fit_idx)} run(s) limited, but a "
            "limit they do not reach explains them as well"
        )
    else:
        note = f"limit >= {seen:.3g} m/s^2 not reached"
    return {
        "accel_limit_mps2": accel,
        "accel_limit_ci95": None if fit is None else fit["accel_ci95"],
        "accel_limit_lower_bound_mps2": seen if accel is None else None,
        "jerk_limit_mps3": None if fit is None else fit["jerk"],
        "jerk_limit_ci95": None if fit is None else fit["jerk_ci95"],
        "limits_evidence": {
            "runs": rows,
            "limited_runs": [row["run"] for row in rows if row["limited"]],
            "fitted_runs": [rows[i]["run"] for i in fit_idx],
            "max_accel_seen_mps2": seen,
            "jerk_error_reduction": None if fit is None else fit["jerk_error_reduction"],
            "unreached_error_ratio": None if fit is None else fit["unreached_error_ratio"],
            "limited_fraction": LIMITED_FRACTION,
            "note": note,
        },
    }
