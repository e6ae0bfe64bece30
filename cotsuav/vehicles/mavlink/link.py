"""One MAVLink 2 connection, owned by a background I/O thread.

The thread is the only user of the pymavlink connection's receive side; every send goes
through one lock. It

* finds the autopilot (the first heartbeat whose ``autopilot`` is ArduPilot or PX4) and
  remembers its system and component ids, which every command then addresses;
* keeps the latest LOCAL_POSITION_NED (NED, with its ``time_boot_ms``), ATTITUDE yaw,
  heartbeat, COMMAND_ACKs and STATUSTEXTs, and records every LOCAL_POSITION_NED sample and
  every velocity setpoint sent (with its time on the autopilot's clock) and, where the
  autopilot streams it, every POSITION_TARGET_LOCAL_NED it sends back (the setpoint its
  position controller used, on its own clock) in bounded buffers of ``record_s`` seconds, so
  experiments are logged at the telemetry rate;
* estimates the offset between the autopilot's clock and the local clock from the
  telemetry (:mod:`.clock`), and sends the setpoint stream at fixed slots of that clock;
* applies the safety rules at every slot, whatever the main thread is doing: a moving
  velocity command not renewed for ``command_timeout_s`` turns into a position hold where
  the vehicle then is (a zero-velocity stream, the rest's or the landing's, stays one);
  telemetry older than ``telemetry_timeout_s`` or a position outside the fence box sends
  zero velocity at once and raises a flag the vehicle turns into
  :class:`~cotsuav.errors.SafetyStop`; so does a downward range finder's reading under the
  fence floor (DISTANCE_SENSOR, where the autopilot streams one), the estimate
  notwithstanding.

Its commands, parameters and message intervals (a request and the answer the thread records)
are in :mod:`.commands`; pymavlink and its constants come from :mod:`.wire`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from ...errors import VehicleError
from .clock import ClockOffset
from .commands import Exchanges, decode_param
from .fence import RangeFloor
from .frames import (
    FRAME_LOCAL_NED,
    TYPE_MASK_POSITION_YAW,
    TYPE_MASK_VELOCITY,
    TYPE_MASK_VELOCITY_YAW,
)
from .wire import AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4, mav, open_connection

#: Default span (s) of the telemetry and setpoint recording buffers.
RECORD_S = 1200.0


@dataclass(frozen=True)
class Telemetry:
    """One LOCAL_POSITION_NED sample: autopilot time (ms), NED position (m) and velocity (m/s),
    and the local monotonic time (s) it was received."""

    time_boot_ms: int
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    received: float


@dataclass(frozen=True)
class Echo:
    """One POSITION_TARGET_LOCAL_NED: the setpoint the autopilot's position controller used at
    ``time_boot_ms`` (its clock, ms): its velocity (NED, m/s; NaN read as 0) and whether it held
    a position (any position field set), whose velocity is the controller's own, not ours."""

    time_boot_ms: int
    velocity_ned: np.ndarray
    position_held: bool


