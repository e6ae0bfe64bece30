"""Faults on a SITL vehicle: the link dropped, Ctrl-C, the simulator killed under us."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cotsuav.control import build_controller, write_controller
from cotsuav.errors import VehicleError
from cotsuav.identification import paper_model
from cotsuav.identification.model_file import write_model
from cotsuav.simulation.fly import FlightPlan, fly_batch
from cotsuav.stages import design_controller
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.launcher import wait_gone

from .sitl_common import ARDUCOPTER, needs_arducopter, sigint_at_default, sitl_name

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import DFReader, mavutil  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
GUIDED, LAND = 4, 9


@needs_arducopter
def test_link_dropped_mid_flight_the_autopilot_holds_and_cotsuav_says_so():
    ctrl = design_controller(paper_model(), tune_pd_on=None)
    plan = FlightPlan(target=np.array([6.0, 0.0, 2.0]), hold_s=2.0, duration_s=30)
    v = make_vehicle(sitl_name(2))
    try:
        dropped = []

        def drop(t, pos, cmd):  # close the TCP connection under the vehicle, mid-move
            if t > 1.0 and not dropped:
                dropped.append(time.monotonic())
                v.vehicle.link._conn.close()  # noqa: SLF001

        with pytest.raises(VehicleError) as err:
            fly_batch(v, build_controller(ctrl, "smc", dt=v.dt), plan, on_step=drop)
        raised_after = time.monotonic() - dropped[0]
        message = str(err.value)
        assert "\n" not in message and ("link" in message or "telemetry lost" in message)
        assert raised_after < 15.0
        # The autopilot, reached on a new connection, still flies GUIDED and has stopped by
        # itself (its GUID_TIMEOUT, 3 s of vehicle time: 0.6 s of wall time at speedup 5).
        conn = mavutil.mavlink_connection(v.url, autoreconnect=False, retries=5)
        try:
            modes, speeds = [], []
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                msg = conn.recv_match(
                    type=["HEARTBEAT", "LOCAL_POSITION_NED"], blocking=True, timeout=1.0
                )
                if msg is None:
                    continue
                if msg.get_type() == "HEARTBEAT" and msg.autopilot == 3:
                    modes.append((msg.custom_mode, bool(msg.base_mode & 128)))
                elif msg.get_type() == "LOCAL_POSITION_NED":
                    speeds.append(np.hypot(msg.vx, msg.vy))
        finally:
            conn.close()
        assert modes and all(m == (GUIDED, True) for m in modes), modes
        assert len(speeds) > 20 and max(speeds[-20:]) < 0.3, speeds[-20:]
    finally:
        try:
            v.close()
        except VehicleError:
            pass  # the dead link cannot land it; the process is stopped all the same
    assert wait_gone(v.process.pid, 2.0)


def _cli_fly(tmp_path: Path, instance: int) -> tuple[subprocess.Popen, Path]:
    model = write_model(paper_model(), tmp_path / "model.json")
    # A controller file: without one, fly would first tune the PD on the SITL itself.
    ctrl = write_controller(
        design_controller(paper_model(), tune_pd_on="builtin"), tmp_path / "controller.json"
    )
    out = tmp_path / "out"
    cmd = [
        sys.executable, "-m", "cotsuav", "fly", "--model", str(model), "--controller", "pd",
        "--controller-file", str(ctrl),
        "--target", "3,0,2", "--hold", "100", "--duration", "150",
        "--vehicle", sitl_name(instance), "--out", str(out),
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_at_default,
    )
    return proc, out


def _sitl_child(parent: int, timeout: float = 30.0) -> tuple[int, Path]:
    """The ArduCopter process the CLI started (a child of ``parent``) and its directory."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                argv0 = (entry / "cmdline").read_bytes().split(b"\0")[0].decode()
            except (OSError, IndexError, ValueError):
                continue
            if ppid == parent and argv0 == str(ARDUCOPTER):
                return int(entry.name), Path(os.readlink(entry / "cwd"))
        time.sleep(0.1)
    raise AssertionError("the CLI started no ArduCopter process")


def _wait_airborne(workdir: Path, timeout: float = 60.0) -> None:
    """Until the onboard log exists (it starts at arming), then 2 s more (climbing, moving)."""
    deadline = time.monotonic() + timeout
    while not list(workdir.glob("logs/*.BIN")):
        assert time.monotonic() < deadline, "never armed"
        time.sleep(0.1)
    time.sleep(2.0)


@needs_arducopter
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_mid_flight_lands_stops_sitl_and_exits(tmp_path, sig, code):
    """Ctrl-C, or SIGTERM (a service manager's, a CI's timeout): Python's default for SIGTERM
    is to die at once, leaving the SITL it started running and the vehicle flying."""
    proc, out = _cli_fly(tmp_path, 1)
    try:
        pid, workdir = _sitl_child(proc.pid)
        _wait_airborne(workdir)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr
    assert wait_gone(pid, 2.0)
    assert not workdir.exists()
    # Its onboard log, kept in the output folder: the last setpoints were zero, then LAND.
    logs = sorted(out.glob("*.BIN"))
    assert logs, list(out.iterdir()) if out.exists() else "no output folder"
    log = DFReader.DFReader_binary(str(logs[-1]))
    modes, guip = [], []
    while (msg := log.recv_match(type=["MODE", "GUIP"])) is not None:
        if msg.get_type() == "MODE":
            modes.append(int(msg.Mode))
        else:
            guip.append((msg.vX, msg.vY, msg.vZ))
    assert GUIDED in modes and modes[-1] == LAND, modes
    assert np.allclose(guip[-1], 0.0), guip[-5:]


@needs_arducopter
def test_sitl_killed_under_us_is_a_one_line_error(tmp_path):
    proc, _ = _cli_fly(tmp_path, 2)
    try:
        pid, workdir = _sitl_child(proc.pid)
        _wait_airborne(workdir)
        os.kill(pid, signal.SIGKILL)  # the simulator the CLI under test started
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2, stderr
    assert "Traceback" not in stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, stderr
    assert "ArduCopter SITL" in lines[0] and "exited with code -9" in lines[0], lines[0]
