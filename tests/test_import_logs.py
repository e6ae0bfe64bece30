"""Flight-log import: ULog, DataFlash and wide CSV -> runs in the dataset schema (ENU)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lsim
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.dataset import iter_runs, read_dataset
from cotsuav.errors import LogError
from cotsuav.experiments import Campaign
from cotsuav.identification import ModelIdentifier
from cotsuav.logs import import_log, read_series

from .logwriters import DataFlashWriter, write_ulog

K, TAU = (1.1, 1.1, 0.9), (0.6, 0.6, 0.3)
GAP_S = 3.0


def _schedule(experiments, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One long flight: every experiment's command in turn, 3 s of rest between them (ENU)."""
    parts = []
    for e in experiments:
        t = np.arange(int(round(e.duration_s / dt)) + 1) * dt
        block = np.zeros((len(t), 3))
        block[:, e.axis_index] = e.command(t)
        parts += [block, np.zeros((int(GAP_S / dt), 3))]
    cmd = np.vstack([np.zeros((int(GAP_S / dt), 3)), *parts])
    return np.arange(len(cmd)) * dt, cmd


def _respond(t: np.ndarray, cmd: np.ndarray, seed: int = 0) -> np.ndarray:
    """First-order velocity response per axis, with 0.02 m/s sensor noise."""
    rng = np.random.default_rng(seed)
    vel = np.column_stack([lsim(([K[i]], [TAU[i], 1.0]), cmd[:, i], t)[1] for i in range(3)])
    return vel + 0.02 * rng.standard_normal(vel.shape)


SMALL = Campaign(
    axes=("x", "y", "z"),
    omegas=(1.0, 4.0),
    sine_amplitudes_xy=(1.0,),
    sine_amplitudes_z=(0.5,),
    step_heights_xy=(2.0,),
    step_heights_z=(1.0,),
    settle_s=2.0,
    periods=3,
    min_sine_s=6.0,
    step_at_s=1.0,
    step_hold_s=5.0,
)


def _check_small(df: pd.DataFrame) -> None:
    runs = list(iter_runs(df))
    found = sorted((r.axis, r.kind, round(r.amplitude, 2), round(r.omega, 2)) for r in runs)
    want = sorted(
        (e.axis, e.kind, e.amplitude, round(e.omega, 2) if e.kind == "sine" else np.nan)
        for e in SMALL.experiments()
    )
    assert [f[:3] for f in found] == [w[:3] for w in want]
    for r in runs:
        if r.kind == "sine":
            assert r.omega == pytest.approx(1.0 if r.omega < 2 else 4.0, rel=0.005)
            assert r.amplitude == pytest.approx(1.0 if r.axis != "z" else 0.5, rel=0.01)
            assert r.t[-1] * r.omega / (2 * np.pi) >= 2.0
        else:  # each step of the campaign returns to rest: a pulse, 0 -> A -> 0
            assert "pulse" in r.run, r.run
            assert r.cmd[0] == 0.0 and r.cmd[-1] == 0.0
            assert np.abs(r.cmd).max() == pytest.approx(r.amplitude)
        assert _follows(r)


def _follows(r) -> bool:
    """The measured velocity follows the command with the right sign (ENU): a first-order
    lag, so the response's phasor at the command's frequency lies within 90 deg of it."""
    if r.kind == "step":  # the last second of the plateau
        on = np.flatnonzero(np.abs(r.cmd) >= 0.5 * r.amplitude)
        tail = (r.t > r.t[on[-1]] - 1.0) & (r.t <= r.t[on[-1]])
        return bool(np.sign(r.vel[tail].mean()) == np.sign(r.cmd[on[-1]]))
    basis = np.column_stack([np.sin(r.omega * r.t), np.cos(r.omega * r.t), np.ones_like(r.t)])
    (ua, ub, _), *_ = np.linalg.lstsq(basis, r.cmd, rcond=None)
    (ya, yb, _), *_ = np.linalg.lstsq(basis, r.vel, rcond=None)
    return bool(((ya + 1j * yb) / (ua + 1j * ub)).real > 0)


