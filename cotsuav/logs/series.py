"""A flight log reduced to what the identification needs: time, commanded and measured
velocity, in ENU, on one time base."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import LogError


@dataclass
class FlightSeries:
    """Commanded and measured velocity of one flight (ENU, m/s) on the times ``t`` (s).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s), strictly increasing (the measured velocity's own time stamps).
    cmd : ndarray, shape (N, 3)
        Commanded velocity, ENU (m/s), held from its last update (zero-order hold).
    vel : ndarray, shape (N, 3)
        Measured velocity, ENU (m/s).
    source : str
        The file and the topics / messages read, for the notes.
    notes : list of str
        Facts the user should know (sample rates, fallbacks taken).
    """

    t: np.ndarray
    cmd: np.ndarray
    vel: np.ndarray
    source: str
    notes: list[str] = field(default_factory=list)

    @property
    def rate_hz(self) -> float:
        """Median sample rate (Hz)."""
        return float(1.0 / np.median(np.diff(self.t))) if len(self.t) > 1 else float("nan")


def hold_onto(t_cmd: np.ndarray, cmd: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Sample a command stream (times ``t_cmd``, values ``(M, k)``) at times ``t`` by
    zero-order hold; zero before its first sample. NaN (an unused setpoint) reads as zero."""
    idx = np.searchsorted(t_cmd, t, side="right") - 1
    out = np.where(idx[:, None] >= 0, cmd[np.clip(idx, 0, None)], 0.0)
    return np.where(np.isfinite(out), out, 0.0)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """(N, 3) North-East-Down -> East-North-Up."""
    return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])


def make_series(
    name: str, t: np.ndarray, cmd: np.ndarray, vel: np.ndarray, source: str, notes: list[str]
) -> FlightSeries:
    """Sort by time, drop repeated stamps and non-finite measurements; check what is left."""
    t = np.asarray(t, float)
    order = np.argsort(t, kind="stable")
    t, cmd, vel = t[order], cmd[order], vel[order]
    keep = np.isfinite(t) & np.all(np.isfinite(vel), axis=1)
    keep[1:] &= np.diff(t) > 0
    t, cmd, vel = t[keep], np.nan_to_num(cmd[keep]), vel[keep]
    if len(t) < 3:
        raise LogError(f"{name}: fewer than 3 usable velocity samples")
    return FlightSeries(t - t[0], cmd, vel, source, notes)
