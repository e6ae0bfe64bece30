"""Import the onboard logs of real flights: ArduCopter SITL (instance 9) and PX4 SIH
(instance 0), each flown once per module by the project's own vehicle (its launcher starts
and stops the simulator by pid), on x (East): a pulse, a step from rest, a step from a non-zero
velocity, its release, and a sine; then a climbing pulse on z (Up), whose sign each log keeps
in its own frame (ArduCopter's GUIP is North-East-Up, its PSC North-East-Down); then a step on
x that ends in a position hold, as every campaign run does (a hold reads as a zero command in
both logs, and is none). Skipped, with the reason, without a binary."""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from cotsuav.dataset import iter_runs
from cotsuav.errors import SafetyStop
from cotsuav.logs import import_log, read_series
from cotsuav.logs.segmentation import segment
from cotsuav.vehicles import make_vehicle

from .sitl_common import needs_arducopter, needs_px4, px4_name, sitl_name

PULSE, STEP0, STEP1, SINE_A, SINE_W = 1.0, 0.6, 1.4, 0.8, 1.2
#: (start s, end s, command) on x, ENU m/s; the sine from SINE_AT for 2.2 periods.
LEVELS = ((1.0, 4.0, PULSE), (7.0, 11.0, STEP0), (11.0, 14.0, STEP1))
SINE_AT = 17.0
SINE_END_S = SINE_AT + 2.2 * 2 * np.pi / SINE_W
#: The climbing pulse on z (m/s, ENU up), from 1 s after the sine, 2.5 s long: 2 m of climb.
Z_PULSE, Z_AT, Z_HOLD_S = 0.8, SINE_END_S + 1.0, 2.5
#: The x step into a position hold (m/s), from 1.5 s after the z pulse, 2 s long; the hold
#: then lasts HOLD_S (s of vehicle time).
HELD_STEP, HELD_AT, HELD_FOR_S, HOLD_S = 1.2, Z_AT + Z_HOLD_S + 1.5, 2.0, 3.0
END_S = HELD_AT + HELD_FOR_S


#: A short flight: low (2 m), 1 s of rest before the schedule, 0.5 s of hold before landing.
QUICK = {"altitude_m": 2.0, "settle_s": 1.0, "hold_before_land_s": 0.5}


def command(t: float) -> float:
    """The flown schedule on x (see module docstring)."""
    for t0, t1, v in LEVELS:
        if t0 <= t < t1:
            return v
    if SINE_AT <= t < SINE_END_S:
        return SINE_A * float(np.sin(SINE_W * (t - SINE_AT)))
    return HELD_STEP if HELD_AT <= t else 0.0


def command_z(t: float) -> float:
    """The flown schedule on z: the climbing pulse."""
    return Z_PULSE if Z_AT <= t < Z_AT + Z_HOLD_S else 0.0


class Flight(NamedTuple):
    """A flown schedule: its onboard log, the wall time of the whole flight (s), and how long
    the pulse was commanded for (s, vehicle time, from its first sent setpoint to the first
    sent after it): on a loaded machine a control step can take longer than its period, so the
    pulse as sent can be shorter than the schedule's 3 s, and the log must show it as sent."""

    path: Path
    wall_s: float
    pulse_s: float


#: A flight is flown again, once, where the host stalled it: a safety stop, or the longest
#: gap between two setpoints sent above this (s, vehicle time; 0.1-0.2 s when undisturbed).
#: One clean-clone CI run lost both log flights at once: PX4 SIH sank to the fence's 0.5 m
#: floor from 2 m (its offboard-loss failsafe), and ArduCopter's log held no sine.
STALL_S = 1.0


def fly(name: str, folder: Path) -> Flight:
    """Fly the schedule on vehicle ``name``, keep its logs in ``folder`` (module docstring);
    flown again once where the host stalled the first flight (:data:`STALL_S`)."""
    for attempt in (1, 2):
        sub = folder / f"flight{attempt}"
        try:
            flight, gap = _fly_once(name, sub)
        except SafetyStop as exc:
            if attempt == 2:
                raise
            print(f"flown again: {exc}")
            continue
        if gap <= STALL_S or attempt == 2:
            return flight
        print(f"flown again: {gap:.2f} s between two setpoints sent")
    raise AssertionError("unreachable")


