"""Each run over MAVLink starts at rest at its start point: a hold that does not come to rest
in time, a hold that swings, a velocity loop that creeps after braking, telemetry lost while
waiting, drift on the other axes."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

from cotsuav.dataset import validate_dataset
from cotsuav.experiments import Experiment, acquire, fly_timed
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.mavlink.frames import ned_to_enu
from cotsuav.vehicles.mavlink.options import MavlinkOptions

from .mavlink_peer import FAST, peer, truth
from .test_mavlink_acquire import SMALL, _ids


def test_a_run_whose_start_point_is_not_reached_in_time_is_flown_again(monkeypatch):
    """PX4 SIH's hold wandered past the settle timeout once in a 45-run campaign, and the
    whole campaign was lost; now the run is flown again, the others are kept."""
    from cotsuav.errors import NotSettled
    from cotsuav.vehicles.mavlink.rest import StartPointRest

    real, calls = StartPointRest.__call__, []

    def wandering(self, target_ned):
        calls.append(1)
        if len(calls) == 2:  # the second run's first start
            raise NotSettled(f"{self.where}: not at rest at the start point within 60 s")
        return real(self, target_ned)

    monkeypatch.setattr(StartPointRest, "__call__", wandering)
    notes: list[str] = []
    with peer() as sim:
        df = acquire(SMALL, vehicle=f"mavlink:{sim.url}", note=notes.append, **FAST)
    assert len(notes) == 1 and "not at rest at the start point" in notes[0], notes
    assert "retry 1 of 2" in notes[0]
    assert _ids(validate_dataset(df, "mavlink")) == [e.run for e in SMALL.experiments()]


def _last_setpoint_before_run(sim) -> str:
    """The kind ("position" or "velocity") of the last setpoint the peer took."""
    return "velocity" if not sim.setpoints()[-1].fields["type_mask"] & 0b111000 else "position"


def test_a_run_starts_at_rest_on_zero_velocity_though_the_position_hold_swings():
    # PX4 SIH's position hold can swing through its point at up to 0.9 m/s; the peer's swings
    # at about 0.34 m/s and 0.33 m about its point (0.6 m/s of swing on its position gain of
    # 1.5 /s), never within 0.15 m and below 0.2 m/s at once, so no rest on position setpoints
    # would do. With rest "auto" (the default) the first reset gives the hold hold_rest_s,
    # warns once, and every rest from then on is on a zero-velocity command, where the
    # vehicle stops.
    from cotsuav.vehicles.mavlink.frames import enu_to_ned, ned_to_enu

    with peer(hold_swing_mps=0.6) as sim:
        with make_vehicle(f"mavlink:{sim.url}", hold_rest_s=2.0, **FAST) as v:  # rest: auto
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                v.reset(np.array([0.0, 0.0, 1.0]))
                first = _last_setpoint_before_run(sim)
                target = v._origin_ned + enu_to_ned(np.array([0.0, 0.0, 1.0]))
                v.link.stream_position(target)  # hold the point on position setpoints for 8 s
                started = sim.time_boot_ms
                v.link.wait_for(lambda: sim.time_boot_ms - started >= 8000, 20.0)
                t, pos, vel, _, _ = truth(sim)
                state = v.reset(np.array([1.0, 0.5, 1.0]))
                second = _last_setpoint_before_run(sim)
                rested_at = sim.time_boot_ms
    hold = (t * 1e3 >= started + 2000) & (t * 1e3 < started + 8000)
    offset = np.linalg.norm(pos[hold] - ned_to_enu(target), axis=1)
    speed = np.linalg.norm(vel[hold], axis=1)
    assert speed.max() >= 0.3 and offset.max() >= 0.25
    assert not np.any((offset <= FAST["settle_tolerance_m"]) & (speed <= 0.2))
    texts = [str(w.message) for w in caught]
    assert sum("did not come to rest" in m for m in texts) == 1, texts
    assert first == second == "velocity"
    assert np.linalg.norm(state.velocity[0]) <= 0.2  # the run starts at rest
    # resting, it may drift three tolerances; then at most 0.2 m/s until the run's slot (0.1 s)
    far = np.linalg.norm(state.position[0] - [1.0, 0.5, 1.0])
    assert far <= 3 * FAST["settle_tolerance_m"] + 0.2 * 0.1
    assert rested_at - started < 8000 + 10000  # well within the reset timeout


def test_a_rest_waits_out_a_velocity_loop_that_creeps_after_braking(monkeypatch):
    # PX4 SIH's velocity integrator, charged by the braking, carried a run into its step at
    # 0.2 m/s (10 % of a 2 m/s step; that run's MAPD 10.8 %). The peer's loop creeps East at
    # 0.3 m/s, decaying over 1 s from the switch to zero velocity.
    from cotsuav.vehicles.mavlink import rest

    def start_speed() -> float:
        with peer(rest_creep_mps=0.3, rest_creep_tau_s=1.0) as sim:
            opts = {**FAST, "settle_s": 0.5}
            with make_vehicle(f"mavlink:{sim.url}", rest="velocity", **opts) as v:
                return float(np.linalg.norm(v.reset(np.array([0.0, 0.0, 1.0])).velocity[0]))

    mean_limit = rest.REST_MEAN_SPEED_MPS
    rested = start_speed()
    monkeypatch.setattr(rest, "REST_MEAN_SPEED_MPS", np.inf)  # "slower than 0.2 m/s" alone
    speed_only = start_speed()
    # The creep alone is under 0.2 m/s from ln(0.3 / 0.2) = 0.41 s on; 0.5 s later, when that
    # rule lets the run start, it is 0.3 exp(-0.91) = 0.12 m/s (more: the vehicle lags it).
    assert speed_only > 0.12  # the creep, carried into the run
    assert rested < 1.4 * mean_limit  # 0.05 m/s on average over the rest, and falling


@pytest.mark.parametrize("rest", ["auto", "hold"])
def test_a_position_hold_that_rests_is_where_a_run_starts(rest):
    # ArduCopter's velocity mode keeps correcting the position error left at the start of a
    # zero-velocity rest (0.15 m/s into the run on SITL): a hold that comes to rest is kept.
    with peer() as sim:
        with make_vehicle(f"mavlink:{sim.url}", rest=rest, **FAST) as v:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                for point in ([0.0, 0.0, 1.0], [1.5, -1.0, 1.2]):
                    state = v.reset(np.array(point))
                    assert _last_setpoint_before_run(sim) == "position"
                    assert np.linalg.norm(state.position[0] - point) <= FAST["settle_tolerance_m"]
                    assert np.linalg.norm(state.velocity[0]) <= 0.2


def test_an_unknown_rest_is_refused():
    from cotsuav.errors import ConfigError

    with pytest.raises(ConfigError, match="rest must be one of auto, hold, velocity"):
        MavlinkOptions(rest="sometimes")


def test_telemetry_lost_while_waiting_for_a_hold_to_rest_lands_without_turning_to_velocity():
    # A hold that does not rest and a link that went quiet look alike to the wait; the lost
    # link is a safety stop (hold, land), not a reason to rest on zero velocity.
    import threading
    import time

    from cotsuav.errors import SafetyStop
    from cotsuav.vehicles.mavlink.frames import enu_to_ned

    with peer(hold_swing_mps=0.6) as sim:
        v = make_vehicle(f"mavlink:{sim.url}", hold_rest_s=1.5, **FAST)  # rest: auto
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            v.reset(np.array([0.0, 0.0, 1.0]))  # the hold swings: from now on rests on velocity
            v._rest.on_velocity = False  # as a vehicle whose hold has not failed yet
            target = v._origin_ned + enu_to_ned(np.array([0.5, 0.0, 1.0]))

            def cut_once_there() -> None:  # the telemetry stops once the vehicle has arrived
                arrived = v._rest._arrived(target)
                while not arrived():
                    time.sleep(0.005)
                sim.telemetry_paused = True

            threading.Thread(target=cut_once_there, daemon=True).start()
            with pytest.raises(SafetyStop, match="telemetry lost while resting"):
                v.reset(np.array([0.5, 0.0, 1.0]))
            sim.telemetry_paused = False
            v.close()
        assert not sim.armed  # landed
    texts = [str(w.message) for w in caught]
    assert sum("did not come to rest" in m for m in texts) == 1, texts  # the first reset's only


class _DriftingVehicle:
    """A real-time vehicle whose velocity is its command plus a constant drift (m/s, ENU):
    what a biased velocity estimate does to a velocity-commanded autopilot."""

    n, dt = 1, 0.02

    def __init__(self, drift: tuple[float, float, float]) -> None:
        self.drift = np.array(drift)
        self.sent: list[np.ndarray] = []

    def _state(self):
        from cotsuav.vehicles import State

        return State(self.t, self.pos[None].copy(), (self.cmd + self.drift)[None].copy())

    def reset(self, position=None):
        self.t = 0.0
        self.pos = np.zeros(3) if position is None else np.array(position, dtype=float)
        self.cmd = np.zeros(3)
        return self._state()

    def command(self, velocity):
        self.cmd = np.asarray(velocity, dtype=float).reshape(-1)[:3].copy()
        self.sent.append(self.cmd.copy())

    def step(self):
        self.pos = self.pos + (self.cmd + self.drift) * self.dt
        self.t += self.dt
        return self._state()


def test_a_run_with_a_start_point_holds_its_other_axes_against_drift():
    # 0.12 m/s of height drift over a 40 s x run: 4.8 m with zero commanded on z (PX4 SIH
    # once breached its 10 m ceiling so); held, the drift settles at 0.12 / 0.3 = 0.4 m.
    e = Experiment("x-sine", "sine", "x", 0.5, 0.4, 40.0, start_m=(-1.25, 0.0, 5.0))
    v = _DriftingVehicle((0.0, -0.05, 0.12))
    run = fly_timed(v, e)
    assert v.pos[2] - 5.0 == pytest.approx(0.12 / 0.3, abs=0.02)
    assert v.pos[1] == pytest.approx(-0.05 / 0.3, abs=0.02)
    sent = np.array(v.sent)
    # The run's axis carries its command alone, as recorded; the others at most 0.5 m/s.
    np.testing.assert_allclose(run.cmd, 0.5 * np.sin(0.4 * run.t), atol=1e-12)
    assert np.abs(sent[:, 1:]).max() <= 0.5
    # Without a start point (the paper's batch runs) the other axes get zero, as before.
    free = Experiment("x-sine", "sine", "x", 0.5, 0.4, 40.0)
    v = _DriftingVehicle((0.0, 0.0, 0.12))
    fly_timed(v, free)
    assert v.pos[2] == pytest.approx(0.12 * 40.0, rel=0.01)
    assert np.all(np.array(v.sent)[:, 1:] == 0.0)


def test_between_two_runs_the_vehicle_holds_where_the_run_ended():
    # After a run the program checks it and sets up the next: on PX4 SIH a zero velocity then
    # let the vehicle sink 1.1-1.6 m in 6 s after a descent; a position hold got it back.
    e = Experiment("x-step", "step", "x", 1.0, float("nan"), 1.5, step_at_s=0.2)
    with peer() as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            fly_timed(v, e)
            ended = v.read().position[0].copy()
            time.sleep(2.5)  # the program is busy elsewhere
            last = sim.setpoints()[-1].fields
            _, pos, _, _, _ = truth(sim)
    home = pos[0]  # the peer's truth is ENU from its EKF origin, the vehicle's from home
    assert not last["type_mask"] & 0b111  # a position setpoint ...
    held = ned_to_enu(last["position_ned"]) - home
    assert np.allclose(held, ended, atol=0.05)  # ... where the run ended
    assert np.linalg.norm(pos[-1] - home - held) < 0.1  # braked from 1 m/s and flew back