class Link(Exchanges):
    """A MAVLink connection with its I/O thread (see module docstring).

    Parameters
    ----------
    url : str
        pymavlink connection string (``tcp:HOST:PORT``, ``udpin:HOST:PORT``, a serial device).
    rate_hz : float
        Setpoint rate (Hz).
    telemetry_timeout_s, command_timeout_s : float
        Safety timeouts (s), see module docstring.
    key : bytes, optional
        MAVLink 2 signing key (32 bytes): outgoing messages are signed and incoming ones
        without a valid signature are rejected.
    source_system, source_component : int
        Our MAVLink ids.
    record_s : float
        Span of the recording buffers (s at the nominal rates): the last
        ``record_s * telemetry_hz`` telemetry samples and ``2 record_s * rate_hz`` setpoints
        are kept (see :meth:`recorded_since`).
    """

    def __init__(
        self,
        url: str,
        rate_hz: float = 20.0,
        telemetry_timeout_s: float = 0.5,
        command_timeout_s: float = 0.5,
        key: bytes | None = None,
        telemetry_hz: float = 50.0,
        source_system: int = 255,
        source_component: int = 190,
        record_s: float = RECORD_S,
    ) -> None:
        self.url = url
        self.dt = 1.0 / rate_hz
        self.telemetry_timeout_s = telemetry_timeout_s
        # Telemetry is lost once no sample has come for the timeout, counted from when the
        # next sample was due: so the hold goes out within the timeout of the loss itself.
        self._stale_after_s = max(telemetry_timeout_s - 1.0 / telemetry_hz, 0.0)
        self.command_timeout_s = command_timeout_s
        self._conn = open_connection(url, source_system, source_component)
        if key is not None:
            self._conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
        self.signed = key is not None
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._stop = threading.Event()
        # what the autopilot told us
        self.target_system: int | None = None
        self.target_component: int | None = None
        self.autopilot: int | None = None
        self.unsupported: tuple[int, int] | None = None
        self.heartbeat = None
        self.telemetry: Telemetry | None = None
        self.telemetry_count = 0
        #: Every LOCAL_POSITION_NED sample kept (bounded), oldest first.
        self.samples: deque[Telemetry] = deque(maxlen=max(1, int(record_s * telemetry_hz)))
        #: Every setpoint sent once the autopilot clock is known (bounded), oldest first:
        #: (autopilot time (s), velocity sent (NED, m/s; zero for a position setpoint)).
        self.sent: deque[tuple[float, np.ndarray]] = deque(
            maxlen=max(1, int(2 * record_s * rate_hz))
        )
        #: Every POSITION_TARGET_LOCAL_NED received (bounded), oldest first: the autopilot's own
        #: record of the setpoint in force, :class:`Echo`.
        self.echoes: deque[Echo] = deque(maxlen=max(1, int(record_s * telemetry_hz)))
        self.yaw_rad: float | None = None
        self.statustexts: deque[str] = deque(maxlen=50)
        self.rejected = 0
        self._acks: dict[int, tuple[int, float]] = {}
        self._params: dict[str, tuple[float, float, int]] = {}  # name -> (value, received, type)
        self._clock = ClockOffset()
        # what we stream
        self._mode: str | None = None  # None, "position" or "velocity"
        self._position_ned = np.zeros(3)
        self._velocity_ned = np.zeros(3)
        self._commanded_at = 0.0
        self.yaw_target_rad = 0.0
        self.fixed_yaw = True
        self.fence_ned: tuple[np.ndarray, np.ndarray] | None = None
        self._slot_ap: float | None = None
        self._slot_local = 0.0
        self.slots = 0
        self.last_sent_ned = np.zeros(3)
        self.telemetry_lost = False
        self.fence_breach: np.ndarray | None = None
        #: The fence floor held on a downward range finder's readings (:class:`.fence.RangeFloor`).
        self.range_floor = RangeFloor()
        #: The range (m) whose reading made the breach, when the range finder made it.
        self.breach_range_m: float | None = None
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="cotsuav-mavlink", daemon=True)
        self._thread.start()

    @property
    def _offset(self) -> float | None:
        """The clock offset estimate (s, :mod:`.clock`): local time minus autopilot time."""
        return self._clock.value

    @property
    def bytewise_params(self) -> bool:
        """Whether parameter values travel as their bits (PX4) rather than cast (ArduPilot)."""
        return self.autopilot == AUTOPILOT_PX4

    # -- main-thread API ------------------------------------------------------------
    def wait_for(self, predicate, timeout: float) -> bool:
        """Wait until ``predicate()`` holds (True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                self._raise_thread_error()
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
        return True

    def send(self, method: str, *args: object) -> None:
        """Call ``mav.<method>(*args)`` under the send lock."""
        with self._send_lock:
            getattr(self._conn.mav, method)(*args)

    def stream_position(self, position_ned: np.ndarray) -> None:
        """Stream position setpoints (NED, m) with the fixed yaw at every slot."""
        with self._cond:
            self._position_ned = np.asarray(position_ned, float).copy()
            self._start_stream("position")

    def stream_velocity(self, velocity_ned: np.ndarray) -> None:
        """Stream this velocity (NED, m/s) from the next slot on; renews the command."""
        with self._cond:
            self._velocity_ned = np.asarray(velocity_ned, float).copy()
            self._commanded_at = time.monotonic()
            self._start_stream("velocity")

    def stop_stream(self) -> None:
        """Stop the setpoint stream (the last velocity sent is then zero, see
        :meth:`hold_zero`)."""
        with self._cond:
            self._mode = None

    def hold_zero(self, timeout: float = 1.0) -> bool:
        """Command zero velocity and wait until a zero setpoint has gone out."""
        self.stream_velocity(np.zeros(3))
        k = self.slots
        return self.wait_for(lambda: self.slots > k and not self.last_sent_ned.any(), timeout)

    def wait_slot(self, after: int, timeout: float) -> bool:
        """Wait until more than ``after`` setpoints have been sent."""
        return self.wait_for(lambda: self.slots > after, timeout)

    def clear_telemetry_lost(self) -> None:
        """Forget a previous telemetry loss (before a new run, the telemetry back). A fence
        breach is never forgotten: one flagged between two runs stops the next."""
        with self._cond:
            self.telemetry_lost = False

    def recorded_since(
        self, time_boot_ms: int
    ) -> tuple[list[Telemetry], list[tuple[float, np.ndarray]], bool]:
        """The recorded telemetry samples from ``time_boot_ms`` (ms, autopilot clock) on, the
        setpoints sent from the last one before that time on, and whether samples of that
        span were dropped from the full buffer (the span is longer than it holds)."""
        t0 = time_boot_ms / 1e3
        with self._cond:
            samples = [s for s in self.samples if s.time_boot_ms >= time_boot_ms]
            overflow = (
                len(self.samples) == self.samples.maxlen
                and self.samples[0].time_boot_ms > time_boot_ms
            )
            sent = list(self.sent)
        first = 0
        for i in range(len(sent) - 1, -1, -1):
            if sent[i][0] <= t0:
                first = i
                break
        return samples, sent[first:], overflow

    def echoed_since(self, time_boot_ms: int) -> list[Echo]:
        """The echoes of the setpoint in force from the last one at or before ``time_boot_ms``
        (ms, autopilot clock) on."""
        with self._cond:
            echoes = list(self.echoes)
        first = 0
        for i in range(len(echoes) - 1, -1, -1):
            if echoes[i].time_boot_ms <= time_boot_ms:
                first = i
                break
        return echoes[first:]

    def autopilot_time_s(self) -> float | None:
        """The autopilot's clock now (s since its boot), from the offset estimate."""
        return None if self._offset is None else time.monotonic() - self._offset

    def close(self) -> None:
        """Stop the thread and close the connection (safe to call twice)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        try:
            self._conn.close()
        except OSError:
            pass

    def _raise_thread_error(self) -> None:
        if self.error is not None:
            raise VehicleError(f"mavlink:{self.url}: link failed ({self.error})") from None

    def _start_stream(self, mode: str) -> None:
        if self._mode is None:
            now = time.monotonic()
            tel = self.telemetry
            self._slot_ap = None if tel is None or self._offset is None else tel.time_boot_ms / 1e3
            self._slot_local = now
        self._mode = mode
        self._cond.notify_all()

    # -- I/O thread -----------------------------------------------------------------
    def _run(self) -> None:
        next_heartbeat = 0.0
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if now >= next_heartbeat:
                    self.send(
                        "heartbeat_send",
                        mav.MAV_TYPE_GCS,
                        mav.MAV_AUTOPILOT_INVALID,
                        0,
                        0,
                        mav.MAV_STATE_ACTIVE,
                    )
                    next_heartbeat = now + 1.0
                wake = min(next_heartbeat, now + 0.1)
                with self._cond:
                    if self._mode is not None:
                        wake = min(wake, self._next_slot_local())
                        if self._mode == "velocity" and self.telemetry is not None:
                            wake = min(wake, self.telemetry.received + self._stale_after_s)
                self._receive(max(0.0, wake - time.monotonic()))
                self._service()
        except Exception as exc:  # the main thread re-raises it as a VehicleError
            self.error = exc
            with self._cond:
                self._cond.notify_all()

    def _receive(self, timeout: float) -> None:
        if not self._conn.select(timeout):
            return
        got = False
        while True:
            msg = self._conn.recv_msg()
            if msg is None:
                break
            got = True
            self._handle(msg)
        if not got:
            time.sleep(0.001)  # readable but nothing parsed (partial message, closed socket)

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.rejected += 1
            return
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        with self._cond:
            if kind == "HEARTBEAT":
                self._on_heartbeat(msg, src, comp)
            elif src != self.target_system:
                return
            elif kind == "LOCAL_POSITION_NED":
                self._on_telemetry(msg)
            elif kind == "ATTITUDE":
                self.yaw_rad = float(msg.yaw)
            elif kind == "DISTANCE_SENSOR":
                self._on_range(msg)
            elif kind == "POSITION_TARGET_LOCAL_NED":
                vel = np.nan_to_num(np.array([msg.vx, msg.vy, msg.vz], float))
                held = bool(np.isfinite([msg.x, msg.y, msg.z]).any())
                self.echoes.append(Echo(int(msg.time_boot_ms), vel, held))
            elif kind == "COMMAND_ACK":
                self._acks[int(msg.command)] = (int(msg.result), time.monotonic())
            elif kind == "PARAM_VALUE":
                name, kind = str(msg.param_id).rstrip("\x00"), int(msg.param_type)
                value = decode_param(msg.param_value, kind, self.bytewise_params)
                self._params[name] = (value, time.monotonic(), kind)
            elif kind == "STATUSTEXT":
                self.statustexts.append(str(msg.text).rstrip("\x00"))
            else:
                return
            self._cond.notify_all()

    def _on_heartbeat(self, msg, src: int, comp: int) -> None:
        if self.target_system is None:
            if msg.autopilot in (AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4):
                self.target_system, self.target_component = src, comp
                self.autopilot = int(msg.autopilot)
            elif msg.autopilot != mav.MAV_AUTOPILOT_INVALID:
                self.unsupported = (int(msg.autopilot), int(msg.type))
        if src == self.target_system and comp == self.target_component:
            self.heartbeat = msg

    def _on_telemetry(self, msg) -> None:
        now = time.monotonic()
        tel = Telemetry(
            int(msg.time_boot_ms),
            np.array([msg.x, msg.y, msg.z], float),
            np.array([msg.vx, msg.vy, msg.vz], float),
            now,
        )
        if self.telemetry is not None and tel.time_boot_ms <= self.telemetry.time_boot_ms:
            if self.telemetry.time_boot_ms - tel.time_boot_ms < 1000:
                return  # a late duplicate or reordered sample
            self._clock.reset()  # the autopilot rebooted: its clock restarted
            if self._slot_ap is not None:
                self._slot_ap = tel.time_boot_ms / 1e3
        if self._clock.update(now, tel.time_boot_ms / 1e3) and self._slot_ap is not None:
            # The autopilot's clock fell behind ours: restart the setpoint schedule from this
            # sample too, or the next slot would lie that far in the future and the stream
            # would stall.
            self._slot_ap = tel.time_boot_ms / 1e3
        self.telemetry = tel
        self.telemetry_count += 1
        self.samples.append(tel)
        if self.fence_ned is not None:
            lo, hi = self.fence_ned
            if self.fence_breach is None and (
                np.any(tel.position_ned < lo) or np.any(tel.position_ned > hi)
            ):
                self.fence_breach = tel.position_ned.copy()

    def _on_range(self, msg) -> None:
        low_m = self.range_floor.read(msg)
        if low_m is not None and self.fence_breach is None and self.telemetry:
            self.fence_breach = self.telemetry.position_ned.copy()
            self.breach_range_m = low_m

    def _next_slot_local(self) -> float:
        if self._slot_ap is not None and self._offset is not None:
            return self._slot_ap + self._offset
        return self._slot_local

    def _service(self) -> None:
        with self._cond:
            if self._mode is None:
                return
            now = time.monotonic()
            stale = self.telemetry is None or now - self.telemetry.received > self._stale_after_s
            urgent = False
            if self._mode == "velocity" and stale and not self.telemetry_lost:
                self.telemetry_lost = True
                urgent = True  # hold at once, not at the next slot
            if (
                self._mode == "velocity"
                and self.fence_breach is not None
                and self.last_sent_ned.any()
            ):
                urgent = True
            due = now >= self._next_slot_local() - 5e-4
            if not (due or urgent):
                return
            if due:
                self._advance_slot(now)
            message = self._setpoint(now)
            if self._offset is not None:
                self.sent.append((now - self._offset, self.last_sent_ned.copy()))
            self.slots += 1
            self._cond.notify_all()
        self.send("set_position_target_local_ned_send", *message)

    def _advance_slot(self, now: float) -> None:
        if self._slot_ap is None and self.telemetry is not None and self._offset is not None:
            self._slot_ap = now - self._offset  # move the schedule onto the autopilot clock
        if self._slot_ap is not None and self._offset is not None:
            self._slot_ap += self.dt
            while self._slot_ap + self._offset < now - self.dt:  # fell behind: skip slots
                self._slot_ap += self.dt
        else:
            self._slot_local = max(self._slot_local + self.dt, now - self.dt)

    def _setpoint(self, now: float) -> tuple:
        tb = int(1e3 * (now - self._offset)) if self._offset is not None else 0
        tb &= 0xFFFFFFFF
        yaw = self.yaw_target_rad
        if self._mode == "position":
            p = self._position_ned
            self.last_sent_ned = np.zeros(3)
            mask, pos, vel = TYPE_MASK_POSITION_YAW, p, np.zeros(3)
        else:
            fresh = now - self._commanded_at <= self.command_timeout_s
            safe = not self.telemetry_lost and self.fence_breach is None
            if not fresh and safe and self._velocity_ned.any() and self.telemetry is not None:
                # Nobody renews a moving command (the program stalled between two runs): hold
                # the position it is at. A zero velocity is no hold on PX4: its soft z loop
                # sank 1.6 m in the 6 s after a 1.4 m/s descent, through the fence floor.
                self._position_ned = self.telemetry.position_ned.copy()
                self._mode = "position"
                return self._setpoint(now)
            vel = self._velocity_ned if fresh and safe else np.zeros(3)
            self.last_sent_ned = vel.copy()
            mask = TYPE_MASK_VELOCITY_YAW if self.fixed_yaw else TYPE_MASK_VELOCITY
            pos = np.zeros(3)
        return (
            tb,
            self.target_system,
            self.target_component,
            FRAME_LOCAL_NED,
            mask,
            *map(float, pos),
            *map(float, vel),
            0.0,
            0.0,
            0.0,
            float(yaw),
            0.0,
        )
