"""Whether x and y share one model, decided where both axes are well measured.

Only the frequencies where both axes have runs that pass the LTI gate count; there the mean
responses (over amplitudes) are compared, in magnitude (dB) and phase (deg). The separate
fits are compared by what they predict, not by their parameters: their gains, and their unit
step responses (linear part and dead time) over five of the slowest time constant. Where a
structure's parameters trade against each other (two real poles and a dead time fit the same
data along a ridge), two fits of one vehicle can differ in delay by more than the data can
tell apart and still predict the same steps; two vehicles whose steps differ do not share.
A symmetric vehicle agrees on all four within the thresholds below; one run distorted by the
autopilot's limiter no longer makes it look asymmetric, since it is gated out.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .hammerstein import simulate_axis

#: x and y share one model when they differ by less than these.
GAIN_REL = 0.05
#: Largest difference of the two unit step responses at any time, over the mean gain: for a
#: first order of tau 0.5 s about what a 10 % difference in tau (3.5 %) or 25 ms of delay
#: makes.
STEP_REL = 0.05
MEAN_DB = 1.0
MEAN_DEG = 8.0
#: The step responses are compared over this many of the slowest time constant (s) ...
STEP_HORIZON_TAUS = 5.0
#: ... on this grid (s), and over at most this long (s).
STEP_DT_S = 0.01
STEP_HORIZON_MAX_S = 60.0


def compare_xy(fr: pd.DataFrame, axes: dict[str, dict], excluded: set[str]) -> dict:
    """The comparison record of the model file (``xy_comparison``), with ``data_say_shared``."""
    good = fr[~fr["run"].astype(str).isin(excluded)]
    mx = _mean(good[good["axis"] == "x"])
    my = _mean(good[good["axis"] == "y"])
    common = mx.index.intersection(my.index)
    if len(common):
        mean_db = float((mx.loc[common, "gain_db"] - my.loc[common, "gain_db"]).abs().mean())
        mean_deg = float((mx.loc[common, "phase_deg"] - my.loc[common, "phase_deg"]).abs().mean())
    else:
        mean_db = mean_deg = float("inf")
    x, y = axes["x"], axes["y"]
    dk = abs(x["gain"] - y["gain"]) / (0.5 * (x["gain"] + y["gain"]))
    tx, ty = x["time_constant_s"], y["time_constant_s"]
    dt = abs(tx - ty) / (0.5 * (tx + ty))
    dd = abs(x.get("delay_s", 0.0) - y.get("delay_s", 0.0))
    ds = step_difference(x, y)
    same = bool(dk < GAIN_REL and ds < STEP_REL and mean_db < MEAN_DB and mean_deg < MEAN_DEG)
    return {
        "frequencies_compared": [float(w) for w in common],
        "gain_rel_diff": float(dk),
        "step_rel_diff": ds,
        "tau_rel_diff": float(dt),
        "delay_diff_s": float(dd),
        "structures": [x["structure"], y["structure"]],
        "mean_abs_magnitude_diff_db": mean_db,
        "mean_abs_phase_diff_deg": mean_deg,
        "data_say_shared": same,
        "thresholds": {
            "gain_rel": GAIN_REL,
            "step_rel": STEP_REL,
            "mean_db": MEAN_DB,
            "mean_deg": MEAN_DEG,
        },
    }


def step_difference(x: dict, y: dict) -> float:
    """Largest difference of two axis entries' unit step responses (linear part and dead
    time), over their mean gain, within ``STEP_HORIZON_TAUS`` of the slowest time constant."""
    slowest = max(_slowest_time_constant(e) for e in (x, y))
    delay = max(float(e.get("delay_s") or 0.0) for e in (x, y))
    horizon = min(STEP_HORIZON_MAX_S, STEP_HORIZON_TAUS * slowest + delay)
    t = np.arange(0.0, horizon + STEP_DT_S, STEP_DT_S)
    u = np.ones_like(t)
    sx, sy = (simulate_axis(e, t, u, limits=False) for e in (x, y))
    return float(np.abs(sx - sy).max() / (0.5 * (x["gain"] + y["gain"])))


def _slowest_time_constant(entry: dict) -> float:
    """The slowest time constant (s) of an entry's linear part: 1 / the smallest |Re p|."""
    poles = np.roots(np.trim_zeros(np.asarray(entry["den"], dtype=float), "f"))
    rates = np.abs(poles.real[np.abs(poles.real) > 0])
    return float(1.0 / rates.min()) if len(rates) else 1.0


def _mean(g: pd.DataFrame) -> pd.DataFrame:
    if g.empty:
        return pd.DataFrame(columns=["gain_db", "phase_deg"])
    return g.groupby("omega")[["gain_db", "phase_deg"]].mean()


__all__ = ["compare_xy", "step_difference"]
