"""A session run ends where its command toward the geofence would take the vehicle past
where it could stop inside it: a vehicle that falls short of its command one way and not
the other (PX4 SIH at 28 deg of tilt in wind) drifts across an out-and-back step and
breached the fence."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.experiments import Campaign, Experiment, fly_timed
from cotsuav.experiments.fence_guard import overruns, stopping_point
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
    # 0.75 of the command out (3.4 m/s) and 1.1 back (5.0 m/s): 10 m further back than out
    short = _TiltBoundVehicle((0.75, 1.1), accel=8.0)
    notes: list[str] = []
    run = _fly_and_stop(short, e, notes)
    # cut at -15.0 m, where 4.95 m/s stops 0.5 m inside at 4 m/s^2 after 0.3 s; at its own 8
    # it stops at -16.5
    assert -17.0 < short.low < -16.0
    assert len(notes) == 1 and "x-step-4.5" in notes[0] and "could no longer stop" in notes[0]
    # the run as flown, up to the cut: the way out whole, the way back to there, each sample
    # with its own command
    assert run.t[-1] < e.duration_s - 0.5 and f"ended at {run.t[-1] + short.dt:.1f} s" in notes[0]
    assert np.sum(run.cmd > 0) * short.dt == pytest.approx(6.6, abs=0.1)
    assert np.all(run.cmd[run.t >= 7.6] == -4.5)
    back = np.flatnonzero(run.cmd < 0)
    # the same vehicle without a fence stops 3 m past -20 m (at -23.1)
    free = _TiltBoundVehicle((0.75, 1.1), accel=8.0)
    free.fence_box_m = None
    run_free = _fly_and_stop(free, e, notes)
    assert free.low < -22.0 and len(notes) == 1
    assert np.sum(run_free.cmd < 0) > len(back) and run_free.t[-1] == pytest.approx(e.duration_s)


def test_a_vehicle_that_follows_the_campaign_is_never_cut():
    # Gain 1 both ways at ArduCopter's default 2.5 m/s^2 ... 8: the campaign's 15 m from its
    # centre at 4.5 m/s stops 3.9 m on by the guard's reckoning, inside its 4.5 m. Shaped at
    # 2.5 m/s^2, and counted on for it, it turns back 4 m before the far end, which it then
    # brakes to: not cut either.
    for accel in (2.5, 8.0):
        v = _TiltBoundVehicle((1.0, 1.0), accel=accel)
        v.autopilot_brake_mps2 = accel  # a shaper at that: the guard counts on 2.5 and 4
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
    for brake in (None, "option", "autopilot", "autopilot faster"):
        v = _TiltBoundVehicle((0.6, 1.1), accel=2.0)
        if brake == "option":
            v.fence_brake_mps2 = 2.0
        elif brake == "autopilot":  # the autopilot's shaping, read back (WPNAV_ACCEL=200)
            v.autopilot_brake_mps2 = 2.0
        elif brake == "autopilot faster":  # WPNAV_ACCEL=600: the guard still counts on 4
            v.autopilot_brake_mps2 = 6.0
        notes: list[str] = []
        _fly_and_stop(v, e, notes)
        lows[brake] = v.low
        assert len(notes) == 1
    assert lows[None] < -20.5 and -19.0 < lows["option"] < -17.0
    assert lows["autopilot"] == lows["option"] and lows["autopilot faster"] == lows[None]


def test_only_a_command_toward_a_wall_it_cannot_stop_short_of_overruns():
    lo, hi = -20.0, 20.0
    assert overruns(18.0, 3.0, 3.0, lo, hi, 4.0)  # stops at 18 + 0.9 + 1.125 = 20.0 > 19.5
    assert not overruns(18.0, 3.0, 3.0, lo, hi, 8.0)  # 18 + 0.9 + 0.5625 = 19.46
    assert not overruns(18.0, 3.0, -1.0, lo, hi, 4.0)  # pointing away: the hold brakes it
    assert not overruns(18.0, 3.0, 0.0, lo, hi, 4.0)  # a zero command is a stop already
    assert overruns(-19.2, -1.0, -1.0, lo, hi, 4.0)  # the other wall: -19.625 < -19.5
    assert not overruns(-19.2, -1.0, 0.5, lo, hi, 4.0)
    assert not overruns(-19.4, 0.0, -0.1, lo, hi, 4.0)  # a slow creep can still stop
    # a lost state or a NaN command: the vehicle's own guards hold it
    for p, v, cmd in ((np.nan, 3.0, 3.0), (18.0, np.inf, 3.0), (18.0, 3.0, np.nan)):
        assert not overruns(p, v, cmd, lo, hi, 4.0)


def test_a_z_run_is_not_guarded():
    # 2.5 m/s up from 8 m reckons a stop past the 9.5 m limit at once: an x run would end
    # there, a z run flies on (the campaign's own z reversal comes within 0.07 m of it).
    e = Experiment("z-step", "step", "z", 2.5, float("nan"), 3.0, step_at_s=0.5, start_m=(0, 0, 8))
    v = _TiltBoundVehicle((1.0, 1.0), accel=8.0)
    notes: list[str] = []
    run = fly_timed(v, e, note=notes.append)
    assert notes == [] and run.t[-1] == pytest.approx(3.0, abs=0.03)
    assert stopping_point(8.0, 2.5) > 9.5
