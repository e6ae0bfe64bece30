"""Cut a flight's commanded velocity into the dataset's runs: steps and sines, per axis.

Rules (SI units, the thresholds are module constants):

* a sample is **active** on an axis when ``|cmd| > QUIET_MPS``; an axis is **engaged** while
  it has an active sample within ``GAP_S / 2``; engaged stretches where another axis is
  active too (more than 20 % of the time) are not single-axis experiments and are skipped;
* a **step** is a plateau: the command constant (within 1 % or 1 mm/s) and active for at
  least ``MIN_STEP_S``, reached from rest; its run starts up to ``PRE_STEP_S`` of rest before
  the jump and ends with the plateau; its height is the plateau's level;
* a **sine** is a series of whole cycles between upward zero crossings (interpolated) whose
  periods agree within ``PERIOD_TOL`` and peaks within ``AMP_TOL``, at least ``MIN_PERIODS``
  of them; its frequency is refined by least squares on ``[sin, cos, 1]`` and its amplitude
  is that fit's. A chirp (a sweep) is thus cut into short runs of nearly constant frequency;
  a stretch the sine fit explains to worse than ``FIT_TOL`` is skipped.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import minimize_scalar

from ..dataset import Run
from .series import FlightSeries

QUIET_MPS = 0.05
GAP_S = 1.0
MIN_STEP_S = 1.0
PRE_STEP_S = 1.0
PERIOD_TOL = 0.05
AMP_TOL = 0.10
MIN_PERIODS = 2
FIT_TOL = 0.10
AXES = "xyz"


def segment(series: FlightSeries, first: int = 0) -> tuple[list[Run], list[str]]:
    """Runs found in ``series`` (numbered from ``first``) and notes on what was skipped."""
    t, cmd = series.t, series.cmd
    active = np.abs(cmd) > QUIET_MPS
    found: list[tuple[float, Run]] = []
    notes: list[str] = []
    for axis in range(3):
        engaged = _near_any(t, active[:, axis], GAP_S / 2)
        others = np.delete(active, axis, axis=1).any(axis=1)
        for i0, i1 in _intervals(engaged):
            if others[i0:i1].mean() > 0.2:
                notes.append(
                    f"t={t[i0]:.1f}-{t[i1 - 1]:.1f} s: {AXES[axis]} moves with another axis; "
                    "not a single-axis experiment, skipped"
                )
                continue
            runs, why = _split(series, axis, i0, i1)
            found += runs
            notes += why
    found.sort(key=lambda item: item[0])
    return [replace(r, run=f"{r.run}-{first + i:03d}") for i, (_, r) in enumerate(found)], notes


def _near_any(t: np.ndarray, mask: np.ndarray, half: float) -> np.ndarray:
    """True where some ``mask`` sample lies within ``half`` seconds."""
    cs = np.concatenate([[0], np.cumsum(mask)])
    lo = np.searchsorted(t, t - half, side="left")
    hi = np.searchsorted(t, t + half, side="right")
    return (cs[hi] - cs[lo]) > 0


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _split(
    s: FlightSeries, axis: int, i0: int, i1: int
) -> tuple[list[tuple[float, Run]], list[str]]:
    t, u = s.t, s.cmd[:, axis]
    rest = np.all(np.abs(s.cmd) <= QUIET_MPS, axis=1)
    used = np.zeros(len(t), dtype=bool)
    runs: list[tuple[float, Run]] = []
    notes: list[str] = []
    for p0, p1 in _plateaus(t, u, i0, i1):
        k = p0
        while k > i0 and rest[k - 1] and t[p0] - t[k - 1] <= PRE_STEP_S + 1e-9:
            k -= 1
        used[k:p1] = True
        if k == p0:
            notes.append(f"t={t[p0]:.1f} s: {AXES[axis]} step not from rest, skipped")
            continue
        h = float(np.median(u[p0:p1]))
        rid = f"{AXES[axis]}-step-{h:.3g}"
        runs.append((t[k], _run(s, axis, k, p1, "step", abs(h), float("nan"), rid)))
    for j0, j1 in _intervals(~used[i0:i1]):
        found, why = _sines(s, axis, i0 + j0, i0 + j1)
        runs += found
        notes += why
    return runs, notes


def _plateaus(t: np.ndarray, u: np.ndarray, i0: int, i1: int) -> list[tuple[int, int]]:
    out = []
    k = i0
    while k < i1:
        if abs(u[k]) <= QUIET_MPS:
            k += 1
            continue
        tol = max(1e-3, 0.01 * abs(u[k]))
        m = k + 1
        while m < i1 and abs(u[m] - u[k]) <= tol:
            m += 1
        if t[m - 1] - t[k] >= MIN_STEP_S:
            out.append((k, m))
        k = m
    return out


def _sines(
    s: FlightSeries, axis: int, i0: int, i1: int
) -> tuple[list[tuple[float, Run]], list[str]]:
    t, u = s.t[i0:i1], s.cmd[i0:i1, axis]
    k = np.flatnonzero((u[:-1] <= 0) & (u[1:] > 0)) + 1  # upward crossings
    if len(k) < MIN_PERIODS + 1:
        return [], []
    tc = t[k - 1] + (0 - u[k - 1]) * (t[k] - t[k - 1]) / (u[k] - u[k - 1])
    periods = np.diff(tc)
    peaks = np.array([np.abs(u[a:b]).max() for a, b in zip(k[:-1], k[1:], strict=True)])
    groups, start = [], 0
    for j in range(1, len(periods) + 1):
        new = j == len(periods) or (
            abs(periods[j] / periods[start] - 1) > PERIOD_TOL
            or abs(peaks[j] / peaks[start] - 1) > AMP_TOL
        )
        if new:
            groups.append((start, j))
            start = j
    runs: list[tuple[float, Run]] = []
    notes: list[str] = []
    for g0, g1 in groups:
        if g1 - g0 < MIN_PERIODS:
            continue
        a, b = i0 + k[g0] - 1, i0 + k[g1]  # the sample at the first crossing .. the last
        fit = _fit_sine(s.t[a:b], s.cmd[a:b, axis], 2 * np.pi / np.median(periods[g0:g1]))
        if fit is None:
            notes.append(f"t={s.t[a]:.1f} s: {AXES[axis]} oscillation is not a sine, skipped")
            continue
        omega, amp = fit
        rid = f"{AXES[axis]}-sine-w{omega:.3g}-a{amp:.3g}"
        runs.append((s.t[a], _run(s, axis, a, b, "sine", amp, omega, rid)))
    return runs, notes


def _fit_sine(t: np.ndarray, u: np.ndarray, omega0: float) -> tuple[float, float] | None:
    def residual(w: float) -> float:
        basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, u, rcond=None)
        return float(np.sum((u - basis @ coef) ** 2))

    best = minimize_scalar(residual, bounds=(0.95 * omega0, 1.05 * omega0), method="bounded")
    w = float(best.x)
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (sa, ca, _), *_ = np.linalg.lstsq(basis, u, rcond=None)
    amp = float(np.hypot(sa, ca))
    rms = np.sqrt(best.fun / len(t))
    if amp <= QUIET_MPS or rms > FIT_TOL * amp:
        return None
    return w, amp


def _run(
    s: FlightSeries, axis: int, a: int, b: int, kind: str, amp: float, omega: float, rid: str
) -> Run:
    t = s.t[a:b]
    return Run(
        rid,
        kind,
        AXES[axis],
        amp,
        omega,
        t - t[0],
        s.cmd[a:b, axis].copy(),
        s.vel[a:b, axis].copy(),
    )
