"""Start and stop an autopilot simulator process: ArduCopter SITL and PX4 SITL with SIH.

Each launcher starts one binary in a scratch working directory of its own (a fresh
``tempfile.mkdtemp`` unless one is given), in a new session (its own process group, so the
simulator's children go with it), with its output in ``DIR/sitl.out``. It exposes the
pymavlink connection string (:attr:`SitlProcess.url`) and the process id
(:attr:`SitlProcess.pid`), and stops exactly the process group it started, by that id:
SIGTERM, then SIGKILL after ``stop_timeout_s``. It is a context manager; :meth:`stop` is safe
to call twice and is registered with :mod:`atexit`; a reaper beside it (:mod:`.reaper`) stops
the group if the owning process dies without stopping it (SIGKILL, an unhandled SIGTERM). A
scratch directory it created is removed on stop; a given one is kept.

The binary is ``binary=PATH``, else the environment variable (``COTSUAV_SITL_BINARY`` for
ArduCopter, ``COTSUAV_PX4_BINARY`` for PX4), else ``arducopter`` / ``px4`` on ``PATH``.

* :class:`ArduCopterSITL`: ``arducopter --model quad --speedup S --defaults DEFAULTS -I N -w
  --serial1 none: --serial2 none:``; MAVLink on TCP 127.0.0.1:5760+10N (it waits for that
  client before its clock starts). ``mass_kg`` writes ``frame.json`` into the scratch
  directory and flies ``--model quad:frame.json`` (relative: an absolute path panics).
* :class:`~.px4_launcher.PX4SIH`: ``px4 -d -w SCRATCH -i N ROMFS`` (``ROMFS`` =
  ``binary/../etc``) with ``PX4_SIM_MODEL=sihsim_quadx PX4_SIMULATOR=sihsim`` (and
  ``PX4_PARAM_<NAME>``); real time; its offboard link sends to UDP 14540+N, where cotsuav
  listens (``udpin:127.0.0.1:14540+N``).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import ConfigError, VehicleError
from . import reaper

#: Name of the simulator's output file (stdout and stderr) in its working directory.
OUTPUT_FILE = "sitl.out"


def find_binary(
    binary: str | os.PathLike[str] | None, env_var: str, name: str, option: str
) -> Path:
    """The simulator binary: ``binary``, else ``$env_var``, else ``name`` on ``PATH``.

    Raises
    ------
    ConfigError
        When none is found, or the one named is not an executable file; the message names
        the option and the environment variable to set.
    """
    hint = f"set the vehicle option {option}=PATH or the environment variable {env_var}"
    if binary is None:
        binary = os.environ.get(env_var) or None
        source = f"${env_var}" if binary else None
    else:
        source = option
    if binary is None:
        found = shutil.which(name)
        if found is None:
            raise ConfigError(f"{name}: simulator binary not found on PATH ({hint})")
        return Path(found).resolve()
    path = Path(binary).expanduser()
    if not path.is_file() or not os.access(path, os.X_OK):
        raise ConfigError(f"{path}: not an executable file (from {source}; {hint})")
    return path.resolve()


class SitlProcess:
    """One simulator process in its own scratch directory and process group.

    Subclasses set :attr:`name` and implement :meth:`_command`, :meth:`_environment` and
    :attr:`url`.

    Parameters
    ----------
    binary : path, optional
        The simulator binary (see module docstring for the lookup).
    instance : int
        Instance number N (ports and lock files are offset by it); 0 to 9.
    workdir : path, optional
        Working directory; default a fresh temporary one, removed on :meth:`stop`.
    stop_timeout_s : float
        Wait after SIGTERM before SIGKILL (s).
    """

    #: Shown in messages (the binary's family).
    name = "simulator"
    #: Environment variable naming the binary.
    env_var = ""
    #: Binary looked up on PATH.
    default_binary = ""

    def __init__(
        self,
        binary: str | os.PathLike[str] | None = None,
        instance: int = 0,
        workdir: str | os.PathLike[str] | None = None,
        stop_timeout_s: float = 5.0,
    ) -> None:
        if not isinstance(instance, int) or not 0 <= instance <= 9:
            raise ConfigError(f"{self.name}: instance must be an integer 0-9, got {instance!r}")
        self.binary = find_binary(binary, self.env_var, self.default_binary, "binary")
        self.instance = instance
        self.stop_timeout_s = float(stop_timeout_s)
        self._given_workdir = None if workdir is None else Path(workdir)
        self.workdir: Path | None = None
        self._proc: subprocess.Popen | None = None
        self._out = None
        self._stopped = False
        self._reaper: tuple[subprocess.Popen, int] | None = None

    # -- what each simulator differs in ---------------------------------------------
    @property
    def url(self) -> str:
        """The pymavlink connection string of its MAVLink link."""
        raise NotImplementedError

    def _command(self) -> list[str]:
        raise NotImplementedError

    def _environment(self) -> dict[str, str]:
        return dict(os.environ)

    def _prepare(self, workdir: Path) -> None:
        """Write files the simulator reads from its working directory."""

    # -- life cycle -------------------------------------------------------------------
    @property
    def pid(self) -> int | None:
        """Process id (also its process group id), or None before :meth:`start`."""
        return None if self._proc is None else self._proc.pid

    def start(self) -> SitlProcess:
        """Start the process (once); returns self."""
        if self._proc is not None:
            return self
        if self._given_workdir is not None:
            self._given_workdir.mkdir(parents=True, exist_ok=True)
            self.workdir = self._given_workdir.resolve()
        else:
            self.workdir = Path(tempfile.mkdtemp(prefix=f"cotsuav-{self.default_binary}-"))
        self._prepare(self.workdir)
        self._out = open(self.workdir / OUTPUT_FILE, "wb")  # noqa: SIM115 (closed in stop)
        try:
            self._proc = subprocess.Popen(
                self._command(),
                cwd=self.workdir,
                env=self._environment(),
                stdin=subprocess.DEVNULL,
                stdout=self._out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
        except OSError as exc:
            self._out.close()
            self._remove_workdir()
            raise ConfigError(f"{self.binary}: cannot start ({exc.strerror})") from None
        atexit.register(self.stop)
        self._reaper = _start_reaper(self._proc.pid, self.stop_timeout_s, self._scratch())
        return self

    def poll(self) -> int | None:
        """The exit code if the process has ended, else None."""
        return None if self._proc is None else self._proc.poll()

    def dead_reason(self) -> str | None:
        """One line naming the binary, its exit code and its last output line, if it has
        ended (None while it runs or before it started)."""
        code = self.poll()
        if code is None or self._stopped:
            return None
        return (
            f"{self.name} ({self.binary}) exited with code {code}; last output: "
            f"{self.last_output_line()!r}"
        )

    def check_alive(self) -> None:
        """Raise :class:`VehicleError` if the process has ended by itself."""
        reason = self.dead_reason()
        if reason is not None:
            raise VehicleError(reason)

    def last_output_line(self) -> str:
        """The last non-empty line of the output file ('' if none)."""
        if self.workdir is None:
            return ""
        try:
            data = (self.workdir / OUTPUT_FILE).read_bytes()[-4096:]
        except OSError:
            return ""
        lines = [ln.strip() for ln in data.decode("utf-8", "replace").splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    def logs(self) -> list[Path]:
        """Its onboard log files, oldest first."""
        return []

    def stop(self, copy_logs_to: str | os.PathLike[str] | None = None) -> int | None:
        """Stop the process group started (SIGTERM, then SIGKILL after ``stop_timeout_s``),
        copy its onboard logs into ``copy_logs_to`` (if given), and remove a scratch
        directory it created. Safe twice; returns the exit code."""
        if self._stopped:
            return None if self._proc is None else self._proc.returncode
        self._stopped = True
        atexit.unregister(self.stop)
        code = None
        try:
            _release(self._reaper)  # stopped here: the reaper has nothing to do
            if self._proc is not None:
                code = self._terminate(self._proc)
        finally:
            if self._out is not None:
                self._out.close()
            if copy_logs_to is not None:
                self.copy_logs(copy_logs_to)
            if self._given_workdir is None:
                self._remove_workdir()
        return code

    def copy_logs(self, folder: str | os.PathLike[str]) -> list[Path]:
        """Copy the onboard logs into ``folder`` (created if needed); the copies' paths. A
        log never replaces one already there (:func:`free_name`): every ArduCopter SITL
        flight's first log is ``00000001.BIN``, and a second ``acquire`` into one folder
        used to overwrite the first flight's."""
        found = self.logs()
        if not found:
            return []
        dest = Path(folder)
        dest.mkdir(parents=True, exist_ok=True)
        copies = []
        for src in found:
            target = free_name(dest / src.name)
            shutil.copy2(src, target)
            copies.append(target)
        return copies

    def _terminate(self, proc: subprocess.Popen) -> int | None:
        pgid = proc.pid  # start_new_session: the process leads a group of its own id
        if proc.poll() is None:
            self._signal_group(pgid, signal.SIGTERM)
            try:
                proc.wait(timeout=self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                self._signal_group(pgid, signal.SIGKILL)
                proc.wait(timeout=self.stop_timeout_s)
        # Children left in its group (the leader gone first) get the same end.
        self._signal_group(pgid, signal.SIGKILL)
        return proc.returncode

    @staticmethod
    def _signal_group(pgid: int, sig: int) -> None:
        try:
            os.killpg(pgid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def _scratch(self) -> Path | None:
        """The working directory if this launcher created it (removed with it)."""
        return self.workdir if self._given_workdir is None else None

    def _remove_workdir(self) -> None:
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> SitlProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(binary={str(self.binary)!r}, instance={self.instance})"


class ArduCopterSITL(SitlProcess):
    """ArduCopter SITL (``--model quad``), MAVLink on TCP 127.0.0.1:5760+10N.

    Parameters
    ----------
    binary, instance, workdir, stop_timeout_s
        See :class:`SitlProcess`; the binary is looked up in ``$COTSUAV_SITL_BINARY``, then
        ``arducopter`` on PATH.
    defaults : path, optional
        Parameter defaults file (``--defaults``); default ``copter.parm`` beside the binary,
        if there is one.
    speedup : float
        Simulation speed over wall time (``--speedup``); 1 to 20.
    mass_kg : float, optional
        Frame mass (kg) flown (``frame.json`` ``{"mass": M}``; SITL's quad is 3.0 kg); the
        autopilot is not told and learns its hover throttle.
    """

    name = "ArduCopter SITL"
    env_var = "COTSUAV_SITL_BINARY"
    default_binary = "arducopter"
    #: Frame mass of SITL's ``quad`` model (kg).
    DEFAULT_MASS_KG = 3.0

    def __init__(
        self,
        binary: str | os.PathLike[str] | None = None,
        instance: int = 0,
        workdir: str | os.PathLike[str] | None = None,
        defaults: str | os.PathLike[str] | None = None,
        speedup: float = 5.0,
        mass_kg: float | None = None,
        stop_timeout_s: float = 5.0,
    ) -> None:
        super().__init__(binary, instance, workdir, stop_timeout_s)
        if not 1 <= float(speedup) <= 20:
            raise ConfigError(f"{self.name}: speedup must be in [1, 20], got {speedup}")
        if mass_kg is not None and not 0 < float(mass_kg) < 100:
            raise ConfigError(f"{self.name}: mass_kg must be in (0, 100) kg, got {mass_kg}")
        self.speedup = float(speedup)
        self.mass_kg = None if mass_kg is None else float(mass_kg)
        if defaults is None:
            beside = self.binary.parent / "copter.parm"
            self.defaults = beside if beside.is_file() else None
        else:
            self.defaults = Path(defaults).expanduser().resolve()
            if not self.defaults.is_file():
                raise ConfigError(f"{self.defaults}: defaults file not found (option defaults)")

    @property
    def port(self) -> int:
        """Its MAVLink TCP port (5760 + 10 N)."""
        return 5760 + 10 * self.instance

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def _prepare(self, workdir: Path) -> None:
        if self.mass_kg is not None:
            (workdir / "frame.json").write_text(json.dumps({"mass": self.mass_kg}))

    def _command(self) -> list[str]:
        model = "quad" if self.mass_kg is None else "quad:frame.json"  # relative to cwd
        cmd = [str(self.binary), "--model", model, "--speedup", f"{self.speedup:g}"]
        if self.defaults is not None:
            cmd += ["--defaults", str(self.defaults)]
        return cmd + ["-I", str(self.instance), "-w", "--serial1", "none:", "--serial2", "none:"]

    def logs(self) -> list[Path]:
        """Its onboard DataFlash logs (``logs/*.BIN``)."""
        return sorted(self.workdir.glob("logs/*.BIN")) if self.workdir else []


def free_name(path: Path) -> Path:
    """``path``, or where a file is there already the first free ``stem-N.suffix`` (N = 2,
    3, ...)."""
    n = 2
    out = path
    while out.exists():
        out = path.with_name(f"{path.stem}-{n}{path.suffix}")
        n += 1
    return out


def _start_reaper(
    pid: int, timeout_s: float, workdir: Path | None
) -> tuple[subprocess.Popen, int] | None:
    """Start the reaper of the process group ``pid`` (:mod:`.reaper`): it and the write end
    of its pipe, or None where the process's start time cannot be read (no ``/proc``)."""
    started = reaper.start_time(pid)
    if started is None:
        return None
    read_end, write_end = os.pipe()  # both non-inheritable: no other child holds them
    args = [str(read_end), str(pid), started, repr(timeout_s)]
    try:
        proc = subprocess.Popen(
            [sys.executable, "-I", reaper.__file__, *args, *([str(workdir)] if workdir else [])],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            pass_fds=(read_end,),
            start_new_session=True,  # a signal to our process group does not reach it
        )
    except OSError:
        os.close(write_end)
        return None
    finally:
        os.close(read_end)
    return proc, write_end


def _release(handle: tuple[subprocess.Popen, int] | None) -> None:
    """Tell the reaper its process is stopped by its owner, and reap it."""
    if handle is None:
        return
    proc, write_end = handle
    try:
        os.write(write_end, reaper.RELEASE)
    except OSError:
        pass  # it has ended already
    finally:
        os.close(write_end)
    try:
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def wait_gone(pid: int, timeout: float = 5.0) -> bool:
    """Whether process ``pid`` is gone (or a zombie) within ``timeout`` s (for tests)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][:1]
        except OSError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False
