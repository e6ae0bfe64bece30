"""A flight log reduced to what the identification needs: time, commanded and measured
velocity, in ENU, on one time base."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dataset import Run
from ..errors import LogError

#: A command at most this large (m/s) is rest.
QUIET_MPS = 0.05
AXES = "xyz"


@dataclass
class FlightSeries:
    """Commanded and measured velocity of one flight (ENU, m/s) on the times ``t`` (s).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s), strictly increasing: the measured velocity's own time stamps, on the
        log's clock (time since boot for ULog and DataFlash, as the log viewers show it).
    cmd : ndarray, shape (N, 3)
        Commanded velocity, ENU (m/s), held from its last update (zero-order hold).
    vel : ndarray, shape (N, 3)
        Measured velocity, ENU (m/s).
    source : str
        The file and the topics / messages read, for the notes.
    notes : list of str
        Facts the user should know (sample rates, fallbacks taken).
    flying : ndarray of bool, shape (N,), optional
        Samples taken armed and airborne (None: all of them); only these form runs.
    commanded : ndarray of bool, shape (N,), optional
        Samples under a velocity command (None: all of them). Elsewhere (a position hold,
        another mode) ``cmd`` reads zero, but the vehicle flies no zero-velocity command
        there: no step or pulse ends in such a stretch, though one may start from it (the
        vehicle rests on a hold before a run).
    """

    t: np.ndarray
    cmd: np.ndarray
    vel: np.ndarray
    source: str
    notes: list[str] = field(default_factory=list)
    flying: np.ndarray | None = None
    commanded: np.ndarray | None = None

    @property
    def rate_hz(self) -> float:
        """Median sample rate (Hz)."""
        return float(1.0 / np.median(np.diff(self.t))) if len(self.t) > 1 else float("nan")


def hold_onto(t_cmd: np.ndarray, cmd: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Sample a command stream (times ``t_cmd``, values ``(M, k)``) at times ``t`` by
    zero-order hold; zero before its first sample. NaN (an unused setpoint) reads as zero
    (:attr:`FlightSeries.commanded` says where there is none)."""
    idx = np.searchsorted(t_cmd, t, side="right") - 1
    out = np.where(idx[:, None] >= 0, cmd[np.clip(idx, 0, None)], 0.0)
    return np.where(np.isfinite(out), out, 0.0)


def sampled_from(t_rows: np.ndarray) -> np.ndarray:
    """When each row of a topic logged by sampling took effect, as far as the log can say.

    A logger that writes a topic's latest message at an interval (PX4's: 5 Hz for
    ``trajectory_setpoint``) stamps each row with that message's own time, and drops those
    between: a change seen first in row ``k`` came after row ``k - 1``. Held from its stamp,
    every change reads late by half an interval on average (0.1 s at 5 Hz, larger than PX4's
    own dead time), so each row is held from the midpoint before it instead, never earlier
    than half the topic's median interval (a topic that was silent for a while resumes on
    its row)."""
    t_rows = np.asarray(t_rows, float)
    if len(t_rows) < 2:
        return t_rows
    half = 0.5 * float(np.median(np.diff(t_rows)))
    start = t_rows.copy()
    start[1:] = np.maximum(0.5 * (t_rows[1:] + t_rows[:-1]), t_rows[1:] - half)
    return start


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """(N, 3) North-East-Down -> East-North-Up."""
    return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])


def make_series(
    name: str,
    t: np.ndarray,
    cmd: np.ndarray,
    vel: np.ndarray,
    source: str,
    notes: list[str],
    flying: np.ndarray | None = None,
    commanded: np.ndarray | None = None,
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
    fly = None if flying is None else np.asarray(flying, bool)[order][keep]
    given = None if commanded is None else np.asarray(commanded, bool)[order][keep]
    return FlightSeries(t, cmd, vel, source, notes, fly, given)


def state_at(t_change: np.ndarray, value: np.ndarray, t: np.ndarray, before: bool) -> np.ndarray:
    """A boolean state logged at its changes (times ``t_change``, values ``value``) read at
    times ``t``; ``before`` is the state before the first record."""
    if len(t_change) == 0:
        return np.full(len(t), before)
    idx = np.searchsorted(np.asarray(t_change, float), t, side="right") - 1
    return np.where(idx >= 0, np.asarray(value, bool)[np.clip(idx, 0, None)], before)


def end_note(name: str, t_end: float, flying_at_end: bool, cut_bytes: int = 0) -> str | None:
    """The note on a log that stops while armed and airborne, or inside a message: a log cut
    short (power lost, a copy interrupted). Its intact part is used."""
    why = []
    if cut_bytes:
        why.append(f"its last {cut_bytes} bytes are an incomplete message")
    if flying_at_end:
        why.append("the vehicle is still armed and airborne there")
    if not why:
        return None
    return (
        f"{name}: truncated log: it ends at t={t_end:.1f} s (time since boot) and "
        f"{' and '.join(why)}; the part up to there is used"
    )


def make_run(
    s: FlightSeries, axis: int, a: int, b: int, kind: str, amp: float, omega: float, rid: str
) -> Run:
    """The run of samples ``[a, b)`` of ``s`` on ``axis``, its time from 0."""
    t = s.t[a:b]
    cmd, vel = s.cmd[a:b, axis].copy(), s.vel[a:b, axis].copy()
    return Run(rid, kind, AXES[axis], amp, omega, t - t[0], cmd, vel)
