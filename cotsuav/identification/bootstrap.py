"""95 % intervals by bootstrap over runs: resample the sine runs with replacement, refit.

Each draw refits the chosen structure from the point estimate (one start), so a draw costs one
small least-squares problem. Percentile intervals (2.5 %, 97.5 %) are reported for every
parameter and for the model's magnitude (dB) and phase (deg) on a frequency grid (the band the
Bode figure shades).
"""

from __future__ import annotations

import numpy as np

from .entry import named
from .fit import Fit, fit_structure, log_response

DEFAULT_DRAWS = 100
BAND_POINTS = 40


def bootstrap(
    fit: Fit,
    omega: np.ndarray,
    log_h: np.ndarray,
    weight: np.ndarray,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
) -> dict:
    """Intervals of ``fit``'s parameters by resampling the runs ``(omega, log_h, weight)``.

    Returns
    -------
    dict
        ``ci95``: ``{name: [lo, hi]}`` for ``gain``, ``time_constant_s``, ``delay_s`` (and
        ``natural_frequency_rad_s``, ``damping`` for the second order, ``fast_time_constant_s``,
        ``dipole_pole_s``, ``dipole_zero_s`` for the dipole); ``band``: the 95 % band
        of the model response, ``omega`` (rad/s), ``gain_db`` and ``phase_deg`` as
        ``[low, high]`` lists; ``draws``.
    """
    rng = np.random.default_rng(seed)
    n = len(omega)
    grid = np.geomspace(float(np.min(omega)), float(np.max(omega)), BAND_POINTS)
    samples: dict[str, list[float]] = {}
    curves = []
    for _ in range(draws):
        pick = rng.integers(0, n, n)
        if np.unique(omega[pick]).size < 3:  # a degenerate draw cannot fit a curve
            continue
        f = fit_structure(
            fit.structure, omega[pick], log_h[pick], weight[pick], fit.params, fit.fixed
        )
        for k, v in named(f).items():
            samples.setdefault(k, []).append(v)
        curves.append(log_response(f.structure, f.params, grid))
    ci = {
        k: [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))] for k, v in samples.items()
    }
    c = np.array(curves)
    mag, ph = 20 / np.log(10) * c.real, np.degrees(c.imag)
    band = {
        "omega": [float(w) for w in grid],
        "gain_db": [list(np.percentile(mag, 2.5, axis=0)), list(np.percentile(mag, 97.5, axis=0))],
        "phase_deg": [list(np.percentile(ph, 2.5, axis=0)), list(np.percentile(ph, 97.5, axis=0))],
    }
    band = {
        k: [float(x) for x in v] if k == "omega" else [[float(x) for x in row] for row in v]
        for k, v in band.items()
    }
    return {"ci95": ci, "band": band, "draws": len(curves)}