def _fly_once(name: str, folder: Path) -> tuple[Flight, float]:
    """One flight of the schedule, and the longest gap between two setpoints sent (s)."""
    started = time.monotonic()
    sent: list[tuple[float, float]] = []
    with make_vehicle(name, keep_logs=str(folder)) as v:
        state = v.reset()
        t0 = state.t
        while (tk := state.t - t0) <= END_S:
            sent.append((tk, command(tk)))
            v.command(np.array([sent[-1][1], 0.0, command_z(tk)]))
            state = v.step()
        v.hold()  # where it is, as a campaign's runner does after every run
        while v.read().t - t0 < END_S + HOLD_S:
            time.sleep(0.02)
    logs = sorted(folder.iterdir())
    assert len(logs) == 1, logs
    t, cmd = np.array(sent).T
    on = np.flatnonzero(cmd == PULSE)
    flight = Flight(logs[0], time.monotonic() - started, float(t[on[-1] + 1] - t[on[0]]))
    print(f"{name}: longest gap between setpoints {np.max(np.diff(t)):.2f} s")
    return flight, float(np.max(np.diff(t)))


@pytest.fixture(scope="module")
def ardupilot_log(tmp_path_factory):
    return fly(sitl_name(9, **QUICK), tmp_path_factory.mktemp("ardupilot"))


@pytest.fixture(scope="module")
def px4_log(tmp_path_factory):
    return fly(px4_name(0, **QUICK), tmp_path_factory.mktemp("px4"))


def _found(runs) -> dict:
    return {r.run.rsplit("-", 1)[0]: r for r in runs}


def _flight_runs(path) -> dict:
    """What the segmentation finds in the flight (before the dataset checks)."""
    (series,) = [s for s in read_series(path) if "SIDD" not in s.source]
    return _found(segment(series)[0])


def _check_runs(
    runs: dict,
    flight: Flight,
    amp_tol: float,
    staircase: bool,
    notes: list[str],
    vel_tol: float = 0.15,
) -> None:
    """The schedule's runs, with the heights, start and frequency flown and the pulse as long
    as it was sent (a 5 Hz staircase: within one logging period); the pulse's measured
    velocity within ``vel_tol`` of it over its last second (East: ENU x)."""
    want = {f"x-pulse-{PULSE:g}"}
    assert set(runs) >= want, (sorted(runs), notes)
    _schedule_steps(runs, notes)
    assert {r.axis for r in runs.values()} == {"x", "z"}, runs.keys()  # no landing setpoint run
    _z_pulse(runs, vel_tol)
    _held_step(runs)
    pulse = runs[f"x-pulse-{PULSE:g}"]
    assert pulse.amplitude == pytest.approx(PULSE)
    on = np.flatnonzero(pulse.cmd == PULSE)  # the setpoint as sent: no shaping
    assert pulse.t[on[0]] == pytest.approx(1.0, abs=0.15)  # 1 s of rest before the jump
    assert flight.pulse_s == pytest.approx(3.0, abs=0.5)  # the flight ran the schedule
    # From its first sample to the first after it: each end is then within one period of the
    # time base (~10 Hz PSC on ArduCopter), plus the link's latency on a loaded host (3.10 s
    # for 2.98 s sent in one clean-clone CI run beside the other SITL tests); to its last
    # sample it read up to two periods short (2.80 s for 2.95 s in one clean-clone run).
    held = pulse.t[on[-1] + 1] - pulse.t[on[0]]
    assert held == pytest.approx(flight.pulse_s, abs=0.25 if staircase else 0.15)
    assert pulse.cmd[0] == 0.0 and pulse.cmd[-1] == 0.0
    assert np.all(pulse.cmd[on[0] : on[-1] + 1] == PULSE)
    sines = [r for r in runs.values() if r.kind == "sine"]
    assert len(sines) == 1, (sorted(runs), notes)
    (sine,) = sines
    assert sine.omega == pytest.approx(SINE_W, rel=0.01 if not staircase else 0.02)
    assert sine.amplitude == pytest.approx(SINE_A, rel=amp_tol)
    assert sine.t[-1] >= 2 * 2 * np.pi / sine.omega  # two whole periods
    plateau = (pulse.t > pulse.t[on[-1]] - 1.0) & (pulse.t <= pulse.t[on[-1]])
    assert np.mean(pulse.vel[plateau]) == pytest.approx(PULSE, abs=vel_tol)


#: How the 0 -> STEP0 -> STEP1 -> 0 steps may be cut: each level the vehicle had not settled on
#: (PX4 SIH's creep; it varies from flight to flight) joins the step after it to its run.
PARTITIONS = (
    (f"x-step-{STEP0:g}", f"x-step-{STEP0:g}-to-{STEP1:g}", f"x-step-{STEP1:g}-to-0"),
    (f"x-step-{STEP0:g}-then-{STEP1:g}", f"x-step-{STEP1:g}-to-0"),
    (f"x-step-{STEP0:g}", f"x-step-{STEP0:g}-to-{STEP1:g}-then-0"),
    (f"x-step-{STEP0:g}-then-{STEP1:g}-then-0",),
)