def test_wide_csv_enu_and_ned(tmp_path):
    t, cmd = _schedule(SMALL.experiments(), 0.02)
    vel = _respond(t, cmd)
    for frame, conv in (("enu", lambda v: v), ("ned", lambda v: v[:, [1, 0, 2]] * [1, 1, -1])):
        c, v = conv(cmd), conv(vel)
        path = tmp_path / f"{frame}.csv"
        cols = {"t": t} | {f"cmd_v{a}": c[:, i] for i, a in enumerate("xyz")}
        pd.DataFrame(cols | {f"v{a}": v[:, i] for i, a in enumerate("xyz")}).to_csv(
            path, index=False
        )
        _check_small(import_log(path, frame=frame).frame)


def test_ulog_trajectory_setpoint_ned_to_enu_and_pyulog_round_trip(tmp_path):
    t, cmd = _schedule(SMALL.experiments(), 0.01)
    vel = _respond(t, cmd, seed=1)
    ned = lambda v: np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])  # noqa: E731
    sp, lp = slice(None, None, 5), slice(None, None, 2)  # setpoints 20 Hz, position 50 Hz
    us = (t * 1e6).astype(np.int64) + 1_000_000
    c, v = ned(cmd), ned(vel)
    path = write_ulog(
        tmp_path / "flight.ulg",
        {
            "trajectory_setpoint": {"timestamp": us[sp]}
            | {f"velocity[{i}]": c[sp, i] for i in range(3)},
            "vehicle_local_position": {"timestamp": us[lp]}
            | {k: v[lp, i] for i, k in enumerate(("vx", "vy", "vz"))},
        },
    )
    result = import_log(path)
    _check_small(result.frame)
    assert any("trajectory_setpoint" in n and "50 Hz" in n for n in result.notes)
    # The same file re-written by pyulog's own writer imports identically.
    from pyulog import ULog

    again = tmp_path / "again.ulg"
    ULog(str(path)).write_ulog(str(again))
    pd.testing.assert_frame_equal(import_log(again).frame, result.frame)


def test_ulog_px4_1_13_setpoint_fields_and_the_shaped_topic_not_read(tmp_path):
    t, cmd = _schedule(SMALL.experiments()[:1], 0.02)
    vel = _respond(t, cmd)
    us = (t * 1e6).astype(np.int64)
    ned = {"vx": 1, "vy": 0, "vz": 2}
    position = {
        "vehicle_local_position": {"timestamp": us} | {k: vel[:, i] for k, i in ned.items()}
    }
    # PX4 <= 1.13: trajectory_setpoint had vx vy vz fields.
    old = write_ulog(
        tmp_path / "old.ulg",
        {"trajectory_setpoint": {"timestamp": us} | {k: cmd[:, i] for k, i in ned.items()}}
        | position,
    )
    runs = list(iter_runs(import_log(old).frame))
    assert [(r.axis, r.kind, round(r.omega, 3)) for r in runs] == [("x", "sine", 1.0)]
    # --frame is for CSV logs: a ULog is NED whatever it says, and the note says so.
    as_ned = import_log(old, frame="ned")
    assert as_ned.notes[0].startswith("--frame ned ignored")
    pd.testing.assert_frame_equal(as_ned.frame, import_log(old).frame)
    # vehicle_local_position_setpoint alone says neither what was a velocity nor whose.
    shaped = write_ulog(
        tmp_path / "shaped.ulg",
        {
            "vehicle_local_position_setpoint": {"timestamp": us}
            | {k: cmd[:, i] for k, i in ned.items()}
        }
        | position,
    )
    with pytest.raises(LogError, match="needs topic trajectory_setpoint .* alone is not enough"):
        import_log(shaped)


