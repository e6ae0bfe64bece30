"""The LTI check (paper, Section 4.1): is the vehicle linear and time-invariant enough?

Three numbers per axis, each against a documented threshold:

* **peak-frequency deviation** -- the output spectrum of a sine run must peak at the input
  frequency: ``|w_peak - w| / w`` averaged over the runs (the paper saw ~1e-2);
* **gain linearity** -- at one frequency the gain must not depend on the amplitude:
  the spread ``(max - min) / mean`` of the gains over the amplitudes, worst frequency;
* **harmonic distortion** -- 2nd and 3rd harmonics relative to the fundamental, worst run;
  saturation and rate limits show up here and in the gain spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class LTIThresholds:
    """Pass limits of the LTI check (dimensionless ratios)."""

    mean_peak_freq_deviation: float = 0.05
    max_run_peak_freq_deviation: float = 0.15
    gain_spread: float = 0.15
    distortion: float = 0.15


def lti_check(fr: pd.DataFrame, thresholds: LTIThresholds | None = None) -> dict[str, dict]:
    """Run the LTI check on a frequency-response table; one result dict per axis."""
    th = thresholds or LTIThresholds()
    out: dict[str, dict] = {}
    for axis, g in fr.groupby("axis"):
        dev = (g["peak_omega"] - g["omega"]).abs() / g["omega"]
        spread_by_w = g.groupby("omega")["gain"].agg(lambda s: (s.max() - s.min()) / s.mean())
        spread = float(spread_by_w.max()) if g["amplitude"].nunique() > 1 else 0.0
        worst_dist = g.loc[g["distortion"].idxmax()]
        failed_runs = sorted(
            g.loc[(dev > th.max_run_peak_freq_deviation) | (g["distortion"] > th.distortion), "run"]
        )
        checks = {
            "peak_frequency": bool(
                dev.mean() <= th.mean_peak_freq_deviation
                and dev.max() <= th.max_run_peak_freq_deviation
            ),
            "gain_linearity": bool(spread <= th.gain_spread),
            "distortion": bool(worst_dist["distortion"] <= th.distortion),
        }
        out[str(axis)] = {
            "mean_peak_freq_deviation": float(dev.mean()),
            "max_peak_freq_deviation": float(dev.max()),
            "mean_abs_peak_freq_error_rad_s": float((g["peak_omega"] - g["omega"]).abs().mean()),
            "gain_spread": spread,
            "gain_spread_worst_omega": float(spread_by_w.idxmax()) if spread > 0 else None,
            "max_distortion": float(worst_dist["distortion"]),
            "max_distortion_run": str(worst_dist["run"]),
            "failed_runs": failed_runs,
            "checks": checks,
            "passed": all(checks.values()),
            "thresholds": th.__dict__.copy(),
        }
    return out
