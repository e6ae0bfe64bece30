"""Keep a session run inside the geofence: its command toward a wall is cut to zero where
the vehicle could no longer stop before it.

A velocity command says nothing of where the vehicle ends up. The autopilot campaign is
sized so that a vehicle that follows its commands stays 5 m inside the default fence
(:meth:`~.campaign.Campaign.for_autopilot`), but a vehicle that falls short of its command
one way and not the other drifts across a run: PX4 SIH at ``MPC_TILTMAX_AIR=28``, 1.27 kg in
3.3 m/s of wind, levelled at 3.8 m/s on the 4.5 m/s x step's way out and reached -4.6 m/s on
its way back, 5 m further back than out, and breached the fence at x = -20.03 m. A breach is
a safety stop (hold, land): it ends the flight and every run after it.

:class:`FenceGuard` predicts where the vehicle stops from each state, ``p + v L + v |v| /
(2 a)`` along the run's axis (a command lag ``L`` of :data:`LAG_S` and a braking
acceleration ``a`` of :data:`BRAKE_MPS2`), and where that passes :data:`MARGIN_M` short of a
wall while the command points at it, commands zero on the axis instead, and keeps zero for as
long as the command points at that wall: the run becomes a step to zero there (no chatter at
the edge), recorded as sent, so the data still say what the vehicle was asked. A vehicle
that follows the campaign (15 m from its centre at 4.5 m/s, stopping 3.9 m on) is never
cut.
"""

from __future__ import annotations

import numpy as np

#: Braking acceleration (m/s^2) the stop is predicted with: below what the shipped
#: autopilots brake at by default (ArduCopter ``WPNAV_ACCEL`` 2.5-6, PX4 SIH 8.5 at 28 deg).
BRAKE_MPS2 = 4.0
#: Time (s) from a command to the vehicle's braking: the loop's lag and the link's.
LAG_S = 0.3
#: The predicted stop is kept this far (m) inside the fence.
MARGIN_M = 0.5


def stopping_point(p: float, v: float) -> float:
    """Where a vehicle at ``p`` (m) moving at ``v`` (m/s) along an axis stops when told to
    (module docstring)."""
    return p + v * LAG_S + v * abs(v) / (2.0 * BRAKE_MPS2)


class FenceGuard:
    """The fence guard of one run along one axis (module docstring).

    Parameters
    ----------
    lo, hi : float
        The fence's walls along the run's axis (m, the vehicle's frame).

    Attributes
    ----------
    cuts : list of tuple
        ``(t, p)`` of each cut: the run's time (s) and the position (m) it began at.
    """

    def __init__(self, lo: float, hi: float) -> None:
        self.lo, self.hi = float(lo), float(hi)
        self.cuts: list[tuple[float, float]] = []
        self._wall = 0  # the sign of the wall being kept away from (0: none)

    def __call__(self, t: float, p: float, v: float, cmd: float) -> float:
        """The command (m/s) to send at time ``t`` (s) from position ``p`` (m) and velocity
        ``v`` (m/s) for the run's ``cmd`` (m/s)."""
        toward = int(np.sign(cmd))
        if self._wall and toward == self._wall:
            return 0.0
        self._wall = 0
        if not (np.isfinite(p) and np.isfinite(v)) or toward == 0:
            return cmd  # a lost state: the vehicle's own guards hold it
        stop = stopping_point(p, v)
        if (toward > 0 and stop > self.hi - MARGIN_M) or (toward < 0 and stop < self.lo + MARGIN_M):
            self._wall = toward
            self.cuts.append((float(t), float(p)))
            return 0.0
        return cmd
