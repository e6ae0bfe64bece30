"""Experiments flown over MAVLink land in the dataset schema with the autopilot's time base:
every telemetry sample, the command in force at each, holes flown again."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from cotsuav.dataset import iter_runs, validate_dataset
from cotsuav.experiments import Campaign, Experiment, acquire, fly_timed
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.mavlink.options import MavlinkOptions

from .mavlink_peer import FAST, peer, telemetry_holes, velocity_setpoints

TELEMETRY_HZ = 50.0

SMALL = Campaign(
    axes=("y",),
    omegas=(4.0,),
    sine_amplitudes_xy=(0.5,),
    step_heights_xy=(0.5,),
    settle_s=0.5,
    periods=2,
    min_sine_s=3.2,
    step_at_s=0.5,
    step_hold_s=2.5,
)


def test_acquire_over_mavlink_records_every_telemetry_sample_in_one_flight():
    with peer() as sim:
        df = acquire(SMALL, vehicle=f"mavlink:{sim.url}", **FAST)
        arms = [c for c in sim.commands() if c.fields["command"] == 400 and c.fields["params"][0]]
        assert len(arms) == 1  # one take-off for the whole campaign
        assert not sim.armed  # landed at the end
    df = validate_dataset(df, "mavlink")  # what identify / validate read
    runs = {r.kind: r for r in iter_runs(df)}
    assert set(runs) == {"sine", "step"}
    for e in SMALL.experiments():
        r = runs[e.kind]
        assert r.t[0] == 0.0
        # The simulated autopilot stamps telemetry every 20 ms: the recorded times are its
        # time_boot_ms (not a local clock, which would not fall on that grid), every one.
        np.testing.assert_allclose(np.round(r.t / 0.02), r.t / 0.02, atol=1e-6)
        expected = e.duration_s * TELEMETRY_HZ + 1
        assert abs(len(r.t) - expected) <= 0.03 * expected, (len(r.t), expected)
        assert abs(np.median(np.diff(r.t)) - 1 / TELEMETRY_HZ) <= 0.1 / TELEMETRY_HZ
    sine = runs["sine"]
    # A zero-order hold of the commands sent at 20 Hz slots, each computed at the newest
    # sample before its slot: every recorded command is 0.5 sin(4 tau) for a sample time tau
    # at most ~2 slots before the sample; in the run's first 0.3 s up to 0.3 s before it, for a
    # loaded machine can hold the first slots back (0.14 s seen with the MAVLink test files
    # alone under pytest -n 2).
    lags = np.arange(0, 16) * 0.02
    match = np.abs(sine.cmd[:, None] - 0.5 * np.sin(4.0 * (sine.t[:, None] - lags))) < 1e-9
    assert match.any(axis=1).all()  # (before the run's first command: 0 = 0.5 sin(0))
    # After 0.3 s within ~2 slots (6 samples), but for the few a loaded host holds back (one
    # clean-clone CI run beside the SITL tests: some later than that): at most 5 % of them.
    late = ~match[:, :7].any(axis=1)[sine.t >= 0.3]
    assert late.mean() <= 0.05, (late.sum(), late.size)
    assert np.mean(sine.cmd[1:] != sine.cmd[:-1]) == pytest.approx(20 / 50, abs=0.06)
    step = runs["step"]
    # One switch from 0 to 0.5, at the step's time or after it by at most 0.3 s (the same
    # allowance for a loaded machine as the sine's first slots: 0.12 s seen under CI load).
    onset = int(np.argmax(step.cmd == 0.5))
    assert np.all(step.cmd[:onset] == 0.0) and np.all(step.cmd[onset:] == 0.5)
    assert 0.5 <= step.t[onset] <= 0.5 + 0.3
    # The built-in stabilizer's steady gain is about 1.16 on y (North): the velocity read back
    # in ENU reaches it with the right sign.
    tail = step.vel[step.t > 2.2]
    assert 0.45 < tail.mean() < 0.7


def test_the_command_in_force_at_each_sample_is_the_last_one_sent_before_it():
    e = Experiment("x-step", "step", "x", 0.5, float("nan"), 2.0, step_at_s=0.7)
    with peer() as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            run = fly_timed(v, e)
            t0_ms = v._t0_ms
        got = [(r.time_boot_ms, r.fields["velocity_ned"][1]) for r in velocity_setpoints(sim)]
    tb = t0_ms + np.round(run.t * 1e3)
    arrived = np.array([g[0] for g in got])
    east = np.array([g[1] for g in got])
    onset = int(np.argmax(run.cmd == 0.5))
    first = arrived[np.argmax((east == 0.5) & (arrived >= t0_ms))]
    # The first sample carrying the step is the first one at or after the step's setpoint
    # reached the autopilot (peer clock: 20 ms ticks; the send time is estimated from the
    # telemetry, so it may precede the arrival by a few ms).
    assert -5 <= tb[onset] - first <= 20 + 20 + 5
    assert np.all(run.cmd[:onset] == 0.0) and np.all(run.cmd[onset:] == 0.5)
    # The step goes out at the first slot after 0.7 s (one 50 ms slot, a 20 ms tick each way);
    # a loaded machine can hold the main loop back, as in the campaign test above (0.3 s).
    assert 0.7 <= run.t[onset] <= 0.7 + 0.3
    # Every sample: the velocity of the last setpoint the autopilot had received, except at
    # a sample on the very tick a setpoint arrived (its arrival is stamped with the tick).
    k = np.searchsorted(arrived, tb, side="right") - 1
    near = np.min(np.abs(tb[:, None] - arrived[None, :]), axis=1) <= 5
    assert np.all((run.cmd == east[k]) | near)
    assert near.mean() < 0.6  # the check above is not empty


def _edges(t: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    return t[np.flatnonzero(np.diff(cmd) != 0) + 1]


def test_px4s_commands_are_timed_by_its_echo_where_its_clock_wanders():
    # PX4 SIH's clock ran at 0.85-0.97 of real time, not steadily, and the clock estimate
    # stamped its setpoints up to 0.18 s late; PX4's echo of the setpoint its position
    # controller used (POSITION_TARGET_LOCAL_NED) is on its own clock. The peer's clock here
    # runs at 1 and 0.7 of real time in turn, 1.5 s each.
    e = Experiment("x-step", "step", "x", 0.5, float("nan"), 4.0, step_at_s=0.7, back_at_s=2.4)
    with peer(autopilot="px4", clock_rates=(1.0, 0.7), clock_rate_period_s=1.5) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            assert v.echoes_commands
            run = fly_timed(v, e)
            t0_ms = v._t0_ms
            samples, sent, _ = v.link.recorded_since(t0_ms)
        got = [(r.time_boot_ms, r.fields["velocity_ned"][1]) for r in velocity_setpoints(sim)]
    tb = t0_ms + np.round(run.t * 1e3)
    # What the autopilot had: a setpoint handled on a tick is used from the next tick on.
    arrived = np.array([g[0] for g in got])
    east = np.array([g[1] for g in got])
    k = np.searchsorted(arrived, tb, side="left") - 1
    truth = np.where(k >= 0, east[np.maximum(k, 0)], 0.0)
    assert len(_edges(run.t, truth)) == 2  # the step and its reversal
    np.testing.assert_array_equal(run.cmd, truth)  # every sample, edges included
    # The sent setpoints on the clock estimate (what ArduPilot's runs are timed by) put at
    # least one of the two edges two ticks or more off here: the echo is what holds them.
    off = np.abs(_edges(run.t, _by_sent_stamps(sent, tb)) - _edges(run.t, truth))
    assert off.max() >= 0.04, off


def _by_sent_stamps(sent: list, tb: np.ndarray) -> np.ndarray:
    """The East command in force at each sample (ms) by the setpoints sent, on the clock
    estimate."""
    sent_t = np.array([s[0] for s in sent])
    j = np.searchsorted(sent_t, tb / 1e3, side="right") - 1
    return np.where(j >= 0, np.array([s[1][1] for s in sent])[np.maximum(j, 0)], 0.0)


@pytest.mark.parametrize("lost", ["refused", "paused"])
def test_without_px4s_echo_the_commands_fall_back_to_the_sent_stamps_and_say_so(lost):
    e = Experiment("x-step", "step", "x", 0.5, float("nan"), 2.0, step_at_s=0.5, back_at_s=1.4)
    with peer(autopilot="px4", echoes_setpoints=lost != "refused") as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            assert v.echoes_commands == (lost != "refused")
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                fly_timed(v, e)
                sim.echo_paused = lost == "paused"  # from the second run on
                run = fly_timed(v, e)
                _, sent, _ = v.link.recorded_since(v._t0_ms)
                tb = v._t0_ms + np.round(run.t * 1e3)
                fly_timed(v, e)
    texts = [str(w.message) for w in caught if "timed by the setpoints sent" in str(w.message)]
    if lost == "refused":  # said once, for the flight
        assert len(texts) == 1 and "did not echo its setpoint (result 3)" in texts[0], texts
    else:  # said for each run the echo did not cover, with how long it was missing
        assert len(texts) == 2 and all("its echo of the setpoint has a gap of" in t for t in texts)
        gap = float(texts[0].split("a gap of ")[1].split(" s")[0])
        assert gap >= e.duration_s, texts
    assert len(_edges(run.t, run.cmd)) == 2
    np.testing.assert_array_equal(run.cmd, _by_sent_stamps(sent, tb))


def _ids(df) -> list[str]:
    return list(dict.fromkeys(df["run"]))


def test_a_run_with_a_hole_in_its_telemetry_is_flown_again():
    notes: list[str] = []
    with peer() as sim, telemetry_holes(sim, count=1) as holes:
        df = acquire(SMALL, vehicle=f"mavlink:{sim.url}", note=notes.append, **FAST)
    assert len(holes) == 1
    assert len(notes) == 1 and "gap of" in notes[0] and "retry 1 of 2" in notes[0], notes
    assert "y-sine-w00-a0.5" in notes[0]
    df = validate_dataset(df, "mavlink")
    assert _ids(df) == [e.run for e in SMALL.experiments()]
    for r in iter_runs(df):
        assert np.diff(r.t).max() <= 0.02 + 1e-9  # the run kept is the one without the hole


def test_a_run_still_bad_after_two_retries_is_left_out_and_named():
    with peer() as sim, telemetry_holes(sim, count=3) as holes:
        with pytest.warns(RuntimeWarning) as caught:
            df = acquire(SMALL, vehicle=f"mavlink:{sim.url}", **FAST)
    assert len(holes) == 3
    texts = [str(w.message) for w in caught]
    assert sum("flying it again" in t for t in texts) == 2, texts
    assert any("'y-sine-w00-a0.5' left out after 3 attempts" in t for t in texts), texts
    assert any("1 of 2 runs left out: y-sine-w00-a0.5" in t for t in texts), texts
    df = validate_dataset(df, "mavlink")  # the file identify reads passes the checks
    assert _ids(df) == ["y-step-0.5"]


@pytest.mark.parametrize("quick", [False, True])
def test_the_autopilot_campaign_stays_well_inside_the_fence_and_speed_limits(quick):
    o = MavlinkOptions()  # the backend's default limits
    camp = Campaign.for_autopilot(quick=quick)
    exps = camp.experiments()
    assert {e.axis for e in exps} == {"x", "y", "z"}
    sines = [e for e in exps if e.kind == "sine"]
    for axis in "xyz":
        w = sorted({e.omega for e in sines if e.axis == axis})
        top = 8.0 if quick else 15.0  # quick: no higher than an autopilot leaves linear
        assert w[0] == pytest.approx(0.4) and w[-1] == pytest.approx(top) and len(w) >= 6
        amps = {e.amplitude for e in sines if e.axis == axis}
        assert len(amps) == 2  # two amplitudes: the LTI gate sees a limiter
    for e in exps:
        limit = o.max_speed_z_mps if e.axis == "z" else o.max_speed_xy_mps
        t = np.arange(0.0, e.duration_s, 1e-3)
        u = e.command(t)
        # below the backend's clip, with room for the off-axis hold (0.5 m/s at most):
        # the x/y steps' largest 4.5 m/s with 0.5 m/s across is 4.53 m/s of 5; z's reversal
        # climbs at 2.5 m/s of 3 (the off-axis hold is horizontal)
        reversal = bool(e.stairs)
        top = 0.6 if e.axis == "z" and not reversal else 0.9
        assert np.abs(u).max() <= top * limit
        if e.axis != "z":
            assert np.hypot(np.abs(u).max(), 0.5) < limit
        # the path of a unit-gain vehicle, integrated from the run's start point
        path = e.start_m[e.axis_index] + np.concatenate([[0.0], np.cumsum(u[1:] * 1e-3)])
        if e.axis == "z":  # the 1.5 m/s step's 6 m up, the reversal's 5.85: 1.5 m of
            margin = (1.5, 2.0)  # margin below, 2 above
            assert path.min() >= o.min_height_m + margin[0] - 1e-9  # (rounding of the sum)
            assert path.max() <= o.fence_height_m - margin[1] + 1e-9
        else:
            assert np.abs(path).max() <= 0.75 * o.fence_xy_m + 1e-9, e.run
        if e.kind == "step":  # out and back: it ends near where it started
            assert abs(path[-1] - path[0]) <= 0.05 * e.travel_m()
    minutes = camp.flight_time_s() / 60
    runs_and_rests = minutes + len(exps) * 10 / 60  # ~10 s to return and rest before a run
    if quick:
        assert 6 <= minutes <= 16 and runs_and_rests <= 25
    else:
        assert 20 <= minutes <= 32 and runs_and_rests <= 45


@pytest.mark.parametrize("quick", [False, True])
def test_the_autopilot_campaigns_z_reversal_asks_for_the_largest_change_and_settles(quick):
    from scipy.signal import lfilter

    from cotsuav.dataset import Run, check_run
    from cotsuav.kinematics import shape_series

    exps = Campaign.for_autopilot(quick=quick).experiments()
    (rev,) = [e for e in exps if e.stairs]
    assert rev.run == "z-stairs-2.5-back-1.5" and rev.axis == "z"
    dt = 0.02
    t = np.arange(0.0, rev.duration_s, dt)
    u = rev.command(t)
    assert u.max() == 2.5 and u.min() == -1.5
    steps_z = [e for e in exps if e.axis == "z" and e.kind == "step" and e is not rev]
    assert np.ptp(u) / max(2 * e.amplitude for e in steps_z) == pytest.approx(4 / 3)  # 4 vs 3
    # its climb in stairs: no jump up asks a vehicle without a shaper for more thrust than the
    # campaign's largest z step (about: 1.1 x) does
    assert np.diff(u).max() <= 1.1 * max(e.amplitude for e in steps_z) + 1e-9
    # Through the z shaping of ArduCopter at its PSC_JERK_Z floor of 5 m/s^3 and WPNAV_ACCEL_Z
    # 50-500 (the limiter the model fits), and a 0.3 s lag, acquire keeps it: at 50-100 its way
    # up does not reach 2.5 m/s in its hold and its way down only just settles. Where the
    # symmetric steps leave a limit unreached (3.5 and above) it reaches it, or asks 1.15 x as
    # much (1.35 x with the 1.25 m/s steps before: the 1.5 m/s one's 3 m/s reversal asks more).
    (largest,) = [e for e in exps if e.axis == "z" and e.kind == "step" and e.amplitude == 1.5]
    for accel in (0.5, 0.8, 1.0, 2.0, 3.5, 4.5, 5.0):
        peaks = []
        for e in (rev, largest):
            ref = shape_series(e.command(t), dt, np.array(accel), np.array(5.0))
            peaks.append(np.abs(np.diff(ref)).max() / dt)
        k = dt / (0.3 + dt)
        vel = lfilter([k], [1.0, k - 1.0], shape_series(u, dt, np.array(accel), np.array(5.0)))
        check_run(Run(rev.run, "step", "z", rev.amplitude, np.nan, t, u, vel), "test")
        if accel <= 2.0:
            assert peaks == pytest.approx([accel, accel], rel=0.01)
        else:
            assert peaks[1] < 0.9 * accel
            assert peaks[0] >= min(0.999 * accel, 1.15 * peaks[1])


def test_acquire_on_a_session_vehicle_flies_the_autopilot_campaign(monkeypatch, tmp_path):
    import cotsuav.stages.identification as stages

    seen = {}

    def fake(campaign, vehicle, **kw):
        seen[vehicle] = campaign
        kw["on_run"](0, 1, "r")
        kw["note"]("a note")
        return SMALL_FRAME

    SMALL_FRAME = _small_frame()
    monkeypatch.setattr(stages, "acquire", fake)
    from typer.testing import CliRunner

    from cotsuav.cli import app

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = CliRunner().invoke(
            app, ["acquire", "--out", str(tmp_path / "d.csv"), "--vehicle", "mavlink:tcp:h:1"]
        )
        assert res.exit_code == 0, res.output
        assert "note: a note" in res.output
        res = CliRunner().invoke(
            app, ["acquire", "--out", str(tmp_path / "q.csv"), "--quick", "--vehicle", "builtin"]
        )
        assert res.exit_code == 0, res.output
    assert seen["mavlink:tcp:h:1"] == Campaign.for_autopilot()
    assert seen["builtin"] == Campaign.quick()


def _small_frame():
    from cotsuav.experiments import fly_batch

    with make_vehicle("builtin", n=2, seed=0) as v:
        from cotsuav.dataset import runs_to_frame

        return runs_to_frame(fly_batch(v, SMALL.experiments()))


def test_a_geofence_breach_ends_the_flight_and_keeps_the_runs_flown_before_it():
    # SMALL's 0.5 m/s step out for 2.5 s travels about 1.1 m: past a 0.6 m fence. Its sine
    # (0.12 m) was flown before; the step is not kept, and the note says why and what was not
    # flown.
    notes: list[str] = []
    with peer() as sim:
        options = {**FAST, "fence_xy_m": 0.6}
        df = acquire(SMALL, vehicle=f"mavlink:{sim.url}", note=notes.append, **options)
        assert not sim.armed  # held, then landed
    runs = [r.run for r in iter_runs(validate_dataset(df, "mavlink"))]
    assert runs == [e.run for e in SMALL.experiments() if e.kind == "sine"]
    step = next(e.run for e in SMALL.experiments() if e.kind == "step")
    stop = [n for n in notes if "geofence breach" in n]
    assert len(stop) == 1 and f"1 of 2 runs not flown ({step})" in stop[0], notes


def test_a_breach_on_the_first_run_is_the_error_itself():
    from cotsuav.errors import SafetyStop

    steps_only = dataclasses.replace(SMALL, omegas=())
    with peer() as sim, pytest.raises(SafetyStop, match="geofence breach"):
        acquire(steps_only, vehicle=f"mavlink:{sim.url}", **{**FAST, "fence_xy_m": 0.6})


def test_a_campaign_that_leaves_the_fence_is_refused_before_it_flies():
    # Centred 1 m up, SMALL's step travels 1.25 m along y: -0.62 to +0.62 m, past a 0.6 m
    # fence. Refused in one line before the take-off; inside a 1.2 m fence it flies (its
    # nominal travel is checked: at 0.7 m the hold that flew it to -0.62 m swung to -0.70).
    from cotsuav.errors import ConfigError

    centred = dataclasses.replace(SMALL, start_height_m=1.0)
    with peer() as sim:
        with pytest.raises(ConfigError, match=r"run y-step-0.5: .*0.62.*fence_xy_m"):
            acquire(centred, vehicle=f"mavlink:{sim.url}", **{**FAST, "fence_xy_m": 0.6})
        arms = [c for c in sim.commands() if c.fields["command"] == 400 and c.fields["params"][0]]
        assert not arms  # nothing flew
    with peer() as sim:
        df = acquire(centred, vehicle=f"mavlink:{sim.url}", **{**FAST, "fence_xy_m": 1.2})
    assert len(set(df["run"])) == 2
