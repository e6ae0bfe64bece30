"""What a campaign says: success, settle / bound, worst cases, failures, and the envelope.

A case *succeeds* when its flight landed (held +-8 cm for 5 s within the flight's time). A
*failed* case is one whose flight could not be flown to the end (the vehicle raised, a
simulator died): it counts neither as a success nor as a miss, and is listed with its reason.

The **envelope** is the success rate over bins of (dead time, acceleration limit): where the
design holds. Bins: :data:`DELAY_BINS_S` by :data:`ACCEL_BINS_MPS2`.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pandas as pd

DELAY_BINS_S = np.linspace(0.0, 0.3, 7)
ACCEL_BINS_MPS2 = np.linspace(1.0, 5.0, 5)
#: Worst cases listed per controller.
WORST = 5
#: Case columns shown with a worst case.
CASE_COLUMNS = (
    "delay_s",
    "accel_limit_mps2",
    "wind_speed_mps",
    "gust_intensity",
    "payload_kg",
)


def _pct(s: pd.Series, q: float) -> float | None:
    return float(np.percentile(s, q)) if len(s) else None


def summarize(results: pd.DataFrame) -> dict:
    """The campaign summary (module docstring) of ``results``: result rows joined with their
    cases' columns (``results.parquet``)."""
    out: dict = {"cases": int(results["case"].nunique()), "controllers": {}}
    for kind, g in results.groupby("controller", sort=False):
        ok = g[g["status"] == "ok"]
        failed = g[g["status"] == "failed"]
        landed = ok[ok["landed"].astype(bool)]
        settle = landed["settle_time_s"].astype(float)
        ratio = landed["settle_to_bound_ratio"].astype(float)
        reasons = Counter(failed["reason"].astype(str))
        out["controllers"][kind] = {
            "flown": int(len(ok)),
            "failed": int(len(failed)),
            "failure_reasons": dict(reasons.most_common()),
            "success_rate": float(len(landed) / len(ok)) if len(ok) else None,
            "settle_time_s": {f"p{q}": _pct(settle, q) for q in (50, 90, 99)},
            "settle_to_bound_p50": _pct(ratio, 50),
            "settle_to_bound": {f"p{q}": _pct(ratio, q) for q in (10, 50, 90, 100)},
            "worst_cases": _worst(ok),
            "envelope": envelope(ok),
        }
    return out


def _worst(ok: pd.DataFrame) -> list[dict]:
    """The cases that did not land, then the highest settle / bound, with their conditions."""
    score = ok["settle_to_bound_ratio"].astype(float).fillna(np.inf)
    rows = ok.assign(_score=score).sort_values("_score", ascending=False).head(WORST)
    out = []
    for _, r in rows.iterrows():
        ratio = r["settle_to_bound_ratio"]
        out.append(
            {
                "case": int(r["case"]),
                "landed": bool(r["landed"]),
                "settle_to_bound_ratio": None if pd.isna(ratio) else float(ratio),
                **{c: float(r[c]) for c in CASE_COLUMNS if c in r},
            }
        )
    return out


def envelope(ok: pd.DataFrame) -> dict:
    """Success rate per (dead time, acceleration limit) bin: edges, counts and rates
    (None where a bin holds no case)."""
    if not {"delay_s", "accel_limit_mps2"} <= set(ok.columns):
        return {}
    d = ok["delay_s"].to_numpy(float)
    a = ok["accel_limit_mps2"].to_numpy(float)
    hit = ok["landed"].to_numpy(bool)
    counts, _, _ = np.histogram2d(d, a, [DELAY_BINS_S, ACCEL_BINS_MPS2])
    wins, _, _ = np.histogram2d(d[hit], a[hit], [DELAY_BINS_S, ACCEL_BINS_MPS2])
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(counts > 0, wins / counts, np.nan)
    return {
        "delay_edges_s": DELAY_BINS_S.tolist(),
        "accel_edges_mps2": ACCEL_BINS_MPS2.tolist(),
        "cases": counts.astype(int).tolist(),
        "success_rate": [[None if np.isnan(v) else float(v) for v in row] for row in rate],
    }
