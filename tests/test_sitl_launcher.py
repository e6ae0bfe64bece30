"""ArduCopter SITL and PX4 SIH started by cotsuav: processes, names, flights."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cotsuav.control import build_controller
from cotsuav.dataset import read_dataset
from cotsuav.errors import ConfigError
from cotsuav.identification import ModelIdentifier, paper_model
from cotsuav.simulation.fly import Environment, FlightPlan, fly_batch
from cotsuav.stages import design_controller
from cotsuav.vehicles import check_vehicle_name, keeps_session, make_vehicle
from cotsuav.vehicles.launcher import ArduCopterSITL, wait_gone

from .sitl_common import ARDUCOPTER, needs_arducopter, needs_px4, px4_name, sitl_name

DATA = Path(__file__).parent / "data"

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402


def _heartbeat(url: str, timeout: float = 10.0):
    """The first autopilot HEARTBEAT on ``url`` (TCP: retried until the port listens)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            conn = mavutil.mavlink_connection(url, autoreconnect=False, retries=1)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
    try:
        while time.monotonic() < deadline:
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if msg is not None and msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
                return msg
        return None
    finally:
        conn.close()


@needs_arducopter
def test_arducopter_answers_then_stops_by_its_pid():
    with ArduCopterSITL(binary=ARDUCOPTER, instance=1) as sitl:
        assert sitl.url == "tcp:127.0.0.1:5770"
        pid, workdir = sitl.pid, sitl.workdir
        assert workdir.is_dir() and (workdir / "sitl.out").exists()
        assert _heartbeat(sitl.url) is not None
        assert sitl.poll() is None
    assert wait_gone(pid, 2.0)
    assert not workdir.exists()
    sitl.stop()  # a second stop does nothing


@needs_arducopter
def test_two_instances_answer_side_by_side(tmp_path):
    one = ArduCopterSITL(binary=ARDUCOPTER, instance=1, mass_kg=4.0)
    two = ArduCopterSITL(binary=ARDUCOPTER, instance=2, workdir=tmp_path / "two")
    with one, two:
        assert one.pid != two.pid and one.url != two.url
        assert _heartbeat(one.url) is not None
        assert _heartbeat(two.url) is not None
        assert (one.workdir / "frame.json").read_text() == '{"mass": 4.0}'
        assert "quad:frame.json" in one._command()  # noqa: SLF001 - relative to its cwd
    assert wait_gone(one.pid, 2.0) and wait_gone(two.pid, 2.0)
    assert (tmp_path / "two").is_dir()  # a given working directory is kept


def test_bad_binary_is_a_one_line_config_error(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="not an executable file"):
        ArduCopterSITL(binary=tmp_path / "nope")
    monkeypatch.delenv("COTSUAV_SITL_BINARY", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ConfigError, match="COTSUAV_SITL_BINARY") as err:
        ArduCopterSITL()
    assert "\n" not in str(err.value)


def test_names_and_options_are_checked_without_launching():
    check_vehicle_name("sitl?speedup=5&instance=1&mass_kg=4&fence_xy_m=30")
    check_vehicle_name("px4-sih?instance=2&mass_kg=1.2&altitude_m=3")
    assert keeps_session("sitl") and keeps_session("px4-sih?instance=1")
    for bad, what in (
        ("sitl?bogus=1", "unknown option 'bogus'"),
        ("sitl?speedup=fast", "speedup='fast'"),
        ("px4-sih?speedup=5", "unknown option 'speedup'"),
        ("sitl?altitude_m=x", "altitude_m='x'"),
    ):
        with pytest.raises(ConfigError, match=what):
            check_vehicle_name(bad)


@needs_px4
def test_px4_sih_waits_for_rest_in_a_band_its_estimate_can_meet():
    """PX4 SIH's estimate wanders more than the MAVLink default of 0.3 m: px4-sih takes 0.6 m
    unless told otherwise; nothing is launched until the first use."""
    from cotsuav.vehicles.sitl import make_sitl_vehicle

    wide = make_sitl_vehicle(px4_name(3))
    told = make_sitl_vehicle(px4_name(3, settle_tolerance_m=0.25))
    ardu = make_sitl_vehicle(sitl_name(3)) if os.access(ARDUCOPTER, os.X_OK) else None
    try:
        assert wide.opts.settle_tolerance_m == 0.6 and wide.process.pid is None
        assert told.opts.settle_tolerance_m == 0.25
        assert ardu is None or ardu.opts.settle_tolerance_m == 0.3
    finally:
        for v in (wide, told, ardu):
            if v is not None:
                v.close()


