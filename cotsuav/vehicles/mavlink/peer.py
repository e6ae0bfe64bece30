"""A simulated MAVLink autopilot: the built-in vehicle model behind an ArduCopter-GUIDED or
PX4-OFFBOARD-like MAVLink 2 interface, on 127.0.0.1 (for tests and dry runs, no SITL needed).

It behaves as the real ones do where the backend depends on it:

* HEARTBEAT at 1 Hz (``heartbeat_hz``) with the autopilot type and its custom mode
  (ArduPilot numbers, or PX4's ``main << 16 | sub << 24``), preceded by a gimbal's heartbeat
  from another component;
* GUIDED / OFFBOARD and arming refused ("PreArm: Need Position Estimate") until the position
  estimate is ready ``estimate_after_s`` after boot; PX4 OFFBOARD refused unless setpoints
  are already streaming;
* COMMAND_ACK for every COMMAND_LONG; messages addressed to another system or component
  (including component 0) are ignored;
* SET_MESSAGE_INTERVAL for LOCAL_POSITION_NED, ATTITUDE and POSITION_TARGET_LOCAL_NED (the
  setpoint the tick used: its velocity, or its position with the position loop's velocity),
  stamped with ``time_boot_ms`` on the simulation clock, which may run slower than real time
  and not steadily (``clock_rates``, as PX4 SIH's does);
* SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: velocity or position by
  ``type_mask``, a fixed yaw unless ignored (then ArduCopter turns to face its direction of
  travel above 0.5 m/s); a velocity setpoint times out (ArduCopter: 3 s -> stop; PX4: 1 s ->
  hold mode);
* NAV_TAKEOFF (ArduPilot), LAND mode, disarm on touch-down;
* optional packet loss and one-way delay on every message in both directions, MAVLink 2
  signing, and a switch to pause the telemetry.

The physics is :class:`~cotsuav.vehicles.builtin.BuiltinVehicle` (ENU) stepped in real time;
``PeerConfig(params=AUTOPILOT_PARAMS)`` puts an autopilot's own command shaping in front of it
(dead time, acceleration and jerk limits as measured on ArduCopter SITL), so the fast
closed-loop tests see what a real autopilot does to a velocity setpoint. The wire is NED,
converted here by hand (independently of the backend's conversion).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np

from ..builtin import BuiltinVehicle
from .peer_config import DEFAULT_SPEEDS, HOLD_SWING_PERIOD_S, PeerConfig, Received
from .wire import AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4, mav, mavutil

_ACCEPTED, _DENIED, _UNSUPPORTED, _FAILED = 0, 2, 3, 4

_GIMBAL_COMPONENT = 154


class SimulatedAutopilot:
    """Run a simulated autopilot in a thread; ``url`` is what the backend connects to.

    Use as a context manager (``with SimulatedAutopilot(cfg) as peer: ...``); ``stop()`` always
    ends the thread and closes the socket.
    """

    def __init__(self, config: PeerConfig | None = None) -> None:
        self.cfg = cfg = config or PeerConfig()
        if cfg.autopilot not in ("ardupilot", "px4"):
            raise ValueError(f"autopilot must be ardupilot or px4, got {cfg.autopilot!r}")
        self.px4 = cfg.autopilot == "px4"
        self._lost: set[int] = set()  # the commands whose first ACK was lost (lose_first_ack)
        self.timeout_s = cfg.setpoint_timeout_s or (1.0 if self.px4 else 3.0)
        self._rng = np.random.default_rng(cfg.seed)
        self.vehicle = BuiltinVehicle(n=1, params=cfg.params, seed=cfg.seed)
        self.home_enu = _ned_to_enu(np.asarray(cfg.home_ned, float))
        self.vehicle.reset(self.home_enu)
        if cfg.transport == "tcp":
            self.conn = mavutil.mavlink_connection(
                "tcpin:127.0.0.1:0", source_system=cfg.system_id, source_component=cfg.component_id
            )
            port = self.conn.listen.getsockname()[1]
            self.url = f"tcp:127.0.0.1:{port}"
        else:
            self.conn = mavutil.mavlink_connection(
                "udpin:127.0.0.1:0", source_system=cfg.system_id, source_component=cfg.component_id
            )
            port = self.conn.port.getsockname()[1]
            self.url = f"udpout:127.0.0.1:{port}"
        if cfg.signing_key is not None:
            self.conn.setup_signing(cfg.signing_key, sign_outgoing=True)
        # state seen from outside (read by tests)
        self.mode = "stabilize"
        self.armed = False
        self.yaw = cfg.yaw_rad
        self.telemetry_paused = False
        self.echo_paused = False
        self.received: list[Received] = []
        self.truth: list[tuple[int, np.ndarray, np.ndarray, str, bool]] = []
        self.texts: list[str] = []
        self.rejected = 0
        self.misaddressed = 0
        self.dropped = 0
        # internals
        self._tick = 0
        self._intervals: dict[int, float] = {}
        self._next_send: dict[int, float] = {}
        self._inq: deque = deque()
        self._outq: deque = deque()
        self._setpoint: tuple[str, np.ndarray, float] | None = None
        self._setpoint_ms = -1e9
        self._used: tuple[str, np.ndarray, np.ndarray] = ("none", np.zeros(3), np.zeros(3))
        self._velocity_since_ms = 0
        self._armed_ms: int | None = None  # the estimate's height drift counts from here
        self._recent_setpoints: deque[int] = deque(maxlen=50)
        self._target_enu = self.home_enu.copy()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cotsuav-peer", daemon=True)

    # -- life cycle -----------------------------------------------------------------
    def start(self) -> SimulatedAutopilot:
        """Start the simulation thread."""
        self._boot = time.monotonic()
        self._next_tick = self._boot + self.cfg.params.dt / self._rate(self._boot)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the socket (safe to call twice)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)
        try:
            self.conn.close()
        except OSError:
            pass

    def __enter__(self) -> SimulatedAutopilot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def time_boot_ms(self) -> int:
        """Simulation clock (ms since boot)."""
        return int(round(self._tick * self.cfg.params.dt * 1e3))

    def setpoints(self) -> list[Received]:
        """The SET_POSITION_TARGET_LOCAL_NED messages accepted so far."""
        return [r for r in list(self.received) if r.kind == "SET_POSITION_TARGET_LOCAL_NED"]

    def commands(self) -> list[Received]:
        """The COMMAND_LONG messages accepted so far (with the result sent back)."""
        return [r for r in list(self.received) if r.kind == "COMMAND_LONG"]

    # -- thread ---------------------------------------------------------------------
    def _rate(self, now: float) -> float:
        """The simulation clock's rate of real time at ``now`` (``clock_rates``)."""
        rates = self.cfg.clock_rates
        return rates[int((now - self._boot) / self.cfg.clock_rate_period_s) % len(rates)]

    def _run(self) -> None:
        dt = self.cfg.params.dt
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= self._next_tick:
                self._tick += 1
                self._next_tick += dt / self._rate(self._next_tick)
                self._physics()
                self._emit()
                continue
            wake = self._next_tick
            if self._outq:
                wake = min(wake, self._outq[0][0])
            if self._inq:
                wake = min(wake, self._inq[0][0])
            if self.conn.select(max(0.0, wake - time.monotonic())):
                while (msg := self.conn.recv_msg()) is not None:
                    self._arrive(msg)
            now = time.monotonic()
            while self._inq and self._inq[0][0] <= now:
                self._handle(self._inq.popleft()[1])
            while self._outq and self._outq[0][0] <= now:
                self.conn.write(self._outq.popleft()[1])

    def _arrive(self, msg) -> None:
        if msg.get_type() == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.rejected += 1
            return
        if self.cfg.loss and self._rng.random() < self.cfg.loss:
            self.dropped += 1
            return
        self._inq.append((time.monotonic() + self.cfg.delay_s, msg))

    def _send(self, msg, component: int | None = None) -> None:
        link = self.conn.mav
        own = link.srcComponent
        link.srcComponent = own if component is None else component
        try:
            buf = msg.pack(link)
        finally:
            link.srcComponent = own
        link.seq = (link.seq + 1) % 256
        if self.cfg.loss and self._rng.random() < self.cfg.loss:
            self.dropped += 1
            return
        self._outq.append((time.monotonic() + self.cfg.delay_s, buf))

    # -- incoming -------------------------------------------------------------------
    def _addressed(self, msg) -> bool:
        ok = (
            msg.target_system == self.cfg.system_id
            and msg.target_component == self.cfg.component_id
        )
        if not ok:
            self.misaddressed += 1
        return ok

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and self._addressed(msg):
            self._on_setpoint(msg)
        elif kind == "COMMAND_LONG" and self._addressed(msg):
            result = self._on_command(msg)
            self.received.append(
                Received(
                    self.time_boot_ms,
                    kind,
                    {"command": int(msg.command), "params": _params(msg), "result": result},
                )
            )
            if int(msg.command) in self.cfg.lose_first_ack and int(msg.command) not in self._lost:
                self._lost.add(int(msg.command))  # this ACK never arrives
            else:
                self._send(self.conn.mav.command_ack_encode(msg.command, result))
        elif kind == "PARAM_REQUEST_READ" and self._addressed(msg):
            self._on_param_read(str(msg.param_id).rstrip("\x00"))

    def _on_setpoint(self, msg) -> None:
        mask = int(msg.type_mask)
        ned_v = np.array([msg.vx, msg.vy, msg.vz], float)
        ned_p = np.array([msg.x, msg.y, msg.z], float)
        self.received.append(
            Received(
                self.time_boot_ms,
                "SET_POSITION_TARGET_LOCAL_NED",
                {
                    "type_mask": mask,
                    "frame": int(msg.coordinate_frame),
                    "velocity_ned": ned_v,
                    "position_ned": ned_p,
                    "yaw": float(msg.yaw),
                    "target_component": int(msg.target_component),
                },
            )
        )
        if msg.coordinate_frame != mav.MAV_FRAME_LOCAL_NED:
            return
        yaw = None if mask & 1024 else float(msg.yaw)
        if not mask & 0b111000:
            if self._setpoint is None or self._setpoint[0] != "velocity":
                self._velocity_since_ms = self.time_boot_ms
            self._setpoint = ("velocity", _ned_to_enu(ned_v), yaw)
        elif not mask & 0b111:
            self._setpoint = ("position", _ned_to_enu(ned_p), yaw)
        else:
            return
        self._setpoint_ms = self.time_boot_ms
        self._recent_setpoints.append(self.time_boot_ms)

    def _on_param_read(self, name: str) -> None:
        values = self.cfg.param_values
        if values is None:
            lim = self.cfg.params.rate_limit_mps2
            accel = 10.0 if lim is None else float(lim[0])
            values = {"MPC_ACC_HOR": accel} if self.px4 else {"WPNAV_ACCEL": 100.0 * accel}
            values.update(DEFAULT_SPEEDS["px4" if self.px4 else "ardupilot"])
        if name in values:  # REAL32: the same on the wire for ArduPilot and PX4
            real32 = mav.MAV_PARAM_TYPE_REAL32
            msg = self.conn.mav.param_value_encode(name.encode(), values[name], real32, 1, 0)
            self._send(msg)

    def _on_command(self, msg) -> int:
        c, p = int(msg.command), _params(msg)
        ready = self.time_boot_ms >= 1e3 * self.cfg.estimate_after_s
        if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(p[0]) not in (32, 30, 85, 132) or (
                (int(p[0]) == 85 and not self.cfg.echoes_setpoints)
                or (int(p[0]) == 132 and not self.cfg.range_finder)
            ):
                return _UNSUPPORTED
            self._intervals[int(p[0])] = p[1] / 1e6 if p[1] > 0 else 0.0
            return _ACCEPTED
        if c == mav.MAV_CMD_DO_SET_MODE:
            return self._set_mode(int(p[1]), int(p[2]), ready)
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] < 0.5:
                self.armed = False
                return _ACCEPTED
            if not ready:
                self._text("PreArm: Need Position Estimate")
                return _FAILED
            if self.mode not in ("guided", "offboard"):
                self._text("Arm: mode not armable")
                return _FAILED
            self.armed = True
            self._armed_ms = self.time_boot_ms
            self._target_enu = self._position()
            return _ACCEPTED
        if c == mav.MAV_CMD_NAV_TAKEOFF and not self.px4:
            if not (self.armed and self.mode == "guided"):
                return _FAILED
            self._target_enu = self._estimate() + np.array([0.0, 0.0, p[6]])
            self.mode = "takeoff"
            return _ACCEPTED
        if c == mav.MAV_CMD_NAV_LAND:
            self.mode = "land"
            return _ACCEPTED
        return _UNSUPPORTED

    def _set_mode(self, main: int, sub: int, ready: bool) -> int:
        if self.px4:
            name = {(6, 0): "offboard", (4, 6): "land", (4, 3): "hold"}.get((main, sub))
        else:
            name = {4: "guided", 9: "land", 5: "hold"}.get(main)
        if name is None:
            return _UNSUPPORTED
        if name in ("guided", "offboard") and not ready:
            self._text("PreArm: Need Position Estimate")
            return _FAILED
        if name == "offboard":
            recent = [t for t in self._recent_setpoints if self.time_boot_ms - t <= 1000]
            if len(recent) < 5:
                self._text("Switching to Offboard is currently not possible")
                return _DENIED
        if name == "hold":
            self._target_enu = self._estimate()
        self.mode = name
        return _ACCEPTED

    def _text(self, text: str) -> None:
        self.texts.append(text)
        self._send(self.conn.mav.statustext_encode(mav.MAV_SEVERITY_WARNING, text.encode()))

    # -- physics --------------------------------------------------------------------
    def _position(self) -> np.ndarray:
        return self.vehicle.true_position[0].copy()

    def _estimate(self) -> np.ndarray:
        """The autopilot's position estimate (ENU, m)."""
        return self._position() + self._estimate_error()

    def _estimate_error(self) -> np.ndarray:
        """The position estimate minus the truth (ENU, m): ``height_drift_mps`` since arming."""
        if self._armed_ms is None:
            return np.zeros(3)
        return np.array(
            [0.0, 0.0, self.cfg.height_drift_mps * (self.time_boot_ms - self._armed_ms) / 1e3]
        )

    def _physics(self) -> None:
        v = self.vehicle
        on_ground = self._position()[2] <= 1e-3
        pos = self._estimate()  # the autopilot flies on its estimate
        cmd = np.zeros(3)
        following = self.armed and self.mode in ("guided", "offboard")
        if not self.armed:
            cmd = np.zeros(3)
        elif following:
            cmd = self._follow_setpoint(pos, on_ground)
        elif self.mode in ("takeoff", "hold"):
            cmd = self._toward(pos, self._target_enu)
            if self.mode == "takeoff" and abs(pos[2] - self._target_enu[2]) < 0.05:
                self.mode = "guided"
                self._setpoint = None
        elif self.mode == "land":
            cmd = np.array([0.0, 0.0, -self.cfg.land_mps])
        if not following:
            self._used = ("none", self._target_enu.copy(), cmd.copy())
        v.command(cmd)
        v.step()
        pos = self._position()
        if pos[2] < 0.0 or (not self.armed and on_ground):  # the ground holds the vehicle
            v.reset(np.array([pos[0], pos[1], 0.0]))
            if self.armed and self.mode == "land":
                self.armed = False
        self.truth.append(
            (self.time_boot_ms, self._position(), v.true_velocity[0].copy(), self.mode, self.armed)
        )

    def _follow_setpoint(self, pos: np.ndarray, on_ground: bool) -> np.ndarray:
        cmd = self._setpoint_command(pos, on_ground)
        kind = "none" if self._setpoint is None else self._setpoint[0]
        value = self._target_enu if self._setpoint is None else self._setpoint[1]
        self._used = (kind, value.copy(), cmd.copy())
        return cmd

    def _setpoint_command(self, pos: np.ndarray, on_ground: bool) -> np.ndarray:
        if self._setpoint is None:
            return self._toward(pos, self._target_enu)
        kind, value, yaw = self._setpoint
        if self.time_boot_ms - self._setpoint_ms > 1e3 * self.timeout_s:
            if self.px4:  # offboard lost: failsafe to hold
                self._target_enu = pos
                self.mode = "hold"
            self._setpoint = None
            return np.zeros(3)
        if kind == "position":
            self._target_enu = value
            cmd = self._toward(pos, value)
            phase = 2 * math.pi * self.time_boot_ms / 1e3 / HOLD_SWING_PERIOD_S
            cmd[0] += self.cfg.hold_swing_mps * math.sin(phase)
        else:
            cmd = value.copy()
            since_s = (self.time_boot_ms - self._velocity_since_ms) / 1e3
            cmd[0] += self.cfg.rest_creep_mps * math.exp(-since_s / self.cfg.rest_creep_tau_s)
            if on_ground and not self.px4:  # ArduCopter needs a take-off to leave the ground
                cmd = np.zeros(3)
        if yaw is not None:
            self.yaw = yaw
        elif not self.px4 and np.hypot(cmd[0], cmd[1]) > 0.5:
            self.yaw = math.atan2(cmd[0], cmd[1])  # face the direction of travel (NED yaw)
        return cmd

    def _toward(self, pos: np.ndarray, target: np.ndarray) -> np.ndarray:
        cmd = self.cfg.position_gain * (target - pos)
        speed = np.linalg.norm(cmd)
        limit = self.cfg.climb_mps if self.mode == "takeoff" else self.cfg.position_speed_mps
        return cmd * (limit / speed) if speed > limit else cmd

    # -- outgoing -------------------------------------------------------------------
    def _emit(self) -> None:
        t_ms = self.time_boot_ms
        t = t_ms / 1e3
        m = self.conn.mav
        if t >= self._next_send.get(0, 0.0):
            self._next_send[0] = t + 1.0 / self.cfg.heartbeat_hz
            if self.cfg.gimbal_heartbeat:
                gimbal = m.heartbeat_encode(mav.MAV_TYPE_GIMBAL, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4)
                self._send(gimbal, component=_GIMBAL_COMPONENT)
            self._send(self._heartbeat(m))
        for msg_id, interval in self._intervals.items():
            if interval <= 0 or t + 1e-9 < self._next_send.get(msg_id, 0.0):
                continue
            self._next_send[msg_id] = self._next_send.get(msg_id, t) + interval
            if self._next_send[msg_id] < t:
                self._next_send[msg_id] = t + interval
            if msg_id == 32 and not self.telemetry_paused:
                state = self.vehicle.read()
                p, v = state.position[0] + self._estimate_error(), state.velocity[0].copy()
                if self._armed_ms is not None:  # the estimate's velocity has its drift too
                    v[2] += self.cfg.height_drift_mps
                self._send(m.local_position_ned_encode(t_ms, p[1], p[0], -p[2], v[1], v[0], -v[2]))
            elif msg_id == 30:
                self._send(m.attitude_encode(t_ms, 0.0, 0.0, self.yaw, 0.0, 0.0, 0.0))
            elif msg_id == 85 and not self.echo_paused:
                self._send(self._setpoint_echo(m, t_ms))
            elif msg_id == 132:  # DISTANCE_SENSOR, downward (PITCH_270), cm: the true height
                cm = int(round(100 * max(self._position()[2], 0.0)))
                self._send(m.distance_sensor_encode(t_ms, 0, 4000, cm, 0, 0, 25, 0))

    def _setpoint_echo(self, m, t_ms: int):
        """POSITION_TARGET_LOCAL_NED of the setpoint this tick used, as PX4 fills it from its
        position controller: a velocity setpoint's velocity with no position (NaN); a held
        position with the velocity its loop asked for."""
        kind, value, cmd = self._used
        nan = float("nan")
        if kind == "velocity":
            n, e, d = value[1], value[0], -value[2]
            pos = (nan, nan, nan)
        else:
            n, e, d = cmd[1], cmd[0], -cmd[2]
            pos = (value[1], value[0], -value[2])
        frame = mav.MAV_FRAME_LOCAL_NED
        return m.position_target_local_ned_encode(
            t_ms, frame, 0, *pos, n, e, d, 0.0, 0.0, 0.0, 0.0, 0.0
        )

    def _heartbeat(self, m):
        base = 1 | (128 if self.armed else 0)
        if self.px4:
            main, sub = {"offboard": (6, 0), "land": (4, 6), "hold": (4, 3)}.get(self.mode, (1, 0))
            custom = (main << 16) | (sub << 24)
            autopilot = AUTOPILOT_PX4
        else:
            custom = {"guided": 4, "takeoff": 4, "land": 9, "hold": 5}.get(self.mode, 0)
            autopilot = AUTOPILOT_ARDUPILOT
        status = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        return m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, autopilot, base, custom, status)


def _params(msg) -> list[float]:
    return [float(getattr(msg, f"param{i}")) for i in range(1, 8)]


def _ned_to_enu(v: np.ndarray) -> np.ndarray:
    n, e, d = v
    return np.array([e, n, -d], float)
