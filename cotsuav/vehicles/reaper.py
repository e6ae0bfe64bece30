"""Stop a simulator whose owner died without stopping it.

A launcher (:mod:`.launcher`) stops its simulator on :meth:`~.launcher.SitlProcess.stop`, on
leaving its ``with`` block and at interpreter exit. A process killed outright does none of
these (SIGKILL; SIGTERM too where nothing handles it: Python then runs no ``atexit``), and its
simulator would run on, holding its ports and scratch directory. So each launcher starts this
reaper beside its simulator, in a session of its own (a signal to the owner's process group
does not reach it), holding the read end of a pipe whose write end only the owner holds.
The owner writes :data:`RELEASE` before it stops the simulator itself; end of file without
it means the owner is gone, and the reaper stops the simulator's process group (SIGTERM,
then SIGKILL after the timeout) and removes the scratch directory the launcher created.

It acts only on the group it was started for: the group leader must still be the process
started at the recorded start time (``/proc/PID/stat``), so a process id reused since is
never signalled. Standard library only: it runs as a script (``python -I reaper.py FD PGID
START TIMEOUT [WORKDIR]``), without importing the package.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
import time
from pathlib import Path

#: The byte the owner writes when it stops the simulator itself.
RELEASE = b"r"


def start_time(pid: int) -> str | None:
    """The process's start time (clock ticks since boot, ``/proc/PID/stat`` field 22), or None
    where there is no such process or no ``/proc``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[-1].split()[19]  # fields after the name start at field 3


def stop_group(pgid: int, started: str, timeout_s: float) -> None:
    """SIGTERM to the process group ``pgid`` whose leader started at ``started``, then
    SIGKILL to what is left after ``timeout_s``."""
    if start_time(pgid) != started:
        return  # gone already, or the id belongs to another process now
    for sig, wait_s in ((signal.SIGTERM, timeout_s), (signal.SIGKILL, 0.0)):
        try:
            os.killpg(pgid, sig)
        except (ProcessLookupError, PermissionError):
            return
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and _group_alive(pgid):
            time.sleep(0.05)


def _group_alive(pgid: int) -> bool:
    """Whether the group's leader still runs (a zombie, waiting for its new parent to reap
    it, has ended)."""
    try:
        state = Path(f"/proc/{pgid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def main(argv: list[str]) -> int:
    fd, pgid, started, timeout_s = int(argv[0]), int(argv[1]), argv[2], float(argv[3])
    workdir = argv[4] if len(argv) > 4 else None
    try:
        got = os.read(fd, 1)  # blocks until the owner writes or is gone
    except OSError:
        got = b""
    if got == RELEASE:
        return 0
    stop_group(pgid, started, timeout_s)
    if workdir:
        shutil.rmtree(workdir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
