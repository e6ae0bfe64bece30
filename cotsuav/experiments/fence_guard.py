"""Keep a session run inside the geofence: it ends where its command toward a wall would
take the vehicle past where it could stop before it.

A velocity command says nothing of where the vehicle ends up. The autopilot campaign is
sized so that a vehicle that follows its commands stays 5 m inside the default fence
(:meth:`~.campaign.Campaign.for_autopilot`), but a vehicle that falls short of its command
one way and not the other drifts across a run: PX4 SIH at ``MPC_TILTMAX_AIR=28``, 1.27 kg in
3.3 m/s of wind, levelled at 3.8 m/s on the 4.5 m/s x step's way out and reached -4.6 m/s on
its way back, 5 m further back than out, and breached the fence at x = -20.03 m. A breach is
a safety stop (hold, land): it ends the flight and every run after it.

:class:`FenceGuard` predicts where the vehicle stops from each state, ``p + v L + v |v| /
(2 a)`` along the run's axis (a command lag ``L`` of :data:`LAG_S` and a braking
acceleration ``a`` of :data:`BRAKE_MPS2`, or the vehicle's ``fence_brake_mps2``), and where
that passes :data:`MARGIN_M` short of a wall while the command points at it, answers zero
on the axis instead, and keeps zero for as long as the command points at that wall (no
chatter at the edge). :func:`~.runner.fly_timed` ends the run there and holds the vehicle:
the run up to the cut is what was asked, each sample with its own command (a step that had
not settled by then is refused by the dataset checks, and flown again). PX4 SIH at 28 deg in
wind so had its 3 m/s x step cut 0.4 s before its end, at x = -17.6 m. At the default
braking a vehicle that follows the campaign (15 m from its centre at 4.5 m/s, stopping 3.9 m
on) is never cut; a vehicle that brakes slower than it is counted on for overruns the
prediction. The z runs are not guarded: the campaign's z reversal climbs at 2.5 m/s to 7.9 m
under a 10 m ceiling, where a stop is reckoned at 9.4 m, so a loop that overshoots its
command by a few percent would be cut on every flight (its floor is held on the range
finder, :class:`~cotsuav.vehicles.mavlink.fence.RangeFloor`, and the breach rule).
"""

from __future__ import annotations

import numpy as np

#: Braking acceleration (m/s^2) the stop is predicted with, unless the vehicle gives its own
#: (``fence_brake_mps2``): what a PX4 SIH at 28 deg of tilt has left at rest in wind (3.4-6.4
#: m/s^2, more at speed, as the drag helps it brake) and ArduCopter's ``WPNAV_ACCEL=400``.
#: A vehicle that brakes slower overruns the prediction: the guard counts on this much.
BRAKE_MPS2 = 4.0
#: Time (s) from a command to the vehicle's braking: the loop's lag and the link's.
LAG_S = 0.3
#: The predicted stop is kept this far (m) inside the fence.
MARGIN_M = 0.5


def stopping_point(p: float, v: float, brake_mps2: float = BRAKE_MPS2) -> float:
    """Where a vehicle at ``p`` (m) moving at ``v`` (m/s) along an axis stops when told to,
    braking at ``brake_mps2`` (m/s^2) after :data:`LAG_S` (module docstring)."""
    return p + v * LAG_S + v * abs(v) / (2.0 * brake_mps2)


class FenceGuard:
    """The fence guard of one run along one axis (module docstring).

    Parameters
    ----------
    lo, hi : float
        The fence's walls along the run's axis (m, the vehicle's frame).
    brake_mps2 : float
        The braking the vehicle is counted on for (m/s^2).

    Attributes
    ----------
    cuts : list of tuple
        ``(t, p)`` of each cut: the run's time (s) and the position (m) it began at.
    """

    def __init__(self, lo: float, hi: float, brake_mps2: float = BRAKE_MPS2) -> None:
        self.lo, self.hi = float(lo), float(hi)
        self.brake_mps2 = float(brake_mps2)
        self.cuts: list[tuple[float, float]] = []
        self._wall = 0  # the sign of the wall being kept away from (0: none)

    def __call__(self, t: float, p: float, v: float, cmd: float) -> float:
        """The command (m/s) to send at time ``t`` (s) from position ``p`` (m) and velocity
        ``v`` (m/s) for the run's ``cmd`` (m/s)."""
        if not np.isfinite(cmd):
            return cmd  # the vehicle's own guards turn it into a hold
        toward = int(np.sign(cmd))
        if self._wall and toward == self._wall:
            return 0.0
        self._wall = 0
        if not (np.isfinite(p) and np.isfinite(v)) or toward == 0:
            return cmd  # a lost state: the vehicle's own guards hold it
        stop = stopping_point(p, v, self.brake_mps2)
        if (toward > 0 and stop > self.hi - MARGIN_M) or (toward < 0 and stop < self.lo + MARGIN_M):
            self._wall = toward
            self.cuts.append((float(t), float(p)))
            return 0.0
        return cmd
