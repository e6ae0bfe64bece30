"""A simulator outlives no owner: the reaper stops it when its owner dies unannounced.

The "simulator" is a shell script that sleeps (the launcher needs an executable, not
ArduCopter), started by an owner process that is then killed the way a library user's script
can be: SIGKILL, or SIGTERM with Python's default (no ``atexit``).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cotsuav.vehicles import reaper
from cotsuav.vehicles.launcher import wait_gone

from .sitl_common import ARDUCOPTER, needs_arducopter

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

OWNER = """
import sys, time
from cotsuav.vehicles.launcher import ArduCopterSITL
workdir = sys.argv[4] if len(sys.argv) > 4 else None
sim = ArduCopterSITL(binary=sys.argv[1], instance=int(sys.argv[3]), workdir=workdir).start()
print(sim.pid, sim.workdir, sim._reaper[0].pid, flush=True)
if sys.argv[2] == "stop":
    sim.stop()
    print(sim._reaper[0].returncode, flush=True)
time.sleep(120)
"""


@pytest.fixture
def fake_binary(tmp_path: Path) -> Path:
    path = tmp_path / "fake-arducopter"
    path.write_text("#!/bin/sh\nexec sleep 300\n")
    path.chmod(0o755)
    return path


def _owner(tmp_path: Path, binary: Path, mode: str, workdir: Path | None = None, instance: int = 9):
    script = tmp_path / "owner.py"
    script.write_text(OWNER)
    args = [sys.executable, str(script), str(binary), mode, str(instance)]
    args += [str(workdir)] if workdir else []
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    sim_pid, sim_dir, reaper_pid = proc.stdout.readline().split()
    return proc, int(sim_pid), Path(sim_dir), int(reaper_pid)


def _gone_soon(path: Path, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while path.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return not path.exists()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_owner_killed_outright_its_simulator_and_scratch_go_with_it(tmp_path, fake_binary, sig):
    proc, sim_pid, sim_dir, reaper_pid = _owner(tmp_path, fake_binary, "run")
    try:
        assert not wait_gone(sim_pid, 0.2) and sim_dir.is_dir()  # running, before
        proc.send_signal(sig)
        assert proc.wait(timeout=10) == -sig  # died without its own stop
        assert wait_gone(sim_pid, 10.0)
        assert _gone_soon(sim_dir)
        assert wait_gone(reaper_pid, 5.0)
    finally:
        proc.kill()
        reaper.stop_group(sim_pid, reaper.start_time(sim_pid) or "", 0.0)


def test_a_given_workdir_is_kept_when_the_owner_dies(tmp_path, fake_binary):
    kept = tmp_path / "mine"
    proc, sim_pid, sim_dir, reaper_pid = _owner(tmp_path, fake_binary, "run", workdir=kept)
    try:
        assert sim_dir == kept.resolve()
        proc.kill()
        proc.wait(timeout=10)
        assert wait_gone(sim_pid, 10.0)
        assert wait_gone(reaper_pid, 10.0)  # done: a directory it removes is gone by now
        assert (kept / "sitl.out").is_file()
    finally:
        reaper.stop_group(sim_pid, reaper.start_time(sim_pid) or "", 0.0)


def test_a_stop_by_the_owner_releases_the_reaper(tmp_path, fake_binary):
    proc, sim_pid, sim_dir, reaper_pid = _owner(tmp_path, fake_binary, "stop")
    try:
        assert proc.stdout.readline().strip() == "0"  # the reaper exited, released
        assert wait_gone(sim_pid, 0.5) and not sim_dir.exists()
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_the_reaper_signals_no_process_that_took_the_id_since():
    other = subprocess.Popen(["sleep", "30"], start_new_session=True)
    try:
        started = reaper.start_time(other.pid)
        assert started is not None
        reaper.stop_group(other.pid, str(int(started) + 1), 0.5)  # not the one recorded
        assert other.poll() is None
        reaper.stop_group(other.pid, started, 2.0)
        assert other.wait(timeout=5) == -signal.SIGTERM
    finally:
        other.kill()
        other.wait()


@needs_arducopter
def test_arducopter_sitl_goes_with_an_owner_killed_outright(tmp_path):
    proc, sim_pid, sim_dir, _ = _owner(tmp_path, ARDUCOPTER, "run", instance=1)
    try:
        time.sleep(1.0)  # SITL up, waiting for its MAVLink client
        assert not wait_gone(sim_pid, 0.2) and (sim_dir / "eeprom.bin").exists()
        proc.kill()
        proc.wait(timeout=10)
        assert wait_gone(sim_pid, 10.0)
        assert _gone_soon(sim_dir)
    finally:
        proc.kill()
        reaper.stop_group(sim_pid, reaper.start_time(sim_pid) or "", 0.0)
