"""A session run ends where its command toward the geofence would take the vehicle past
where it could stop inside it: a vehicle that falls short of its command one way and not
the other (PX4 SIH at 28 deg of tilt in wind) drifts across an out-and-back step and
breached the fence."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.experiments import Campaign, Experiment, fly_timed
from cotsuav.experiments.fence_guard import FenceGuard, stopping_point
from cotsuav.vehicles import State


class _TiltBoundVehicle:
    """A real-time vehicle whose velocity follows ``gain`` times its command (``gains``:
    positive and negative commands) at up to ``accel`` m/s^2, in a fence of +-20 m."""

    n, dt = 1, 0.02
    fence_box_m = ((-20.0, -20.0, 0.5), (20.0, 20.0, 10.0))

    def __init__(self, gains: tuple[float, float], accel: float) -> None:
        self.gains, self.accel = gains, accel
        self.low, self.high = np.inf, -np.inf  # the least and the most x flown (m)

    def _state(self) -> State:
        return State(self.t, self.pos[None].copy(), self.vel[None].copy())

    def reset(self, position=None) -> State:
        self.t = 0.0
        self.pos = np.zeros(3) if position is None else np.array(position, dtype=float)
        self.vel = np.zeros(3)
        self.cmd = np.zeros(3)
        return self._state()

    def command(self, velocity) -> None:
        self.cmd = np.asarray(velocity, dtype=float).reshape(-1)[:3].copy()

    def step(self) -> State:
        gain = np.where(self.cmd >= 0, self.gains[0], self.gains[1])
        change = np.clip(gain * self.cmd - self.vel, -self.accel * self.dt, self.accel * self.dt)
        self.vel = self.vel + change
        self.pos = self.pos + self.vel * self.dt
        self.low = min(self.low, float(self.pos[0]))
        self.high = max(self.high, float(self.pos[0]))
        self.t += self.dt
        return self._state()


def _fly_and_stop(v: _TiltBoundVehicle, e, notes: list[str]):
    """Fly ``e`` on ``v``, then brake it to rest on a zero command (the hold after a run)."""
    run = fly_timed(v, e, note=notes.append)
    v.command(np.zeros(3))
    while np.abs(v.vel).max() > 1e-9:
        v.step()
    return run


def _big_step():
    """The autopilot campaign's 4.5 m/s x step: out from x = -15 m and back, 6.6 s each way."""
    return next(e for e in Campaign.for_autopilot(axes=("x",)).experiments() if e.amplitude == 4.5)


def test_a_vehicle_that_falls_short_out_is_cut_before_the_fence_on_its_way_back():
    e = _big_step()
    assert e.start_m[0] == pytest.approx(-15.0, abs=0.5)
    # 0.8 of the command out (3.6 m/s) and 1.05 back (4.7 m/s): 7 m further back than out
    short = _TiltBoundVehicle((0.8, 1.05), accel=8.0)
    notes: list[str] = []
    run = _fly_and_stop(short, e, notes)
    # cut where it stops 0.5 m inside at 4 m/s^2 after 0.3 s: -15.3 m; at 8 it stops at -16.7
    assert -17.0 < short.low < -16.4
    assert len(notes) == 1 and "x-step-4.5" in notes[0] and "could no longer stop" in notes[0]
    # the run as flown, up to the cut: the way out whole, the way back to there, each sample
    # with its own command
    assert run.t[-1] < e.duration_s - 0.5 and f"ended at {run.t[-1] + short.dt:.1f} s" in notes[0]
    assert np.sum(run.cmd > 0) * short.dt == pytest.approx(6.6, abs=0.1)
    assert np.all(run.cmd[run.t >= 7.6] == -4.5)
    back = np.flatnonzero(run.cmd < 0)
    # the same vehicle without a fence stops past -20 m (at -20.08)
    free = _TiltBoundVehicle((0.8, 1.05), accel=8.0)
    free.fence_box_m = None
    run_free = _fly_and_stop(free, e, notes)
    assert free.low < -20.0 and len(notes) == 1
    assert np.sum(run_free.cmd < 0) > len(back) and run_free.t[-1] == pytest.approx(e.duration_s)


