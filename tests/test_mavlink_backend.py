"""The MAVLink backend against a simulated ArduCopter / PX4 on 127.0.0.1 (no autopilot binary).

Every test flies a short flight (1 m take-off, short settle and hold) and checks what the
autopilot side received, from the peer's own log and its simulation clock.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from cotsuav.errors import ConfigError, NotSettled, SafetyStop, VehicleError
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.mavlink import MavlinkOptions, MavlinkVehicle, key_from_text
from cotsuav.vehicles.mavlink.frames import TYPE_MASK_VELOCITY_YAW

from .mavlink_peer import FAST, peer, truth, velocity_setpoints

SET_MODE, ARM, TAKEOFF, INTERVAL = 176, 400, 22, 511


def _cmds(sim, command):
    return [c for c in sim.commands() if c.fields["command"] == command]


def test_ardupilot_handshake_waits_for_the_estimate_then_guided_arm_takeoff_land():
    with peer(estimate_after_s=0.6) as sim:
        with make_vehicle(f"mavlink:{sim.url}?altitude_m=1.0", **FAST) as v:
            assert v.flavour.name == "ardupilot"
            # The gimbal's heartbeat (component 154) came first; the autopilot's id is used.
            assert v.link.target_component == 1
            state = v.reset()
            assert state.t == 0.0
            # ENU from the start point: hovering 1 m above it.
            assert np.linalg.norm(state.position - [0.0, 0.0, 1.0]) < 0.15
            _, pos, _, modes, armed = truth(sim)
            assert abs(pos[-1, 2] - 1.0) < 0.15 and armed[-1] and modes[-1] == "guided"
            # A start point on the ground (as a simulated mission asks) hovers above it.
            state = v.reset([0.3, 0.0, 0.0])
            assert np.linalg.norm(state.position - [0.3, 0.0, 1.0]) < 0.15
        # Telemetry asked at 50 Hz (20 000 us) before anything else.
        intervals = {c.fields["params"][0]: c.fields["params"][1] for c in _cmds(sim, INTERVAL)}
        assert intervals[32.0] == pytest.approx(20000.0)
        guided = [c for c in _cmds(sim, SET_MODE) if c.fields["params"][1] == 4.0]
        assert guided[0].fields["result"] == 4 and guided[-1].fields["result"] == 0
        assert "PreArm: Need Position Estimate" in sim.texts
        assert _cmds(sim, ARM)[-1].fields["result"] == 0
        assert _cmds(sim, ARM)[-1].time_boot_ms >= 600
        assert _cmds(sim, TAKEOFF)[0].fields["params"][6] == pytest.approx(1.0)
        assert [c.fields["params"][1] for c in _cmds(sim, SET_MODE)][-1] == 9.0  # LAND
        assert sim.misaddressed == 0
        assert all(r.fields["target_component"] == 1 for r in sim.setpoints())
        assert not sim.armed and sim.mode == "land"
        assert not velocity_setpoints(sim)[-1].fields["velocity_ned"].any()


def test_px4_offboard_after_setpoints_stream_over_udp():
    with peer(autopilot="px4", transport="udp") as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            assert v.flavour.name == "px4"
            v.reset()
            assert sim.mode == "offboard" and sim.armed
            _, pos, _, _, _ = truth(sim)
            assert abs(pos[-1, 2] - 1.0) < 0.15
        offboard = [c for c in _cmds(sim, SET_MODE) if c.fields["params"][1] == 6.0]
        assert offboard[0].fields["result"] == 0  # accepted at the first try: stream was on
        before = [r for r in sim.setpoints() if r.time_boot_ms <= offboard[0].time_boot_ms]
        assert len(before) >= 5
        assert _cmds(sim, ARM)[0].time_boot_ms >= offboard[0].time_boot_ms
        land = _cmds(sim, SET_MODE)[-1].fields["params"][1:3]
        assert land == [4.0, 6.0]  # AUTO.LAND
        assert not sim.armed


def test_velocity_setpoints_rate_frame_signs_and_fixed_yaw():
    with peer(yaw_rad=0.3) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            v.reset()
            start = truth(sim)[1][-1]
            n0, tel0, t0 = len(sim.setpoints()), v.link.telemetry_count, time.monotonic()
            cmd = np.array([0.5, -0.4, 0.3])  # ENU: East, South, Up
            for _ in range(50):  # 2.5 s at 20 Hz
                v.command(cmd)
                state = v.step()
            wall = time.monotonic() - t0
            tel_rate = (v.link.telemetry_count - tel0) / wall
            moved = truth(sim)[1][-1] - start
            v.command([10.0, 10.0, -9.0])  # speed limits: 5 m/s horizontal, 3 m/s vertical
            np.testing.assert_allclose(v.commanded, [[5 / 2**0.5, 5 / 2**0.5, -3.0]])
            v.command([0.0, 0.0, 0.0])
        sent = [r for r in sim.setpoints()[n0:] if r.fields["velocity_ned"].any()]
        tb = np.array([r.time_boot_ms for r in sent]) / 1e3
        rate = (len(tb) - 1) / (tb[-1] - tb[0])
        assert 16.0 <= rate <= 24.0, rate  # 20 Hz +-20 % on the autopilot's clock
        assert 40.0 <= tel_rate <= 60.0, tel_rate  # LOCAL_POSITION_NED at 50 Hz
        # NED on the wire: (North, East, Down) = (-0.4, +0.5, -0.3).
        np.testing.assert_allclose(sent[-1].fields["velocity_ned"], [-0.4, 0.5, -0.3], atol=1e-6)
        assert all(r.fields["type_mask"] == TYPE_MASK_VELOCITY_YAW for r in sent)
        assert all(r.fields["yaw"] == pytest.approx(0.3) for r in sent)  # heading at take-off
        assert sim.yaw == pytest.approx(0.3)  # it did not turn to face its travel
        assert moved[0] > 0.5 and moved[1] < -0.4 and moved[2] > 0.3
        # The backend reports ENU too, with the same signs as the truth.
        assert state.position[0, 0] > 0.5 and state.position[0, 1] < -0.4
        assert state.position[0, 2] > 1.3
        assert state.velocity[0, 0] > 0.3 and state.velocity[0, 2] > 0.15


def test_telemetry_loss_commands_a_hold_within_the_timeout_and_lands():
    with peer() as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **FAST)
        with v, pytest.raises(SafetyStop, match="telemetry lost"):
            v.reset()
            for k in range(200):
                v.command([0.6, 0.0, 0.0])
                if k == 20:
                    sim.telemetry_paused = True
                    paused_ms = sim.time_boot_ms
                v.step()
        sp = velocity_setpoints(sim)
        at = next(
            i
            for i, r in enumerate(sp)
            if r.time_boot_ms > paused_ms and not r.fields["velocity_ned"].any()
        )
        delay = (sp[at].time_boot_ms - paused_ms) / 1e3
        assert 0.44 <= delay <= 0.5, delay  # the hold within the 0.5 s timeout of the loss
        # Every setpoint received after the hold, in the order of arrival: the peer stamps
        # arrivals with its 20 ms tick, so a setpoint sent just before the hold may share it
        # (and its stamp: found by position, not by equality, whose arrays are ambiguous).
        after = sp[at:]
        assert not any(r.fields["velocity_ned"].any() for r in after)
        assert _cmds(sim, SET_MODE)[-1].fields["params"][1] == 9.0 and not sim.armed


def test_a_moving_command_not_renewed_turns_into_a_position_hold_where_the_vehicle_is():
    with peer() as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            v.reset()
            for _ in range(5):
                v.command([0.8, 0.0, 0.0])
                v.step()
            last_ms = sim.time_boot_ms
            time.sleep(2.5)  # the program stalls: nobody calls step()
            window = [r for r in sim.setpoints() if r.time_boot_ms > last_ms]
            moving = [
                r.time_boot_ms - last_ms
                for r in velocity_setpoints(sim)
                if r.time_boot_ms > last_ms and r.fields["velocity_ned"].any()
            ]
            holds = [r for r in window if not r.fields["type_mask"] & 0b111]
            assert max(moving, default=0) <= 560  # command_timeout_s 0.5 (+ one slot)
            assert len(holds) >= 10 and holds[0].time_boot_ms - last_ms > max(moving, default=0)
            # One point, where the vehicle was when the hold began (NED on the wire) ...
            points = np.array([r.fields["position_ned"] for r in holds])
            assert np.ptp(points, axis=0).max() < 1e-6
            t, pos, _, _, _ = truth(sim)
            at = np.searchsorted(t, holds[0].time_boot_ms / 1e3)
            assert np.allclose(points[0][[1, 0]], pos[at, :2], atol=0.1)
            # ... that it brakes past and flies back to (a zero velocity would leave it where
            # it stopped, 0.25 m on).
            past = pos[at:, 0] - points[0][1]
            assert 0.1 < past.max() < 0.35 and abs(past[-1]) < 0.15
            v.command([0.0, 0.5, 0.0])  # the program is back: velocity again
            v.step()
            v.step()
            assert velocity_setpoints(sim)[-1].fields["velocity_ned"][0] == pytest.approx(0.5)


def test_geofence_breach_holds_then_lands():
    with peer() as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **{**FAST, "fence_xy_m": 1.0})
        with v, pytest.raises(SafetyStop, match="geofence breach"):
            v.reset()
            for _ in range(200):
                v.command([1.5, 0.0, 0.0])
                v.step()
        t, pos, _, modes, _ = truth(sim)
        home_x = pos[0, 0]
        assert pos[:, 0].max() - home_x < 1.0 + 1.5  # stopped within ~a second of travel
        assert "land" in modes and not sim.armed
        sp = velocity_setpoints(sim)
        assert not sp[-1].fields["velocity_ned"].any()


def test_a_breach_while_resting_on_zero_velocity_stops_the_flight_then():
    # PX4 SIH's soft z loop sank through the fence floor while the vehicle rested on zero
    # velocity between two runs; the stop came only at the next run's first step, 8 s later.
    # The peer's velocity loop creeps East after the position setpoints (1 m/s, tau 4 s):
    # resting on zero velocity it drifts past the 1 m fence before it drifts the rest's
    # three settle tolerances (1.5 m) from its point.
    opts = {**FAST, "fence_xy_m": 1.0, "rest": "velocity", "settle_tolerance_m": 0.5}
    with peer(rest_creep_mps=1.0, rest_creep_tau_s=4.0) as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **opts)
        with v, pytest.raises(SafetyStop, match="geofence breach at ENU \\(1.0"):
            v.reset()
        t, pos, _, modes, _ = truth(sim)
        assert "land" in modes and not sim.armed
        out = t[np.argmax(pos[:, 0] - pos[0, 0] > 1.0)]
        landing = t[modes.index("land")]
        assert 0.0 < landing - out < 0.2 + 0.5  # the hold before landing, and one poll


def test_a_range_finder_under_the_floor_stops_the_flight_whatever_the_estimate_says():
    # PX4 SIH's height estimate drifted 2.2 m above its truth over a 20 min flight, and a z
    # run ended on the ground with the estimate at 2.1 m. The peer's estimate climbs away from
    # its truth at 0.3 m/s from arming; holding 1.0 m on its estimate, the vehicle sinks.
    with peer(height_drift_mps=0.3, range_finder=True) as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **FAST)
        with v, pytest.raises(SafetyStop, match=r"range finder reads 0\.[34]\d m") as stop:
            v.reset()
            for _ in range(200):
                v.step()
        t, pos, _, modes, _ = truth(sim)
    said = float(str(stop.value).split("estimate says ")[1].split(" m")[0])
    assert said > 0.9  # the estimate's height: in the fence
    landing = t[modes.index("land")]
    # Stopped (three 10 Hz readings under 0.5 m, the hold before landing) at 0.3-0.5 m true.
    assert 0.3 < pos[np.searchsorted(t, landing), 2] < 0.5
    # Without a range finder the estimate alone is held: no stop; the vehicle sits on the
    # ground while its estimate climbs, "not at rest at the start point" (PX4 SIH's symptom).
    with peer(height_drift_mps=0.3) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            with pytest.raises(NotSettled):
                v.reset()
            _, pos, _, modes, _ = truth(sim)
            assert v.read().position[0, 2] > 2.0  # its estimate, in the fence
    assert pos[-1, 2] == 0.0 and "land" not in modes  # on the ground, before any landing
    # Turned off (range_floor=0: a mission's grips onto real bricks), the same: no stop.
    with peer(height_drift_mps=0.3, range_finder=True) as sim:
        with make_vehicle(f"mavlink:{sim.url}?range_floor=0", **FAST) as v:
            with pytest.raises(NotSettled):
                v.reset()
            _, pos, _, modes, _ = truth(sim)
    assert pos[-1, 2] == 0.0 and "land" not in modes


def test_a_breach_between_two_runs_is_not_forgotten_by_the_next_reset():
    with peer() as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **{**FAST, "fence_xy_m": 1.0})
        with v:
            v.reset()
            state = v.step()
            while state.position[0, 0] < 0.8:
                v.command([1.0, 0.0, 0.0])
                state = v.step()
            time.sleep(0.4)  # the run has ended: on past the fence before the next reset
            assert v.link.fence_breach is not None
            with pytest.raises(SafetyStop, match="geofence breach"):
                v.reset()
        assert not sim.armed


class _Boom(RuntimeError):
    pass


@pytest.mark.parametrize("how", ["ctrl-c", "exception"])
def test_interrupt_or_exception_mid_run_sends_zero_then_lands(how):
    import signal

    # Python's own Ctrl-C handler, even where the runner was started with SIGINT ignored
    # (a shell's background job): the test sends a real SIGINT.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _fly_and_stop(how)
    finally:
        signal.signal(signal.SIGINT, previous)


def _fly_and_stop(how: str) -> None:
    import os
    import signal
    import threading

    with peer() as sim:
        v = make_vehicle(f"mavlink:{sim.url}", **FAST)
        expected = KeyboardInterrupt if how == "ctrl-c" else _Boom
        with pytest.raises(expected):
            with v:
                v.reset()
                if how == "ctrl-c":
                    threading.Timer(0.8, os.kill, (os.getpid(), signal.SIGINT)).start()
                t_end = time.monotonic() + 5.0
                k = 0
                while time.monotonic() < t_end:
                    v.command([0.8, 0.0, 0.0])
                    v.step()
                    k += 1
                    if how == "exception" and k == 16:
                        raise _Boom("controller failed")
        sp = velocity_setpoints(sim)
        moving = [i for i, r in enumerate(sp) if r.fields["velocity_ned"].any()]
        assert moving, "the run had started"
        last_moving = moving[-1]
        assert all(not r.fields["velocity_ned"].any() for r in sp[last_moving + 1 :])
        first_zero = sp[last_moving + 1]
        land = [c for c in _cmds(sim, SET_MODE) if c.fields["params"][1] == 9.0]
        assert land and land[0].time_boot_ms >= first_zero.time_boot_ms + 200  # hold, then land
        assert first_zero.time_boot_ms - sp[last_moving].time_boot_ms <= 100
        assert not sim.armed


def test_signed_link_flies(monkeypatch):
    key = key_from_text("correct horse battery staple")  # a passphrase: SHA-256 of it
    monkeypatch.setenv("COTSUAV_TEST_KEY", "correct horse battery staple")
    with peer(signing_key=key) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST, signing_key_env="COTSUAV_TEST_KEY") as v:
            assert v.link.signed
            v.reset()
            for _ in range(5):
                v.command([0.3, 0, 0])
                v.step()
        assert sim.rejected == 0 and sim.conn.mav.signing.goodsig_count > 20
        assert _cmds(sim, ARM)[0].fields["result"] == 0 and not sim.armed


@pytest.mark.parametrize(
    "peer_key, our_key, message",
    [
        ("right", None, "does not acknowledge"),  # our commands unsigned: rejected
        ("right", "wrong", "signature"),  # wrong key both ways
        (None, "right", "signature"),  # an unsigned autopilot is not trusted either
    ],
)
def test_unsigned_or_wrong_key_commands_are_rejected(tmp_path, peer_key, our_key, message):
    keys = {"right": key_from_text("a" * 64), "wrong": key_from_text("b" * 64), None: None}
    opts = {**FAST, "connect_timeout_s": 1.0, "signing_key_env": "COTSUAV_TEST_KEY_UNSET"}
    if our_key is not None:
        path = tmp_path / "key.txt"
        path.write_text(keys[our_key].hex())
        opts["signing_key_file"] = str(path)
    with peer(signing_key=keys[peer_key]) as sim:
        with pytest.raises(VehicleError, match=message):
            make_vehicle(f"mavlink:{sim.url}", **opts)
        if peer_key is not None:
            assert sim.rejected > 0
        assert not sim.commands() or all(c.fields["command"] == INTERVAL for c in sim.commands())
        assert not sim.armed and not sim.setpoints()


def test_campaign_over_the_speed_limit_is_refused_before_take_off():
    from cotsuav.experiments import Campaign, acquire

    camp = Campaign(axes=("x",), omegas=(2.0,), sine_amplitudes_xy=(1.0,), step_heights_xy=(1.0,))
    with peer() as sim:
        name = f"mavlink:{sim.url}?max_speed_xy_mps=0.5"
        with pytest.raises(ConfigError, match="exceeds the vehicle's speed limit 0.5"):
            acquire(camp, vehicle=name, **FAST)
        assert not _cmds(sim, ARM)


def test_options_and_names():
    from cotsuav.vehicles.mavlink import parse_vehicle_name

    url, opts = parse_vehicle_name(
        "mavlink:tcp:127.0.0.1:5760?altitude_m=3&fence_xy_m=5&fixed_yaw=no"
    )
    assert url == "tcp:127.0.0.1:5760"
    assert opts == {"altitude_m": 3.0, "fence_xy_m": 5.0, "fixed_yaw": False}
    assert parse_vehicle_name("mavlink:/dev/ttyUSB0,57600") == ("/dev/ttyUSB0,57600", {})
    with pytest.raises(ConfigError, match="unknown option 'altitude'"):
        parse_vehicle_name("mavlink:tcp:127.0.0.1:5760?altitude=3")
    with pytest.raises(ConfigError, match="rate_hz"):
        MavlinkOptions(rate_hz=60.0)
    with pytest.raises(ConfigError, match="cannot read the signing key"):
        MavlinkOptions(signing_key_file="/nonexistent/key").signing_key()
    assert key_from_text("00" * 32) == bytes(32)
    assert len(key_from_text("passphrase")) == 32 and key_from_text("x") != key_from_text("y")
    assert MavlinkVehicle.realtime


def test_no_autopilot_listening_is_a_one_line_error():
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(VehicleError, match="cannot connect"):
        make_vehicle(f"mavlink:tcp:127.0.0.1:{port}", connect_timeout_s=0.5)


def test_clock_offset_is_the_lower_envelope_and_restarts_when_the_autopilot_falls_behind():
    from cotsuav.vehicles.mavlink.clock import CREEP_S, RESET_S, ClockOffset

    rng = np.random.default_rng(4)
    clock = ClockOffset()
    boot = np.arange(200) * 0.02  # autopilot stamps (s)
    delay = 0.003 + rng.exponential(0.01, boot.size)  # the link's delay, never negative
    restarts = [clock.update(100.0 + b + d, b) for b, d in zip(boot, delay, strict=True)]
    assert not any(restarts)
    # within the least delay seen, plus the creep since it was seen
    assert 100.0 + delay.min() <= clock.value <= 100.0 + delay.min() + boot.size * CREEP_S
    # the autopilot's clock falls behind by more than RESET_S (a paused simulator)
    assert clock.update(100.0 + 5.0 + 2 * RESET_S, 4.0) and clock.value == pytest.approx(
        100.0 + 1.0 + 2 * RESET_S
    )
    clock.reset()
    assert clock.value is None and not clock.update(7.0, 1.0) and clock.value == 6.0


def _fly_clock(speed: float, seconds: float, delay, pause_at_s: float | None = None):
    """Feed a ClockOffset an autopilot at ``speed`` times real time sending every 20 ms of
    its clock, each sample delayed by ``delay(t)`` (s, t local since start); return the
    estimate's error (s) against the true offset plus the link's least delay (3 ms) at every
    sample, the autopilot times, the restarts and the estimator."""
    from cotsuav.vehicles.mavlink.clock import ClockOffset

    clock = ClockOffset()
    boot = np.arange(int(seconds / 0.02)) * 0.02
    sent = 100.0 + boot / speed  # the local time each sample left the autopilot
    if pause_at_s is not None:
        sent[boot >= pause_at_s] += 1.0  # paused for 1 s of ours
    received = sent + delay(sent - 100.0)
    errors, restarts = [], []
    for r, b, s in zip(received, boot, sent, strict=True):
        restarts.append(clock.update(r, b))
        errors.append(clock.value - (s - b) - 0.003)
    return np.array(errors), boot, restarts, clock


@pytest.mark.parametrize("speed", [0.969, 0.9])
def test_clock_offset_follows_an_autopilot_that_runs_slower_than_real_time(speed):
    # PX4 SIH ran at 0.969 of real time: the offset grows 31 ms each second, and an estimate
    # that lags it stamps every command late by as much (up to the 0.25 s of a restart)
    rng = np.random.default_rng(5)
    errors, boot, restarts, clock = _fly_clock(
        speed, 60.0, lambda t: 0.003 + rng.exponential(0.01, t.size)
    )
    settled = boot >= 12.0  # the rate is taken from five 1-s windows on, restarts aside
    assert np.abs(errors[settled]).max() < 0.015  # over 20 seeds: at most 13 ms
    assert clock.rate == pytest.approx(1 - speed, rel=0.02)
    assert sum(restarts) <= 2  # the old estimator restarted every 0.25 / (1 - speed) s


def test_clock_offset_takes_no_rate_from_a_link_delayed_in_bursts():
    # A loaded machine: now and then the link's least delay rises by up to 0.2 s for up to
    # 3 s. The autopilot runs at real time; no rate may be read into the bursts, so the
    # estimate may sit no higher than the envelope alone (no rate) on the same samples.
    from cotsuav.vehicles.mavlink.clock import CREEP_S

    rng = np.random.default_rng(7)
    t = np.arange(3000) * 0.02  # 60 s; at real time local and autopilot times advance alike
    d = 0.003 + rng.exponential(0.01, t.size)
    start = 0.0
    while start < t[-1]:
        start += rng.uniform(1.0, 6.0)
        span, height = rng.uniform(0.5, 3.0), rng.uniform(0.02, 0.2)
        burst = (t >= start) & (t < start + span)
        d[burst] += height * np.sin(np.pi * (t[burst] - start) / span)

    errors, boot, restarts, clock = _fly_clock(1.0, 60.0, lambda _: d)
    assert not any(restarts) and clock.rate < 0.005
    assert errors.min() >= -1e-9  # never below: no sample arrives before it is stamped
    envelope = [d[0]]  # the envelope alone: each sample's delay, or the last plus the creep
    for delay in d[1:]:
        envelope.append(min(delay, envelope[-1] + CREEP_S))
    # a rate under 5 ms/s, carried for the ~0.4 s between least delayed samples, adds < 2 ms
    assert np.max(errors - (np.array(envelope) - 0.003)) < 0.002


def test_clock_offset_restarts_once_when_a_slow_autopilot_pauses():
    rng = np.random.default_rng(8)
    errors, boot, restarts, clock = _fly_clock(
        0.969, 40.0, lambda t: 0.003 + rng.exponential(0.01, t.size), pause_at_s=20.0
    )
    assert [b for b, r in zip(boot, restarts, strict=True) if r] == [20.0]
    assert np.abs(errors[boot >= 27.0]).max() < 0.01  # the rate is taken again 5 s on


def test_integer_parameters_travel_as_their_bits_to_px4_and_as_values_to_ardupilot():
    from cotsuav.vehicles.mavlink.commands import decode_param, encode_param
    from cotsuav.vehicles.mavlink.wire import mav

    int32, uint8, real = (
        mav.MAV_PARAM_TYPE_INT32,
        mav.MAV_PARAM_TYPE_UINT8,
        mav.MAV_PARAM_TYPE_REAL32,
    )
    # PX4 (bytewise): EKF2_RNG_CTRL=1 goes as the float whose bits are the int32 1.
    assert encode_param(1, int32, bytewise=True) == pytest.approx(1.401298464324817e-45, rel=1e-6)
    assert encode_param(0, int32, bytewise=True) == 0.0
    for v, kind in ((1, int32), (-1, int32), (7, int32), (250, uint8), (123456, int32)):
        assert decode_param(encode_param(v, kind, True), kind, True) == v
    assert decode_param(encode_param(2.53, real, True), real, True) == pytest.approx(2.53)
    # ArduPilot (cast): the value itself, whatever the type.
    assert encode_param(7, int32, bytewise=False) == 7.0
    assert decode_param(7.0, int32, bytewise=False) == 7.0