def _schedule_steps(runs: dict, notes: list[str]) -> None:
    """The steps 0 -> STEP0 -> STEP1 -> 0 in one of :data:`PARTITIONS`: each run sized by
    its largest change from its start, and each join made where the vehicle was short of the
    level before it by more than SETTLED_FRACTION of the step into that level."""
    from cotsuav.logs.segmentation import SETTLED_FRACTION

    cut = [p for p in PARTITIONS if set(p) <= set(runs)]
    assert len(cut) == 1, (sorted(runs), notes)
    heights = {STEP0: STEP0, STEP1: STEP1 - STEP0}  # the step into each level
    for name in cut[0]:
        run = runs[name]
        size = np.max(np.abs(run.cmd - run.cmd[0]))
        assert run.amplitude == pytest.approx(size, abs=1e-6), (name, np.unique(run.cmd))
        start = float(name.split("-")[2]) if "-to-" in name else 0.0  # x-step-1.4-to-0: 1.4
        assert run.cmd[0] == pytest.approx(start, abs=1e-6)  # float32 in the log
        for level in (STEP0, STEP1):
            at = np.flatnonzero(np.isclose(run.cmd, level, atol=1e-6))
            if not at.size or at[-1] + 1 >= len(run.cmd) or f"{level:g}-then" not in name:
                continue
            jump = at[-1] + 1  # the joined step out of this level
            before = (run.t >= run.t[jump] - 0.5) & (run.t < run.t[jump])
            assert abs(np.mean(run.vel[before]) - level) > SETTLED_FRACTION * heights[level]


def _z_pulse(runs: dict, vel_tol: float) -> None:
    """The climbing pulse: commanded and measured up (ENU +z), its velocity within
    ``vel_tol`` of it over its last second (GUIP's z was read as down once: the command
    climbed where the vehicle did, and a full campaign's z validated at 189 % MAPD)."""
    (pulse,) = [r for k, r in runs.items() if k.startswith("z-")]
    assert pulse.kind == "step" and pulse.amplitude == pytest.approx(Z_PULSE)
    on = np.flatnonzero(pulse.cmd != 0.0)
    assert np.all(pulse.cmd[on] == pytest.approx(Z_PULSE))
    plateau = (pulse.t > pulse.t[on[-1]] - 1.0) & (pulse.t <= pulse.t[on[-1]])
    assert np.mean(pulse.vel[plateau]) == pytest.approx(Z_PULSE, abs=vel_tol)


def _held_step(runs: dict) -> None:
    """The step into the hold ends where the velocity command does: no step back to zero."""
    step = runs[f"x-step-{HELD_STEP:g}"]
    assert step.cmd[-1] == pytest.approx(HELD_STEP)
    assert step.t[-1] - step.t[np.argmax(step.cmd > 0)] <= HELD_FOR_S + 0.25
    assert not any(k.startswith(f"x-step-{HELD_STEP:g}-to") for k in runs), sorted(runs)


def _step_from_moving(runs: dict) -> None:
    """The step from 0.6 to 1.4 m/s is found (amplitude 0.8, from 0.6), or, where the vehicle
    had not settled on 0.6 (PX4 SIH's creep), is in the run of the step before it."""
    name = next((k for k in runs if k.startswith(f"x-step-{STEP0:g}-to-{STEP1:g}")), None)
    if name is None:  # in the run of the step before it
        assert f"x-step-{STEP0:g}-then-{STEP1:g}" in "".join(runs), sorted(runs)
        return
    step = runs[name]
    assert step.amplitude == pytest.approx(STEP1 - STEP0)
    end = 0.0 if name.endswith("-then-0") else STEP1
    assert step.cmd[0] == pytest.approx(STEP0) and step.cmd[-1] == pytest.approx(end)
    assert step.t[np.argmax(step.cmd > 1.0)] == pytest.approx(1.0, abs=0.15)


def _truncated_note(path, tmp_path, suffix: str) -> float:
    data = path.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(data[: int(0.6 * len(data))])
    notes = [n for n in import_log(cut).notes if "truncated" in n]
    assert len(notes) == 1, notes
    return float(re.search(r"ends at t=([\d.]+) s", notes[0]).group(1))


@needs_arducopter
def test_arducopter_log_guip_runs_pulse_and_sine(ardupilot_log):
    path, wall, _ = ardupilot_log
    result = import_log(path)
    print(f"ArduCopter flight {wall:.0f} s wall, {path.stat().st_size / 1e6:.1f} MB log")
    assert any("command GUIP vX/vY/vZ" in n for n in result.notes)
    assert any(n.startswith("ArduPilot firmware: ArduCopter V4.") for n in result.notes)
    # every run of the schedule passes the dataset checks, but the step from a moving start
    # (its height is checked against the command's peak until the checks take its change)
    _check_runs(_found(iter_runs(result.frame)), ardupilot_log, 0.01, False, result.notes)
    _step_from_moving(_flight_runs(path))