def test_cli_bad_option_is_one_line_exit_2(tmp_path):
    from cotsuav.identification.model_file import write_model

    model = write_model(paper_model(), tmp_path / "model.json")
    proc = subprocess.run(
        [sys.executable, "-m", "cotsuav", "fly", "--model", str(model), "--target", "1,0,2",
         "--vehicle", "sitl?bogus=1", "--out", str(tmp_path / "out")],
        cwd=os.path.dirname(os.path.dirname(__file__)), capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "unknown option 'bogus'" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@needs_arducopter
def test_payload_after_take_off_is_refused_before_launch():
    with make_vehicle(sitl_name(1)) as v:
        env = Environment(payload_kg=1.0, payload_at_s=5.0)
        with pytest.raises(ConfigError, match="frame mass from take-off"):
            fly_batch(v, None, FlightPlan(target=np.zeros(3)), env)
        assert v.process.pid is None  # nothing was started


def _controller(kind: str, dt: float):
    ctrl = design_controller(paper_model(), tune_pd_on="builtin" if kind == "pd" else None, seed=0)
    return build_controller(ctrl, kind, dt=dt)


def _fly(name: str, kind: str, plan: FlightPlan, env: Environment | None = None, **options):
    with make_vehicle(name, **options) as v:
        result = fly_batch(v, _controller(kind, v.dt), plan, env or Environment(seed=0))
        return result.metrics[0], v


ARDU_PLAN = FlightPlan(target=np.array([2.0, 1.0, 2.0]), band_m=0.08, hold_s=2.0, duration_s=40)


@needs_arducopter
def test_pd_flies_to_the_target_and_lands_on_arducopter_with_wind_and_payload(tmp_path):
    env = Environment(wind_speed_mps=2.0, wind_dir_deg=270.0, payload_kg=1.0, seed=0)
    with make_vehicle(sitl_name(1), keep_logs=tmp_path / "logs") as v:
        result = fly_batch(v, _controller("pd", v.dt), ARDU_PLAN, env)
        frame = (v.process.workdir / "frame.json").read_text()
        link = v.vehicle.link
        wind = link.get_param("SIM_WIND_SPD"), link.get_param("SIM_WIND_DIR")
        # the fence guard's braking: GUIDED's WPNAV_ACCEL (cm/s^2), read back in m/s^2
        brake, wpnav = v.autopilot_brake_mps2, link.get_param("WPNAV_ACCEL")
        pid = v.process.pid
    m = result.metrics[0]
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= 0.08
    assert frame == '{"mass": 4.0}'  # SITL's 3 kg quad plus the payload
    assert wind == pytest.approx((2.0, 270.0))
    assert wpnav is not None and 50 <= wpnav <= 1000 and brake == pytest.approx(wpnav / 100)
    assert wait_gone(pid, 2.0)
    assert list((tmp_path / "logs").glob("*.BIN"))  # the onboard log was kept


@needs_arducopter
def test_smc_flies_to_the_target_and_lands_on_arducopter_within_its_speeds():
    # WPNAV_SPEED_UP 40 cm/s, read back: the take-off climb (1 m/s otherwise) and the SMC's
    # z command (1.5 m/s u_max) stay at or below 0.4 m/s, where ArduCopter would fly past it.
    with make_vehicle(sitl_name(2, WPNAV_SPEED_UP=40)) as v:
        m = fly_batch(v, _controller("smc", v.dt), ARDU_PLAN, Environment(seed=0)).metrics[0]
        speeds = v.autopilot_speeds_mps
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= 0.08
    assert speeds[1] == pytest.approx(0.4)
    assert 0.3 < m["max_command_mps"]["z"] <= 0.4 + 1e-6


#: PX4 SIH's GPS-fused position estimate wanders by 0.1-0.3 m (README, "Field numbers on SITL"):
#: the landing rule on that estimate gets a band and hold it can meet; ArduCopter gets the paper's.
PX4_PLAN = FlightPlan(target=np.array([1.0, 0.5, 2.0]), band_m=0.15, hold_s=1.0, duration_s=60)


@needs_px4
def test_pd_flies_to_the_target_and_lands_on_px4_sih(tmp_path):
    m, v = _fly(px4_name(1), "pd", PX4_PLAN, keep_logs=tmp_path)
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= PX4_PLAN.band_m
    assert wait_gone(v.process.pid, 2.0)
    assert list(tmp_path.glob("*.ulg"))


@needs_px4
def test_smc_flies_to_the_target_and_lands_on_px4_sih():
    m, _ = _fly(px4_name(2), "smc", PX4_PLAN)
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= PX4_PLAN.band_m


@needs_px4
def test_smc_designed_on_px4_sihs_own_dipole_model_lands_there():
    # The whole method on the autopilot: x and z identified from campaigns acquired on PX4 SIH
    # at its defaults (tests/data; y as x), both first order with a slow dipole (its velocity
    # integrator's creep), the SMC designed on them and flown on PX4 SIH.
    df = pd.concat(
        [read_dataset(DATA / f"px4_sih_{a}.parquet") for a in ("x_echo", "z_quick")],
        ignore_index=True,
    )
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    model["axes"]["y"] = model["axes"]["x"]
    assert {model["axes"][a]["structure"] for a in "xz"} == {"first_order_dipole"}
    ctrl = design_controller(model, tune_pd_on=None, seed=0)
    with make_vehicle(px4_name(2)) as v:
        smc = build_controller(ctrl, "smc", dt=v.dt)
        m = fly_batch(v, smc, PX4_PLAN, Environment(seed=0)).metrics[0]
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= PX4_PLAN.band_m
