"""Sine runs in a stretch of commanded velocity (rules in :mod:`.segmentation`)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from ..dataset import Run
from .series import AXES, QUIET_MPS, FlightSeries, make_run

PERIOD_TOL = 0.05
AMP_TOL = 0.10
MIN_PERIODS = 2
FIT_TOL = 0.10
#: Least command rows a period of a sine (at 5 Hz: 4.5 rad/s and below; at 10 Hz, 8 rad/s).
MIN_ROWS_PER_PERIOD = 6
#: A sine run reaches whole periods of a frequency this much below its fitted one (the import
#: may round frequencies within 1 % to a shared value).
OMEGA_MARGIN = 0.01


def find_sines(
    s: FlightSeries, axis: int, i0: int, i1: int
) -> tuple[list[tuple[float, Run]], list[str]]:
    """Sine runs in samples ``[i0, i1)`` of ``s`` on ``axis``, with notes on what was not."""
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
        # the samples on either side of the first crossing .. of the last: whole periods
        a, b = i0 + k[g0] - 1, min(i0 + k[g1] + 1, i1)
        omega0 = 2 * np.pi / np.median(periods[g0:g1])
        per_period = _rows_per_period(s.t[a:b], s.cmd[a:b, axis], omega0)
        if per_period < MIN_ROWS_PER_PERIOD:
            notes.append(
                f"t={s.t[a]:.1f} s: {AXES[axis]} oscillation of {omega0:.3g} rad/s has "
                f"{per_period:.1f} command rows a period (at least {MIN_ROWS_PER_PERIOD}: "
                "logged too coarsely to be the sine flown), skipped"
            )
            continue
        fit = _fit_sine(s.t[a:b], s.cmd[a:b, axis], omega0)
        if fit is None:
            notes.append(f"t={s.t[a]:.1f} s: {AXES[axis]} oscillation is not a sine, skipped")
            continue
        omega, amp = fit
        # whole periods of the fitted frequency (a held, coarsely logged command moves the
        # crossings by up to a row): extend to them while the stretch lasts
        whole = s.t[a] + (g1 - g0) * 2 * np.pi / (omega * (1 - OMEGA_MARGIN))
        b = max(b, min(int(np.searchsorted(s.t, whole - 1e-9)) + 1, i1))
        rid = f"{AXES[axis]}-sine-w{omega:.3g}-a{amp:.3g}"
        runs.append((s.t[a], make_run(s, axis, a, b, "sine", amp, omega, rid)))
    return runs, notes


def _fit_sine(t: np.ndarray, u: np.ndarray, omega0: float) -> tuple[float, float] | None:
    """Frequency (rad/s) and amplitude (m/s) of the sine through a held command, or None.

    Fitted on the command's own rows (the samples where the held value changes), not on
    every held sample: a command logged at 10 Hz (PX4's position controller setpoint) holds an
    8 rad/s sine as a staircase whose steps alone leave ``omega T / sqrt(24)`` = 16 % of its
    amplitude as residual, above :data:`FIT_TOL`; the rows themselves lie on the sine."""
    rows = _rows(u)
    t, u = t[rows], u[rows]
    t = t - t[0]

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


def _rows(u: np.ndarray) -> np.ndarray:
    """Indices of a held command's rows: its first sample and each change."""
    return np.concatenate([[0], np.flatnonzero(np.diff(u) != 0) + 1])


def _rows_per_period(t: np.ndarray, u: np.ndarray, omega: float) -> float:
    """Command rows a period of ``omega`` (rad/s) in a held command. Below
    :data:`MIN_ROWS_PER_PERIOD` it is no sine: held, its staircase's fundamental is
    ``sinc(omega T / 2)`` of the sine (below 0.955), and not what the vehicle was flown."""
    span = float(t[-1] - t[0])
    return len(_rows(u)) * 2 * np.pi / (omega * span) if span > 0 else 0.0
