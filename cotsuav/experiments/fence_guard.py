"""Keep a session run inside the geofence: it ends where its command toward a wall would
take the vehicle past where it could stop before it.

A velocity command says nothing of where the vehicle ends up. The autopilot campaign is
sized so that a vehicle that follows its commands stays 5 m inside the default fence
(:meth:`~.campaign.Campaign.for_autopilot`), but a vehicle that falls short of its command
one way and not the other drifts across a run: PX4 SIH at ``MPC_TILTMAX_AIR=28``, 1.27 kg in
3.3 m/s of wind, levelled at 3.8 m/s on the 4.5 m/s x step's way out and reached -4.6 m/s on
its way back, 5 m further back than out, and breached the fence at x = -20.03 m. A breach is
a safety stop (hold, land): it ends the flight and every run after it.

:func:`overruns` predicts where the vehicle stops from each state, ``p + v L + v |v| /
(2 a)`` along the run's axis (a command lag ``L`` of :data:`LAG_S` and a braking
acceleration ``a``: :func:`fence_brake_mps2`), and
answers whether that passes :data:`MARGIN_M` short of the wall the command points at.
:func:`~.runner.fly_timed` ends the run at the first such sample and holds the vehicle:
the run up to the cut is what was asked, each sample with its own command (a step that had
not settled by then is refused by the dataset checks, and flown again). PX4 SIH at 28 deg in
wind so had its 3 m/s x step cut 0.4 s before its end, at x = -17.6 m. At the default
braking a vehicle that follows the campaign (15 m from its centre at 4.5 m/s, stopping 3.9 m
on) is never cut. A vehicle that brakes slower than it is counted on for overruns the
prediction: where the autopilot shapes its commands at a lower acceleration (ArduCopter's
``WPNAV_ACCEL``, default 2.5 m/s^2), the guard counts on that, read back from it. A vehicle
that follows such a shaper is not cut either: it lags its command by about ``v / (2 a)``,
so where the command turns back it is ``v^2 / (2 a)`` short of the campaign's far end (4.5
m/s at 2.5 m/s^2: 4 m), which braking at ``a`` then reaches, and the run ends as far short
of its start, moving toward it (``tests/test_fence_guard.py``). The prediction has no jerk
limit: the shaper's (``PSC_JERK_XY``) adds about ``v a / (2 j)`` to the stop, 1.1 m at 4.5
m/s, 2.5 m/s^2 and 5 m/s^3, inside the 1.35 m the lag :data:`LAG_S` adds at that speed.
The z runs are not guarded: the campaign's z reversal climbs at 2.5 m/s to 7.9 m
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


def fence_brake_mps2(vehicle: object) -> float:
    """The braking (m/s^2) the guard counts on for ``vehicle``: its ``fence_brake_mps2`` if it
    gives one, else :data:`BRAKE_MPS2`, or the autopilot's own braking of a velocity command
    where that is slower (``autopilot_brake_mps2``: ArduCopter's ``WPNAV_ACCEL``, under which
    GUIDED brakes every command, drifting or not)."""
    own = getattr(vehicle, "fence_brake_mps2", None)
    if own is not None:
        return float(own)
    autopilot = getattr(vehicle, "autopilot_brake_mps2", None)
    return BRAKE_MPS2 if autopilot is None else min(BRAKE_MPS2, float(autopilot))


def overruns(p: float, v: float, cmd: float, lo: float, hi: float, brake_mps2: float) -> bool:
    """Whether a command of ``cmd`` (m/s) from ``p`` (m) at ``v`` (m/s) points at a wall of
    ``[lo, hi]`` (m) the vehicle could no longer stop :data:`MARGIN_M` inside of, braking at
    ``brake_mps2`` (m/s^2; module docstring). A command that is not finite, a lost state (the
    vehicle's own guards hold those) and a zero command are never cut."""
    if not (np.isfinite(cmd) and np.isfinite(p) and np.isfinite(v)) or cmd == 0.0:
        return False
    stop = stopping_point(p, v, brake_mps2)
    return bool(stop > hi - MARGIN_M if cmd > 0 else stop < lo + MARGIN_M)
