"""Gain and time constants (paper, Section 4.1).

* ``K = 10^(M(w_l)/20)``, ``M(w_l)`` the magnitude (dB) at the lowest frequency ``w_l``;
* a range of ``tau = 1 / (2 pi f_c) = 1 / w_c`` from the -3 dB cut-off ``w_c`` of every curve
  of the family (one curve per amplitude), measured 3 dB below that curve's ``M(w_l)``;
* ``tau`` by least squares on the sine responses' magnitudes (dB), ``K`` held.

The least-squares search starts in the middle of the cut-off range and is bounded by that
range widened by :data:`TAU_RANGE_WIDENING` on either side: the -3 dB points of a real
stabilizer with unmodelled dynamics sit near, not on, the least-squares optimum. Whether the
estimate fell inside the range itself is reported.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

TAU_RANGE_WIDENING = 2.0


def gain_from_lowest_frequency(fr_axis: pd.DataFrame) -> tuple[float, float]:
    """``(K, w_l)``: the paper's gain from the mean magnitude at the lowest frequency."""
    w_l = float(fr_axis["omega"].min())
    m_db = float(fr_axis.loc[np.isclose(fr_axis["omega"], w_l), "gain_db"].mean())
    return 10 ** (m_db / 20.0), w_l


def cutoff_frequency(omega: np.ndarray, gain_db: np.ndarray) -> float | None:
    """First frequency (rad/s) where the curve is 3 dB below its value at the lowest frequency,
    interpolated in log frequency; None if it never gets there."""
    order = np.argsort(omega)
    w, db = omega[order], gain_db[order] - gain_db[order][0]
    below = np.flatnonzero(db <= -3.0)
    if below.size == 0 or below[0] == 0:
        return None
    k = int(below[0])
    frac = (-3.0 - db[k - 1]) / (db[k] - db[k - 1])
    return float(10 ** (np.log10(w[k - 1]) + frac * (np.log10(w[k]) - np.log10(w[k - 1]))))


def tau_range(fr_axis: pd.DataFrame) -> tuple[float, float]:
    """Range of ``tau = 1 / w_c`` over the family of curves (one per amplitude)."""
    taus = []
    for _, g in fr_axis.groupby("amplitude"):
        wc = cutoff_frequency(g["omega"].to_numpy(), g["gain_db"].to_numpy())
        if wc is not None:
            taus.append(1.0 / wc)
    if not taus:  # cut-off beyond the highest frequency: tau is below 1/w_max
        w_max = float(fr_axis["omega"].max())
        return (0.1 / w_max, 1.0 / w_max)
    return (float(min(taus)), float(max(taus)))


def model_magnitude_db(omega: np.ndarray, gain: float, taus: np.ndarray) -> np.ndarray:
    """Magnitude (dB) of ``K / prod(1 + tau_i s)`` at ``s = j omega``."""
    mag = np.full(omega.shape, float(gain))
    for tau in np.atleast_1d(taus):
        mag = mag / np.abs(1 + 1j * omega * tau)
    return 20 * np.log10(mag)


def fit_time_constants(
    fr_axis: pd.DataFrame,
    gain: float,
    t_range: tuple[float, float],
    n_poles: int = 1,
    fit_gain: bool = False,
) -> tuple[float, np.ndarray]:
    """Least-squares ``(K, taus)`` of ``K / prod(1 + tau_i s)``, taus (s) slowest first.

    With ``fit_gain=False`` (the paper) ``K`` is held at ``gain``; with ``True`` it is fitted
    too, starting from ``gain`` -- this removes the bias of reading ``K`` at a frequency that
    is not far below the cut-off (``1 / sqrt(1 + (w_l tau)^2)`` for a first-order system).
    """
    w = fr_axis["omega"].to_numpy()
    db = fr_axis["gain_db"].to_numpy()
    lo, hi = t_range[0] / TAU_RANGE_WIDENING, t_range[1] * TAU_RANGE_WIDENING
    x0 = [0.5 * (t_range[0] + t_range[1])]
    lower, upper = [lo], [hi]
    for _ in range(n_poles - 1):  # extra poles: faster than the dominant one
        x0.append(0.1 * x0[0])
        lower.append(1e-4)
        upper.append(hi)
    if fit_gain:
        x0, lower, upper = [gain, *x0], [1e-6, *lower], [np.inf, *upper]

        def resid(p: np.ndarray) -> np.ndarray:
            return model_magnitude_db(w, p[0], p[1:]) - db
    else:

        def resid(p: np.ndarray) -> np.ndarray:
            return model_magnitude_db(w, gain, p) - db

    res = least_squares(resid, x0, bounds=(lower, upper), method="trf")
    k = float(res.x[0]) if fit_gain else float(gain)
    taus = res.x[1:] if fit_gain else res.x
    return k, np.sort(taus)[::-1]