@needs_arducopter
def test_arducopter_log_flight_part_is_armed_and_airborne(ardupilot_log):
    from pymavlink import DFReader

    path = ardupilot_log.path
    (series,) = [s for s in read_series(path) if "SIDD" not in s.source]
    log = DFReader.DFReader_binary(str(path), zero_time_base=False)
    events = {}
    while (m := log.recv_match(type="EV")) is not None:
        events.setdefault(int(m.Id), m.TimeUS / 1e6)
    up, down = events[28], events[18]  # NOT_LANDED, LAND_COMPLETE
    fly = series.flying
    assert not fly[series.t < up - 0.15].any() and not fly[series.t > down + 0.15].any()
    assert fly[(series.t > up + 0.15) & (series.t < down - 0.15)].all()
    assert series.t[0] > 10.0  # time since boot, as the log viewers show


@needs_arducopter
def test_arducopter_log_cut_and_corrupt(ardupilot_log, tmp_path, capfd):
    path = ardupilot_log.path
    (series,) = [s for s in read_series(path) if "SIDD" not in s.source]
    t_cut = _truncated_note(path, tmp_path, ".BIN")
    assert series.t[0] < t_cut < series.t[-1] - 5.0
    data = bytearray(path.read_bytes())
    at = len(data) // 2
    data[at : at + 2000] = np.random.default_rng(0).integers(0, 256, 2000, np.uint8).tobytes()
    bad = tmp_path / "corrupt.BIN"
    bad.write_bytes(bytes(data))
    capfd.readouterr()
    notes = import_log(bad).notes
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # pymavlink's line per bad byte is silenced
    skipped = [int(m.group(1)) for n in notes if (m := re.search(r"skipped (\d+) corrupt", n))]
    # the 2000 bytes, give or take the message they start in and the headers random bytes
    # happen to form (a message is at most 256 bytes)
    assert len(skipped) == 1 and 2000 - 256 <= skipped[0] <= 2000 + 256, notes


@needs_px4
def test_px4_log_trajectory_setpoint_runs_pulse_and_sine(px4_log, tmp_path):
    path, wall, _ = px4_log
    result = import_log(path)
    print(f"PX4 flight {wall:.0f} s wall, {path.stat().st_size / 1e6:.1f} MB log")
    assert any("command from trajectory_setpoint" in n for n in result.notes)
    imported = {r.run.rsplit("-", 1)[0]: r for r in iter_runs(result.frame)}
    assert {r.axis for r in imported.values()} == {"x", "z"}  # no landing setpoint run
    assert any(k.startswith("x-sine-") for k in imported), result.notes
    # PX4 SIH runs in real time and wobbles on a loaded machine (a step may not settle in the
    # dataset checks' sense): the runs found are checked before those checks.
    # trajectory_setpoint is logged at 5 Hz: the held sine is a staircase, ~1 % lower.
    runs = _flight_runs(path)
    # (SIH on a busy machine reached 0.70-0.85 m/s of the 1 m/s pulse: the velocity is
    # checked for its axis and sign, East, not for PX4's tracking)
    _check_runs(runs, px4_log, 0.03, True, result.notes, vel_tol=0.5)
    _step_from_moving(runs)
    (series,) = read_series(path)
    assert 0.0 < series.t[series.flying][0] and not series.flying[-1]  # landed at the end
    t_cut = _truncated_note(path, tmp_path, ".ulg")
    assert series.t[series.flying][0] < t_cut < series.t[series.flying][-1]


@needs_px4
def test_px4_sih_holds_its_height_estimate_on_its_range_finder(px4_log):
    # PX4SIHVehicle.DEFAULT_PARAMS: on its GPS (1.78 m of vertical accuracy reported, 0.1 m
    # of error) the EKF's height drifted 0.7-2.3 m from SIH's truth over a campaign, and the
    # range finder caught floor breaches; on the range finder it stays within 0.35 m.
    from pyulog import ULog

    topics = ["vehicle_local_position", "vehicle_local_position_groundtruth"]
    ulog = ULog(str(px4_log.path), topics)
    changed = {name: value for _, name, value in ulog.changed_parameters}
    assert changed.get("EKF2_HGT_REF") == 2 and changed.get("EKF2_RNG_CTRL") == 2, changed
    est, truth = (ulog.get_dataset(name).data for name in topics)
    height = -np.interp(est["timestamp"], truth["timestamp"], truth["z"])
    airborne = height > 0.5
    error = -est["z"][airborne] - height[airborne]
    print(f"PX4 SIH height estimate - truth: {error.min():+.2f} .. {error.max():+.2f} m")
    assert airborne.sum() > 100 and np.abs(error).max() < 0.5