def _psc_log(t, cmd_ned, vel_ned, w: DataFlashWriter) -> None:
    cols = "TimeUS,TP{a},P{a},DV{a},TV{a},V{a},DA{a},TA{a},A{a}"
    for a in "NED":
        w.define(f"PSC{a}", "Qffffffff", cols.format(a=a))
    for k in range(len(t)):
        for i, a in enumerate("NED"):
            w.add(
                f"PSC{a}",
                **{"TimeUS": t[k] * 1e6 + 3 * i, f"TP{a}": 0, f"P{a}": 0, f"DV{a}": cmd_ned[k, i]}
                | {
                    f"TV{a}": cmd_ned[k, i],
                    f"V{a}": vel_ned[k, i],
                    f"DA{a}": 0,
                    f"TA{a}": 0,
                    f"A{a}": 0,
                },
            )


def test_dataflash_psc_at_10_hz_and_systemid_velocity_chirp(tmp_path):
    slow = Campaign(
        axes=("y",),
        omegas=(0.8,),
        sine_amplitudes_xy=(1.0,),
        step_heights_xy=(1.5,),
        settle_s=1.0,
        periods=3,
        min_sine_s=5.0,
        step_at_s=1.0,
        step_hold_s=5.0,
    )
    t, cmd = _schedule(slow.experiments(), 0.1)  # PSC* at 10 Hz
    vel = _respond(t, cmd, seed=2)
    ned = lambda v: np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])  # noqa: E731
    w = DataFlashWriter()
    # A SystemID longitudinal-velocity test (SID_AXIS 19) heading East, logged fast, after
    # the PSC flight: 1 s of nothing (SystemID's start delay), 2 cycles at 1 Hz, then a
    # sweep up to 2 Hz over 20 s (SIDD.F is the instantaneous frequency).
    t_sid = np.arange(0.0, 23.0, 0.01) + t[-1] + 2.0
    tau_ = t_sid - t_sid[0]
    f = np.where(tau_ < 3.0, 1.0, np.exp(np.log(2.0) * np.clip((tau_ - 3.0) / 20.0, 0, 1)))
    phase = 2 * np.pi * np.cumsum(np.where(tau_ < 1.0, 0.0, f)) * 0.01
    targ = np.where(tau_ < 1.0, 0.0, 0.8 * np.sin(phase))
    cmd_enu = np.vstack([cmd, np.column_stack([targ, 0 * targ, 0 * targ])])
    vel_enu = np.vstack(
        [vel, _respond(t_sid - t_sid[0], np.column_stack([targ, 0 * targ, 0 * targ]), seed=3)]
    )
    psc_t = np.concatenate([t, t_sid])
    _psc_log(psc_t, ned(cmd_enu), ned(vel_enu), w)
    w.define("SIDS", "QBfffffff", "TimeUS,Ax,Mag,FSt,FSp,TFin,TC,TR,TFout")
    w.define("SIDD", "Qfffffffff", "TimeUS,Time,Targ,F,Gx,Gy,Gz,Ax,Ay,Az")
    w.define("ATT", "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw")
    w.add(
        "ATT",
        TimeUS=t_sid[0] * 1e6 - 5000,
        DesRoll=0,
        Roll=0,
        DesPitch=0,
        Pitch=0,
        DesYaw=90,
        Yaw=90,
    )
    w.add(
        "SIDS",
        TimeUS=t_sid[0] * 1e6 - 1000,
        Ax=19,
        Mag=0.8,
        FSt=1,
        FSp=2,
        TFin=0,
        TC=2,
        TR=6,
        TFout=0,
    )
    for k in range(len(t_sid)):
        w.add(
            "SIDD",
            TimeUS=t_sid[k] * 1e6,
            Time=tau_[k],
            Targ=targ[k],
            F=f[k],
            Gx=0,
            Gy=0,
            Gz=0,
            Ax=0,
            Ay=0,
            Az=0,
        )
    result = import_log(w.write(tmp_path / "flight.bin"))
    runs = list(iter_runs(result.frame))
    psc = [r for r in runs if r.axis == "y"]
    assert sorted(r.kind for r in psc) == ["sine", "step"]
    assert next(r for r in psc if r.kind == "sine").omega == pytest.approx(0.8, rel=0.01)
    assert next(r for r in psc if r.kind == "step").amplitude == pytest.approx(1.5)
    assert any("10 Hz" in n for n in result.notes)
    sid = [r for r in runs if r.axis == "x"]  # longitudinal at heading 90 deg = East = x
    assert sid and all(r.kind == "sine" for r in sid)
    assert sid[0].omega == pytest.approx(2 * np.pi * 1.0, rel=0.02)  # the constant start
    assert all(2 * np.pi * 0.95 <= r.omega <= 2 * np.pi * 2.05 for r in sid)
    assert all(_follows(r) for r in sid)
    assert any("SystemID axis 19" in n and "heading 90" in n for n in result.notes)
    # A log without the position controller's messages names them.
    bare = DataFlashWriter()
    bare.define("ATT", "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw")
    bare.add("ATT", TimeUS=1, DesRoll=0, Roll=0, DesPitch=0, Pitch=0, DesYaw=0, Yaw=0)
    with pytest.raises(LogError, match="logs no PSCN/PSCE/PSCD: the import needs"):
        import_log(bare.write(tmp_path / "bare.bin"))


