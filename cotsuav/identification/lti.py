"""The LTI check (paper, Section 4.1): is the vehicle linear and time-invariant enough?

Three numbers per axis, each against a documented threshold:

* **peak-frequency deviation** -- the output spectrum of a sine run must peak at the input
  frequency: ``|w_peak - w| / w`` averaged over the runs (the paper saw ~1e-2);
* **gain linearity** -- at one frequency the gain must not depend on the amplitude:
  the spread ``(max - min) / mean`` of the gains over the amplitudes, worst frequency;
* **harmonic distortion** -- 2nd and 3rd harmonics relative to the fundamental, worst run;
  saturation and rate limits show up here and in the gain spread.

The check is also a **gate** (:func:`lti_gate`): each sine run that fails it is named with its
reason and kept out of the linear fit -- a run whose output does not peak at its input frequency,
whose harmonics are too strong, whose gain departs from the other amplitudes' at its frequency
(the reference is the highest gain there among the well-measured runs: a saturation or rate
limit can only lower the gain, and it lowers the larger amplitudes'), or whose coherence is too
low to measure anything.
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
    min_coherence: float = 0.5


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


def lti_gate(fr: pd.DataFrame, thresholds: LTIThresholds | None = None) -> dict[str, str]:
    """Sine runs that fail the LTI check, each with a one-line reason (module docstring)."""
    th = thresholds or LTIThresholds()
    out: dict[str, str] = {}
    for _, g in fr.groupby(["axis", "omega"]):
        ref = _reference_gain(g)
        for row in g.itertuples():
            dev = abs(row.peak_omega - row.omega) / row.omega
            coherence = getattr(row, "coherence", 1.0)
            if coherence < th.min_coherence:
                out[str(row.run)] = f"coherence {coherence:.2f} < {th.min_coherence:g}"
            elif dev > th.max_run_peak_freq_deviation:
                out[str(row.run)] = (
                    f"output peaks {100 * dev:.0f} % off the input frequency "
                    f"(> {100 * th.max_run_peak_freq_deviation:.0f} %)"
                )
            elif row.distortion > th.distortion:
                out[str(row.run)] = (
                    f"harmonic distortion {100 * row.distortion:.0f} % "
                    f"(> {100 * th.distortion:.0f} %)"
                )
            elif abs(row.gain / ref - 1.0) > th.gain_spread:
                out[str(row.run)] = (
                    f"gain {row.gain:.3g} departs {100 * (row.gain / ref - 1):+.0f} % from "
                    f"{ref:.3g} at {row.omega:g} rad/s (> {100 * th.gain_spread:.0f} %)"
                )
    return out


#: Runs at least this coherent may set the reference gain of their frequency.
REFERENCE_COHERENCE = 0.8


def _reference_gain(g: pd.DataFrame) -> float:
    """The gain the runs at one frequency are compared with (module docstring)."""
    clean = g[g["coherence"] >= REFERENCE_COHERENCE] if "coherence" in g else g
    return float((clean if len(clean) else g)["gain"].max())
