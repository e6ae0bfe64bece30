"""Whether x and y share one model, decided where both axes are well measured.

Only the frequencies where both axes have runs that pass the LTI gate count; there the mean
responses (over amplitudes) are compared, in magnitude (dB) and phase (deg), and the separate
fits in gain, time constant and delay. A symmetric vehicle agrees on all five within the
thresholds below; one run distorted by the autopilot's limiter no longer makes it look
asymmetric, since it is gated out.
"""

from __future__ import annotations

import pandas as pd

#: x and y share one model when they differ by less than these.
GAIN_REL = 0.05
TAU_REL = 0.10
DELAY_S = 0.03
MEAN_DB = 1.0
MEAN_DEG = 8.0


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
    same = bool(
        dk < GAIN_REL
        and dt < TAU_REL
        and dd < DELAY_S
        and mean_db < MEAN_DB
        and mean_deg < MEAN_DEG
        and x["structure"] == y["structure"]
    )
    return {
        "frequencies_compared": [float(w) for w in common],
        "gain_rel_diff": float(dk),
        "tau_rel_diff": float(dt),
        "delay_diff_s": float(dd),
        "mean_abs_magnitude_diff_db": mean_db,
        "mean_abs_phase_diff_deg": mean_deg,
        "data_say_shared": same,
        "thresholds": {
            "gain_rel": GAIN_REL,
            "tau_rel": TAU_REL,
            "delay_s": DELAY_S,
            "mean_db": MEAN_DB,
            "mean_deg": MEAN_DEG,
        },
    }


def _mean(g: pd.DataFrame) -> pd.DataFrame:
    if g.empty:
        return pd.DataFrame(columns=["gain_db", "phase_deg"])
    return g.groupby("omega")[["gain_db", "phase_deg"]].mean()


__all__ = ["compare_xy"]
