"""Model structure from the asymptote slopes of the magnitude response (paper, Section 4.1).

A slope near 0 dB/decade at low frequency means no zeros and no integrators; at high
frequency every pole in excess of the zeros adds -20 dB/decade, so the relative order is
``round(-slope_high / 20)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

#: A low-frequency slope within this band (dB/decade) means "no zeros or integrators".
FLAT_LOW_SLOPE_DB = 10.0
#: Number of lowest / highest frequencies that define each asymptote.
ASYMPTOTE_POINTS = 3


@dataclass(frozen=True)
class Structure:
    """Decided structure of one axis."""

    slope_low_db_per_decade: float
    slope_high_db_per_decade: float
    relative_order: int
    flat_low: bool

    @property
    def name(self) -> str:
        return {1: "first_order", 2: "second_order"}.get(self.relative_order, "high_order")


def mean_magnitude(fr_axis: pd.DataFrame) -> pd.DataFrame:
    """Magnitude (dB) and phase (deg) per frequency, averaged over the amplitudes."""
    return (
        fr_axis.groupby("omega")[["gain_db", "phase_deg"]].mean().reset_index().sort_values("omega")
    )


def slope_db_per_decade(omega: np.ndarray, mag_db: np.ndarray) -> float:
    """Least-squares slope of ``mag_db`` against ``log10(omega)``."""
    return float(np.polyfit(np.log10(omega), mag_db, 1)[0])


def decide_structure(fr_axis: pd.DataFrame, points: int = ASYMPTOTE_POINTS) -> Structure:
    """Slopes of the low and high asymptotes and the relative order they imply."""
    m = mean_magnitude(fr_axis)
    w, db = m["omega"].to_numpy(), m["gain_db"].to_numpy()
    if len(w) < 2 * points:
        raise ValueError(f"need at least {2 * points} frequencies, got {len(w)}")
    low = slope_db_per_decade(w[:points], db[:points])
    high = slope_db_per_decade(w[-points:], db[-points:])
    order = max(1, int(round(-high / 20.0)))
    return Structure(low, high, order, abs(low) <= FLAT_LOW_SLOPE_DB)
