"""The paper's identification framework, per axis, as one estimator.

>>> ident = ModelIdentifier().fit(df)     # doctest: +SKIP
>>> ident.model_["axes"]["x"]["gain"]     # doctest: +SKIP

Steps (Section 4.1): LTI check -> frequency response -> structure from asymptote slopes ->
K from the lowest frequency, tau range from the -3 dB cut-offs, tau by least squares ->
one model for x and y if the data say so.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import DataError
from .frequency_response import DEFAULT_SETTLE_S, frequency_response
from .lti import LTIThresholds, lti_check
from .parameters import (
    fit_time_constants,
    gain_from_lowest_frequency,
    model_magnitude_db,
    tau_range,
)
from .structure import decide_structure, mean_magnitude

#: x and y share one model when their separate fits differ by less than these.
XY_SHARED_GAIN_REL = 0.05
XY_SHARED_TAU_REL = 0.10
XY_SHARED_MEAN_DB = 1.0
MIN_FREQUENCIES = 6
GAIN_METHODS = ("lowest_frequency", "joint")


class ModelIdentifier:
    """Identify a per-axis transfer-function model from a dataset table.

    Parameters
    ----------
    settle_s : float
        Seconds skipped at the start of every sine run before analysis (s).
    lti_thresholds : LTIThresholds, optional
        Pass limits of the LTI check.
    share_xy : bool or None
        Force (True/False) or let the data decide (None) whether x and y share a model.
    gain_method : {"lowest_frequency", "joint"}
        ``lowest_frequency`` is the paper's ``K = 10^(M(w_l)/20)`` with ``tau`` by least
        squares; ``joint`` fits ``K`` and ``tau`` together by least squares (no bias when
        ``w_l`` is close to the cut-off).

    Attributes
    ----------
    frequency_response_ : DataFrame
        One row per sine run (see :func:`frequency_response`).
    lti_ : dict
        LTI check per axis.
    model_ : dict
        The model file content (see README, "Model file").
    """

    def __init__(
        self,
        settle_s: float = DEFAULT_SETTLE_S,
        lti_thresholds: LTIThresholds | None = None,
        share_xy: bool | None = None,
        gain_method: str = "lowest_frequency",
    ) -> None:
        if gain_method not in GAIN_METHODS:
            raise ValueError(f"gain_method must be one of {GAIN_METHODS}, got {gain_method!r}")
        self.gain_method = gain_method
        self.settle_s = settle_s
        self.lti_thresholds = lti_thresholds
        self.share_xy = share_xy

    def fit(self, df: pd.DataFrame, source: str = "<data>") -> ModelIdentifier:
        fr = frequency_response(df, self.settle_s)
        if fr.empty:
            raise DataError(f"{source}: no sine runs to identify from")
        self.frequency_response_ = fr
        self.lti_ = lti_check(fr, self.lti_thresholds)
        axes: dict[str, dict] = {}
        for axis in ("x", "y", "z"):
            g = fr[fr["axis"] == axis]
            if g.empty:
                continue
            if g["omega"].nunique() < MIN_FREQUENCIES:
                raise DataError(
                    f"{source}: axis {axis} has sine runs at {g['omega'].nunique()} "
                    f"frequencies; at least {MIN_FREQUENCIES} are needed"
                )
            axes[axis] = fit_axis(g, self.gain_method)
            axes[axis]["lti"] = self.lti_[axis]
        shared = self._decide_xy(fr, axes)
        if shared:
            pooled = fit_axis(fr[fr["axis"].isin(["x", "y"])], self.gain_method)
            for axis in ("x", "y"):
                own = {k: axes[axis][k] for k in ("gain", "time_constant_s", "time_constants_s")}
                keep = {k: axes[axis][k] for k in ("lti", "slopes_db_per_decade")}
                axes[axis] = {**pooled, **keep, "separate_fit": own}
        self.model_ = {
            "schema": "cotsuav.model/1",
            "axes": axes,
            "xy_shared": shared,
            "xy_comparison": self.xy_comparison_,
            "source": source,
            "settle_s": self.settle_s,
            "gain_method": self.gain_method,
        }
        return self

    def _decide_xy(self, fr: pd.DataFrame, axes: dict[str, dict]) -> bool:
        self.xy_comparison_: dict | None = None
        if not ("x" in axes and "y" in axes):
            return False
        x, y = axes["x"], axes["y"]
        mx = mean_magnitude(fr[fr["axis"] == "x"]).set_index("omega")["gain_db"]
        my = mean_magnitude(fr[fr["axis"] == "y"]).set_index("omega")["gain_db"]
        common = mx.index.intersection(my.index)
        mean_db = float((mx[common] - my[common]).abs().mean()) if len(common) else np.inf
        dk = abs(x["gain"] - y["gain"]) / (0.5 * (x["gain"] + y["gain"]))
        dt = abs(x["time_constant_s"] - y["time_constant_s"]) / (
            0.5 * (x["time_constant_s"] + y["time_constant_s"])
        )
        same = bool(
            dk < XY_SHARED_GAIN_REL
            and dt < XY_SHARED_TAU_REL
            and mean_db < XY_SHARED_MEAN_DB
            and x["relative_order"] == y["relative_order"]
        )
        self.xy_comparison_ = {
            "gain_rel_diff": float(dk),
            "tau_rel_diff": float(dt),
            "mean_abs_magnitude_diff_db": mean_db,
            "data_say_shared": same,
            "thresholds": {
                "gain_rel": XY_SHARED_GAIN_REL,
                "tau_rel": XY_SHARED_TAU_REL,
                "mean_db": XY_SHARED_MEAN_DB,
            },
        }
        return same if self.share_xy is None else bool(self.share_xy)


def fit_axis(fr_axis: pd.DataFrame, gain_method: str = "lowest_frequency") -> dict:
    """Structure, gain and time constant(s) of one axis (or of pooled axes)."""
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