def test_cli_import_then_identify_recovers_the_model(tmp_path):
    camp = Campaign.quick(axes=("x",))
    t, cmd = _schedule(camp.experiments(), 0.02)
    vel = _respond(t, cmd, seed=4)
    log = tmp_path / "flight.csv"
    cols = {"t": t} | {f"cmd_v{a}": cmd[:, i] for i, a in enumerate("xyz")}
    pd.DataFrame(cols | {f"v{a}": vel[:, i] for i, a in enumerate("xyz")}).to_csv(log, index=False)
    out = tmp_path / "data.parquet"
    result = CliRunner().invoke(app, ["import", str(log), "--out", str(out)])
    assert result.exit_code == 0, result.output
    df = read_dataset(out)
    # every experiment; each step and its return to rest is one run, a pulse 0 -> A -> 0
    assert df["run"].nunique() == len(camp.experiments())
    assert df["run"].iloc[-1].startswith("x-pulse-5-")
    model = ModelIdentifier(gain_method="joint").fit(df).model_
    assert model["axes"]["x"]["gain"] == pytest.approx(K[0], rel=0.05)
    assert model["axes"]["x"]["time_constant_s"] == pytest.approx(TAU[0], rel=0.1)
    # A log with no experiment in it: one line, exit 2, nothing written.
    empty = tmp_path / "hover.csv"
    pd.DataFrame(
        {c: np.zeros(100) for c in ("cmd_vx", "cmd_vy", "cmd_vz", "vx", "vy", "vz")}
        | {"t": np.arange(100) * 0.02}
    ).to_csv(empty, index=False)
    bad = CliRunner().invoke(app, ["import", str(empty), "--out", str(tmp_path / "none.parquet")])
    assert bad.exit_code == 2 and "no sine or step runs" in bad.output
    assert len(bad.output.strip().splitlines()) == 1
    assert not (tmp_path / "none.parquet").exists()


def _guip_log(w: DataFlashWriter, t: np.ndarray, east: np.ndarray, until: float = np.inf) -> None:
    """GUIP rows at the times ``t`` (20 Hz) before ``until`` with velocity ``east`` (ENU x =
    NED vY), and PSC* at 10 Hz whose DV* is the command shaped (a 1 s ramp) and V* a
    first-order response."""
    w.define("GUIP", "QBfffBffffff", "TimeUS,Type,pX,pY,pZ,Terrain,vX,vY,vZ,aX,aY,aZ")
    for k in np.flatnonzero(t < until):
        w.add(
            "GUIP",
            **{"TimeUS": t[k] * 1e6, "Type": 4, "vY": east[k]}
            | dict.fromkeys(("pX", "pY", "pZ", "Terrain", "vX", "vZ", "aX", "aY", "aZ"), 0),
        )
    tp = np.arange(t[0], t[-1], 0.1) + 0.013
    cmd = np.interp(tp, t, east)
    shaped = np.convolve(np.pad(cmd, (9, 0), mode="edge"), np.ones(10) / 10, mode="valid")
    vel = _respond(tp - tp[0], np.column_stack([shaped, 0 * tp, 0 * tp]), seed=5)[:, 0]
    zero = np.zeros_like(tp)
    _psc_log(tp, np.column_stack([zero, shaped, zero]), np.column_stack([zero, vel, zero]), w)