def test_a_vehicle_that_follows_the_campaign_is_never_cut():
    # Gain 1 both ways at ArduCopter's default 2.5 m/s^2 ... 8: the campaign's 15 m from its
    # centre at 4.5 m/s stops 3.9 m on by the guard's reckoning, inside its 4.5 m.
    for accel in (2.5, 8.0):
        v = _TiltBoundVehicle((1.0, 1.0), accel=accel)
        notes: list[str] = []
        run = _fly_and_stop(v, _big_step(), notes)
        # out 29.7 m less the lag of its rise, then on for the reversal: +14.3 to +14.9 m
        assert 14.0 < v.high < 15.5
        assert notes == [] and np.sum(run.cmd < 0) * v.dt == pytest.approx(6.6, abs=0.1)
    # the guard's reckoning at the far end: 4.5 m/s at 15 m stops at 18.88 m, 0.62 m short
    # of its 19.5 m limit; counted on for 3.2 m/s^2 it would not be
    assert 19.5 - stopping_point(15.0, 4.5) == pytest.approx(0.62, abs=0.01)
    assert stopping_point(15.0, 4.5, brake_mps2=3.2) > 19.5


def test_a_vehicle_that_brakes_slower_is_cut_earlier_where_it_says_so():
    # 0.6 of the command out and 1.1 back at 2 m/s^2: counted on for 4 it overruns the
    # prediction past -20 m (to -21.1), counted on for its own 2 it stops at -18.0 (free of
    # the guard it would reach -23.0).
    e = _big_step()
    lows = {}
    for brake in (None, 2.0):
        v = _TiltBoundVehicle((0.6, 1.1), accel=2.0)
        if brake is not None:
            v.fence_brake_mps2 = brake
        notes: list[str] = []
        _fly_and_stop(v, e, notes)
        lows[brake] = v.low
        assert len(notes) == 1
    assert lows[None] < -20.5 and -19.0 < lows[2.0] < -17.0


def test_the_guard_holds_its_cut_while_the_command_points_at_the_wall():
    guard = FenceGuard(-20.0, 20.0)
    assert guard(0.0, 18.0, 3.0, 3.0) == 0.0  # stops at 18 + 0.9 + 1.1 = 20.0: past 19.5
    assert guard(0.1, 18.5, 0.0, 3.0) == 0.0  # at rest, still toward the wall: held
    assert guard(0.2, 18.5, 0.0, -1.0) == -1.0  # away from it: free again
    assert guard(0.3, 18.0, -1.0, 0.5) == 0.5  # toward it again, and it can stop in time
    assert guard(0.4, -19.2, -1.0, -1.0) == 0.0  # the other wall: -19.625 past -19.5
    assert [t for t, _ in guard.cuts] == [0.0, 0.4]
    assert guard(0.5, -19.4, 0.0, 0.0) == 0.0  # a zero command clears the cut ...
    assert guard(0.6, -19.4, 0.0, -0.1) == -0.1  # ... and a slow one can stop in time
    assert guard(0.7, np.nan, -1.0, -2.0) == -2.0  # a lost state: the vehicle's own guards
    assert guard(0.8, -19.2, 0.0, -0.1) == -0.1  # ... and it set no cut
    assert len(guard.cuts) == 2
    assert guard(1.0, 0.0, 0.0, np.nan) != guard(1.0, 0.0, 0.0, np.nan)  # NaN passes as NaN


def test_a_z_run_is_not_guarded():
    # 2.5 m/s up from 8 m reckons a stop past the 9.5 m limit at once: an x run would end
    # there, a z run flies on (the campaign's own z reversal comes within 0.07 m of it).
    e = Experiment("z-step", "step", "z", 2.5, float("nan"), 3.0, step_at_s=0.5, start_m=(0, 0, 8))
    v = _TiltBoundVehicle((1.0, 1.0), accel=8.0)
    notes: list[str] = []
    run = fly_timed(v, e, note=notes.append)
    assert notes == [] and run.t[-1] == pytest.approx(3.0, abs=0.03)
    assert stopping_point(8.0, 2.5) > 9.5
