"""The paper's identification steps for one axis (Section 4.1), exactly as written.

Structure from the asymptote slopes, ``K`` from the magnitude at the lowest frequency, a range of
``tau`` from the -3 dB cut-offs and ``tau`` by least squares on the magnitude (dB), ``K`` held.
No delay is fitted; the phase the poles leave unexplained is reported as
``phase_delay_estimate_s``. Kept for ``--method paper`` and to show beside the default.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .parameters import (
    fit_time_constants,
    gain_from_lowest_frequency,
    model_magnitude_db,
    tau_range,
)
from .structure import decide_structure


def fit_axis_paper(fr_axis: pd.DataFrame, gain_method: str = "lowest_frequency") -> dict:
    """Structure, gain and time constant(s) of one axis (or of pooled axes), the paper's way.

    ``gain_method="joint"`` fits ``K`` with ``tau`` by least squares on the magnitude.
    """
    st = decide_structure(fr_axis)
    gain, w_l = gain_from_lowest_frequency(fr_axis)
    t_range = tau_range(fr_axis)
    n_poles = min(st.relative_order, 2)
    gain, taus = fit_time_constants(
        fr_axis, gain, t_range, n_poles, fit_gain=gain_method == "joint"
    )
    w = fr_axis["omega"].to_numpy()
    resid = model_magnitude_db(w, gain, taus) - fr_axis["gain_db"].to_numpy()
    den = np.array([1.0])
    for tau in taus:
        den = np.polymul(den, [tau, 1.0])
    return {
        "structure": {1: "first_order", 2: "second_order"}[n_poles],
        "relative_order": st.relative_order,
        "gain": float(gain),
        "time_constant_s": float(taus[0]),
        "time_constants_s": [float(x) for x in taus],
        "delay_s": 0.0,
        "num": [float(gain)],
        "den": [float(x) for x in den],
        "tau_range_s": [t_range[0], t_range[1]],
        "tau_in_range": bool(t_range[0] <= taus[0] <= t_range[1]),
        "lowest_omega_rad_s": w_l,
        "slopes_db_per_decade": {
            "low": st.slope_low_db_per_decade,
            "high": st.slope_high_db_per_decade,
        },
        "flat_low_frequency": st.flat_low,
        "phase_delay_estimate_s": phase_delay(fr_axis, taus),
        "fit_rms_error_db": float(np.sqrt(np.mean(resid**2))),
        "n_sine_runs": int(len(fr_axis)),
    }


def phase_delay(fr_axis: pd.DataFrame, taus: np.ndarray) -> float:
    """Transport delay (s) that best explains the phase the poles do not: ``-w d``."""
    w = fr_axis["omega"].to_numpy()
    model_phase = -sum(np.arctan(w * t) for t in taus)
    extra = np.radians(fr_axis["phase_deg"].to_numpy()) - model_phase
    extra = (extra + np.pi) % (2 * np.pi) - np.pi  # wrap to (-pi, pi]
    d = -float(np.sum(w * extra) / np.sum(w * w))
    return max(d, 0.0)