def _pulse(t: np.ndarray, t0: float, t1: float, v: float) -> np.ndarray:
    return np.where((t >= t0) & (t < t1), v, 0.0)


def test_dataflash_guip_is_the_command_held_and_dv_only_a_warned_fallback(tmp_path):
    t = np.arange(20.0, 60.0, 0.05)  # since boot, 20 Hz setpoints
    east = _pulse(t, 25.0, 31.0, 1.5)
    w = DataFlashWriter()
    _guip_log(w, t, east, until=40.0)
    w.define("MODE", "QBBB", "TimeUS,Mode,ModeNum,Rsn")
    # The last setpoint (0.7 m/s, at 40 s) is held until the vehicle leaves GUIDED at 50 s.
    w.add("GUIP", TimeUS=40e6, Type=4, pX=0, pY=0, pZ=0, Terrain=0,
          vX=0, vY=0.7, vZ=0, aX=0, aY=0, aZ=0)  # fmt: skip
    w.add("MODE", TimeUS=50e6, Mode=9, ModeNum=9, Rsn=2)
    path = w.write(tmp_path / "guip.bin")
    result = import_log(path)
    assert any("command GUIP vX/vY/vZ" in n for n in result.notes)
    (series,) = read_series(path)
    assert series.t[0] == pytest.approx(20.013)  # time since boot, not from the first sample
    on = (series.t > 25.05) & (series.t < 31.0)
    assert np.all(series.cmd[on, 0] == 1.5)  # GUIP as sent, not the 1 s ramp of DV*
    assert np.all(series.cmd[(series.t > 40.1) & (series.t < 50.0), 0] == np.float32(0.7))
    assert np.all(series.cmd[series.t > 50.0, 0] == 0.0)
    (pulse,) = [r for r in iter_runs(result.frame) if r.run.startswith("x-pulse-1.5")]
    assert pulse.amplitude == 1.5 and pulse.cmd[0] == 0.0 and pulse.cmd[-1] == 0.0
    # Without GUIP: DV* (shaped) is the command, with a warning.
    w2 = DataFlashWriter()
    _guip_log(w2, t, east)
    w2._rows = [r for r in w2._rows if r[1][2] != w2._types["GUIP"][0]]
    shaped = import_log(w2.write(tmp_path / "dv.bin"))
    assert any(n.startswith("warning:") and "no GUIP" in n and "shaped" in n for n in shaped.notes)
    (s2,) = read_series(tmp_path / "dv.bin")
    ramp = (s2.t > 25.0) & (s2.t < 25.9)
    assert 0.1 < s2.cmd[ramp, 0].min() < s2.cmd[ramp, 0].max() < 1.5  # the ramp is there


