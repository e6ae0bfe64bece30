"""Frequency response of each sine run: gain, phase, output peak frequency, distortion.

Only the settled part of a run is analysed: the last whole number of periods after
``settle_s`` seconds (or after half the run, if the run is shorter than ``2 settle_s``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.signal import lombscargle

from ..dataset import Run, iter_runs

#: Default settling time (s) skipped at the start of every sine run.
DEFAULT_SETTLE_S = 5.0


@dataclass(frozen=True)
class SineResponse:
    """Analysis of one settled sine run (SI units; phase in degrees)."""

    run: str
    axis: str
    amplitude: float
    omega: float
    gain: float
    phase_deg: float
    peak_omega: float
    distortion: float
    coherence: float
    periods: int


def settled_window(run: Run, settle_s: float = DEFAULT_SETTLE_S) -> slice:
    """Index range of the last whole periods after the settling time."""
    t = run.t - run.t[0]
    start = min(settle_s, 0.5 * t[-1])
    period = 2 * np.pi / run.omega
    periods = max(1, int(np.floor((t[-1] - start) / period)))
    t0 = t[-1] - periods * period
    i0 = int(np.searchsorted(t, t0 - 1e-9))
    return slice(i0, len(t))


def _phasor(t: np.ndarray, x: np.ndarray, omega: float) -> complex:
    """Complex amplitude of ``x`` at ``omega`` by least squares on ``[sin, cos, 1]``."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    # x ~ a sin(wt) + b cos(wt) = Im{(a + j b) e^{j w t}}
    return complex(a, b)


#: The output's peak is searched over this band around the input frequency (ratios), first on
#: a coarse log grid, then on a fine one around the coarse peak, then refined by a parabola.
PEAK_SEARCH_BAND = (0.25, 4.0)
PEAK_COARSE_POINTS = 41
PEAK_FINE_POINTS = 21
#: Samples kept per period of the highest frequency searched (the rest are not needed).
PEAK_SAMPLES_PER_PERIOD = 16


def peak_frequency(t: np.ndarray, x: np.ndarray, omega: float | None = None) -> float:
    """Frequency (rad/s) of the largest spectral peak of ``x``.

    The spectrum is the Lomb-Scargle periodogram (``scipy.signal.lombscargle``) of ``x`` with
    its mean removed: unlike an FFT it needs no even sampling (telemetry is not) and no window,
    so a record of one or two periods still peaks where it should. With ``omega`` the search
    covers :data:`PEAK_SEARCH_BAND` around it; else 1/duration to Nyquist.
    """
    t = np.asarray(t, dtype=float) - t[0]
    x = np.asarray(x, dtype=float)
    dt = float(np.median(np.diff(t)))
    if omega is None:
        lo, hi = 2 * np.pi / max(t[-1], dt), np.pi / dt
    else:
        lo, hi = omega * PEAK_SEARCH_BAND[0], omega * PEAK_SEARCH_BAND[1]
    stride = max(1, int(2 * np.pi / hi / dt / PEAK_SAMPLES_PER_PERIOD))
    t, x = t[::stride], x[::stride]
    x = x - x.mean()
    coarse = np.geomspace(lo, hi, PEAK_COARSE_POINTS)
    k = int(np.argmax(lombscargle(t, x, coarse)))
    step = np.log(coarse[1] / coarse[0])
    w = np.exp(np.log(coarse[k]) + np.linspace(-step, step, PEAK_FINE_POINTS))
    p = lombscargle(t, x, w)
    k = int(np.argmax(p))
    if 0 < k < len(w) - 1:
        a, b, c = p[k - 1 : k + 2]
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        return float(w[k] * np.exp(shift * np.log(w[1] / w[0])))
    return float(w[k])


def sine_response(run: Run, settle_s: float = DEFAULT_SETTLE_S) -> SineResponse:
    """Gain, phase, output peak frequency and harmonic distortion of one sine run."""
    w = settled_window(run, settle_s)
    t, u, y = run.t[w], run.cmd[w], run.vel[w]
    cu, cy = _phasor(t, u, run.omega), _phasor(t, y, run.omega)
    h = cy / cu
    fundamental = abs(cy)
    harmonics = np.hypot(*(abs(_phasor(t, y, k * run.omega)) for k in (2, 3)))
    # Share of the output's variance the fundamental explains: 1 for a clean sine, lower
    # with noise, drift or distortion (a per-run stand-in for the coherence).
    var = float(np.var(y))
    coherence = min(1.0, 0.5 * fundamental**2 / var) if var > 0 else 0.0
    periods = int(round((t[-1] - t[0]) * run.omega / (2 * np.pi)))
    return SineResponse(
        run=run.run,
        axis=run.axis,
        amplitude=run.amplitude,
        omega=run.omega,
        gain=abs(h),
        phase_deg=float(np.degrees(np.angle(h))),
        peak_omega=peak_frequency(t, y, run.omega),
        distortion=float(harmonics / fundamental) if fundamental > 0 else float("inf"),
        coherence=coherence,
        periods=periods,
    )


def frequency_response(
    df: pd.DataFrame, settle_s: float = DEFAULT_SETTLE_S, runs: list[Run] | None = None
) -> pd.DataFrame:
    """One row per sine run: ``axis, amplitude, omega, gain, gain_db, phase_deg, peak_omega,
    distortion, coherence, periods``; phase unwrapped along frequency per axis and amplitude.

    ``coherence`` is the share of the output variance (in the settled window) explained by the
    sine at the input frequency, 0-1. ``runs``: ``df`` already split (:func:`iter_runs`)."""
    runs = list(iter_runs(df)) if runs is None else runs
    rows = [sine_response(r, settle_s).__dict__ for r in runs if r.kind == "sine"]
    fr = pd.DataFrame(rows)
    if fr.empty:
        return fr
    fr["gain_db"] = 20 * np.log10(fr["gain"])
    fr = fr.sort_values(["axis", "amplitude", "omega"]).reset_index(drop=True)
    for _, idx in fr.groupby(["axis", "amplitude"]).groups.items():
        ph = np.radians(fr.loc[idx, "phase_deg"].to_numpy())
        fr.loc[idx, "phase_deg"] = np.degrees(np.unwrap(ph))
    return fr