def test_dataflash_ground_and_disarmed_stretch_is_not_a_run_and_a_cut_log_says_so(tmp_path):
    t = np.arange(2.0, 60.0, 0.05)
    # On the ground, disarmed: a 1 m/s setpoint for 5 s; then armed at 12 s, airborne at
    # 13 s, a 1.5 m/s pulse at 20-26 s, landed at 40 s, disarmed at 41 s.
    east = _pulse(t, 4.0, 9.0, 1.0) + _pulse(t, 20.0, 26.0, 1.5)
    w = DataFlashWriter()
    _guip_log(w, t, east)
    w.define("ARM", "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method")
    w.define("EV", "QB", "TimeUS,Id")
    w.add("ARM", TimeUS=1.0e6, ArmState=0, ArmChecks=0, Forced=0, Method=0)
    w.add("ARM", TimeUS=12e6, ArmState=1, ArmChecks=1, Forced=0, Method=1)
    w.add("EV", TimeUS=12e6, Id=10)
    w.add("EV", TimeUS=13e6, Id=28)
    w.add("EV", TimeUS=40e6, Id=18)
    w.add("EV", TimeUS=41e6, Id=11)
    w.add("ARM", TimeUS=41e6, ArmState=0, ArmChecks=0, Forced=0, Method=13)
    path = w.write(tmp_path / "ground.bin")
    result = import_log(path)
    runs = list(iter_runs(result.frame))
    assert [(r.run.rsplit("-", 1)[0], r.amplitude) for r in runs] == [("x-pulse-1.5", 1.5)]
    ground = [n for n in result.notes if "while disarmed or on the ground" in n]
    assert ground and ground[0].startswith("t=2.0-13.0 s")  # log time since boot
    assert not any("truncated" in n for n in result.notes)
    # The same log cut at 60 % of its bytes: it stops in flight, and says where.
    data = path.read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[: int(0.6 * len(data))])
    notes = [n for n in import_log(cut).notes if "truncated" in n]
    assert len(notes) == 1 and "still armed and airborne" in notes[0]
    t_end = float(re.search(r"ends at t=([\d.]+) s", notes[0]).group(1))
    assert 26.0 < t_end < 40.0


def test_ulog_disarmed_or_landed_samples_form_no_run_and_auto_land_setpoints_none(tmp_path):
    dt = 0.02
    t = np.arange(1.0, 50.0, dt)
    us = (t * 1e6).astype(np.int64)
    east = _pulse(t, 3.0, 8.0, 1.0) + _pulse(t, 20.0, 26.0, 1.5)  # ground, then flight
    down = np.where((t >= 36.0) & (t < 40.0), 0.7, 0.0)  # AUTO_LAND's own descent (NED)
    vel = _respond(t - t[0], np.column_stack([east, 0 * t, -down]), seed=6)
    status_t = np.array([1.0, 12.0, 35.0, 41.0])
    path = write_ulog(
        tmp_path / "flight.ulg",
        {
            "trajectory_setpoint": {"timestamp": us, "velocity[0]": 0 * t, "velocity[1]": east}
            | {"velocity[2]": down},
            "vehicle_local_position": {"timestamp": us, "vx": vel[:, 1], "vy": vel[:, 0]}
            | {"vz": -vel[:, 2]},
            "vehicle_status": {
                "timestamp": (status_t * 1e6).astype(np.int64),
                "arming_state": np.array([1, 2, 2, 1]),
                "nav_state": np.array([14, 14, 18, 18]),  # OFFBOARD, then AUTO_LAND
            },
            "vehicle_land_detected": {
                "timestamp": (np.array([1.0, 13.0, 40.0]) * 1e6).astype(np.int64),
                "landed": np.array([1, 0, 1]),
            },
        },
        types={"arming_state": "uint8_t", "nav_state": "uint8_t", "landed": "uint8_t"},
    )
    result = import_log(path)
    runs = list(iter_runs(result.frame))
    assert [(r.run.rsplit("-", 1)[0], r.amplitude) for r in runs] == [("x-pulse-1.5", 1.5)]
    assert any(n.startswith("t=1.0-13.0 s") and "disarmed" in n for n in result.notes)


def test_old_arducopter_log_names_its_firmware_and_what_is_needed(tmp_path):
    w = DataFlashWriter()
    w.define("MSG", "QZ", "TimeUS,Message")
    w.define("NTUN", "Qffffffff", "TimeUS,DPosX,DPosY,PosX,PosY,DVelX,DVelY,VelX,VelY")
    w.add("MSG", TimeUS=1e6, Message="ArduCopter V4.0.3 (ffc3ab4f)")
    for k in range(50):
        w.add("NTUN", TimeUS=2e6 + k * 1e5, DPosX=0, DPosY=0, PosX=0, PosY=0,
              DVelX=0, DVelY=0, VelX=0, VelY=0)  # fmt: skip
    with pytest.raises(LogError) as err:
        import_log(w.write(tmp_path / "old.bin"))
    text = str(err.value)
    assert "ArduCopter V4.0.3 (ffc3ab4f) logs no PSCN/PSCE/PSCD" in text
    assert "it logs NTUN (the older layout, not read)" in text and "GUIP" in text


@pytest.mark.parametrize("option", [["--frame", "bogus"], ["--command", "bogus"]])
def test_cli_refuses_a_bogus_frame_or_command_for_every_format(tmp_path, option):
    t, cmd = _schedule(SMALL.experiments()[:1], 0.02)
    csv = tmp_path / "f.csv"
    cols = {"t": t} | {f"cmd_v{a}": cmd[:, i] for i, a in enumerate("xyz")}
    pd.DataFrame(cols | {f"v{a}": cmd[:, i] for i, a in enumerate("xyz")}).to_csv(csv, index=False)
    us = (t * 1e6).astype(np.int64)
    ulg = write_ulog(
        tmp_path / "f.ulg",
        {"trajectory_setpoint": {"timestamp": us} | {f"velocity[{i}]": cmd[:, i] for i in range(3)}}
        | {
            "vehicle_local_position": {"timestamp": us} | {k: cmd[:, 0] for k in ("vx", "vy", "vz")}
        },
    )
    w = DataFlashWriter()
    _guip_log(w, t + 1.0, cmd[:, 0])
    for log in (csv, ulg, w.write(tmp_path / "f.bin")):
        out = tmp_path / "out.parquet"
        res = CliRunner().invoke(app, ["import", str(log), "--out", str(out), *option])
        assert res.exit_code == 2, (log, res.output)
        assert len(res.output.strip().splitlines()) == 1
        assert f"{option[0]} must be" in res.output and "'bogus'" in res.output
        assert str(log.name) in res.output and not out.exists()


def test_segment_pulse_step_from_moving_start_and_pulse_cut_when_refused():
    from cotsuav.logs.segmentation import segment
    from cotsuav.logs.series import FlightSeries

    dt = 0.02
    t = np.arange(0.0, 40.0, dt) + 100.0  # since boot
    east = _pulse(t, 102.0, 106.0, 1.2) + _pulse(t, 112.0, 116.0, 0.5)
    east += _pulse(t, 116.0, 120.0, 1.5)  # 0.5 -> 1.5: a step from a moving start
    cmd = np.column_stack([east, 0 * t, 0 * t])
    vel = _respond(t - t[0], cmd, seed=7)
    runs, notes = segment(FlightSeries(t, cmd, vel, "s"))
    found = {r.run.rsplit("-", 1)[0]: r for r in runs}
    assert list(found) == ["x-pulse-1.2", "x-step-0.5", "x-step-0.5-to-1.5", "x-step-1.5-to-0"]
    pulse = found["x-pulse-1.2"]
    assert pulse.amplitude == 1.2 and pulse.t[np.argmax(pulse.cmd > 0)] == pytest.approx(1.0)
    assert pulse.cmd[-1] == 0.0 and pulse.t[-1] == pytest.approx(9.0, abs=2 * dt)  # 4 s after
    moving = found["x-step-0.5-to-1.5"]
    assert moving.amplitude == pytest.approx(1.0) and moving.cmd[0] == 0.5
    assert moving.t[np.argmax(moving.cmd > 1.0)] == pytest.approx(1.0)
    # A vehicle still swinging in the pulse's rest: the pulse is cut at its release.
    swing = vel.copy()
    swing[:, 0] += np.where((t > 106.0) & (t < 112.0), 0.3 * np.sin(4.0 * (t - 106.0)), 0.0)
    runs, notes = segment(FlightSeries(t, cmd, swing, "s"))
    first = runs[0]
    assert first.run.startswith("x-step-1.2-") and first.cmd[-1] == 1.2
    assert any("pulse cut at its release" in n for n in notes)
