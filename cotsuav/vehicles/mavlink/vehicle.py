"""The MAVLink vehicle: one real (or SITL) ArduPilot / PX4 multirotor behind the
:class:`~cotsuav.vehicles.base.Vehicle` interface.

Life cycle: the constructor connects (heartbeat, autopilot type, telemetry stream); the
first :meth:`MavlinkVehicle.reset` enters GUIDED / OFFBOARD, arms and takes off to
``altitude_m``, and every reset flies to the asked start point and waits there at rest;
:meth:`~MavlinkVehicle.step` sends the command at the next setpoint slot and returns the
newest telemetry; :meth:`~MavlinkVehicle.close` (or leaving a ``with`` block, by any exit:
normal, exception, Ctrl-C) commands zero velocity, holds, then lands and waits until the
autopilot disarms.

Frames: ENU inside (x East, y North, z Up), relative to the **start point** (where the
vehicle armed, on the ground); ``reset()`` with no position hovers at ``altitude_m`` above
it, since a flying vehicle cannot rest on the ground. NED only on the wire. Times:
``State.t`` is the autopilot's ``time_boot_ms`` since the last reset (s), so recorded runs
carry the measured time base.
"""

from __future__ import annotations

import atexit
import time
import warnings

import numpy as np

from ...errors import SafetyStop, VehicleError
from ..base import State, Vehicle, as_batch
from .autopilot import Flavour, flavour_of, is_armed
from .autopilot_limits import AutopilotLimits
from .fence import Fence
from .frames import enu_to_ned, ned_to_enu
from .link import Link
from .options import MavlinkOptions, OptionLimits
from .recording import echoed_commands, sent_commands
from .rest import StartPointRest
from .wire import RESULT_ACCEPTED, mav

_RETRY_S = 1.0
#: No heartbeat for this long (s): the link is lost, and landing commands cannot get through.
HEARTBEAT_LOSS_S = 3.0
#: A take-off answered with anything but ACCEPTED (a resend after a lost ACK is refused) still
#: went through where the vehicle climbs this much (m) within this long (s).
TAKEOFF_RISE_M = 0.2
TAKEOFF_RISE_WAIT_S = 3.0
#: DISTANCE_SENSOR rate asked for (Hz), where the autopilot has a range finder.
RANGE_HZ = 10.0


class MavlinkVehicle(AutopilotLimits, OptionLimits, Vehicle):
    """An ArduPilot or PX4 multirotor over MAVLink 2 (see module docstring).

    Parameters
    ----------
    url : str
        pymavlink connection string, e.g. ``tcp:127.0.0.1:5760`` (ArduPilot SITL),
        ``udpin:0.0.0.0:14540`` (PX4 SITL), ``/dev/ttyUSB0,57600``.
    seed : int, optional
        Ignored (a real vehicle has no seed); accepted for the common backend signature.
    **options
        Any field of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`.
    """

    #: Steps on the autopilot's clock: experiments are flown with the measured time base.
    realtime = True

    def __init__(self, url: str, seed: int | None = None, **options: object) -> None:
        self.n = 1
        self.url = url
        self.opts = MavlinkOptions(**options)  # type: ignore[arg-type]
        self.dt = self.opts.dt
        self.flavour: Flavour | None = None
        self.commanded = np.zeros((1, 3))
        self._origin_ned: np.ndarray | None = None
        self._t0_ms = 0
        self._flying = False
        self._stopped: str | None = None
        self._closed = False
        self._echo_answer: int | None = None  # the autopilot's answer to the echo request
        self._sent_stamps_warned = False
        self.link = Link(
            url,
            rate_hz=self.opts.rate_hz,
            telemetry_timeout_s=self.opts.telemetry_timeout_s,
            command_timeout_s=self.opts.command_timeout_s,
            telemetry_hz=self.opts.telemetry_hz,
            key=self.opts.signing_key(),
            source_system=self.opts.source_system,
            source_component=self.opts.source_component,
        )
        self._fence = Fence(self.opts)
        self._rest = StartPointRest(
            self.link, self.opts, f"mavlink:{url}", self._safety_stop, self._check_flags
        )
        atexit.register(self.close)
        try:
            self._connect()
        except BaseException:
            self.close()
            raise

    # -- public interface -----------------------------------------------------------
    def reset(self, position: np.ndarray | None = None) -> State:
        """Take off if needed, fly to ``position`` (ENU from the start point, m; default
        ``(0, 0, altitude_m)``) on position setpoints, rest there for ``settle_s`` (on the
        position hold or on zero velocity, option ``rest``) and start a new run clock (t =
        0). A position below ``min_height_m`` (on the ground, as a simulated
        mission starts) means ``altitude_m`` above that point: a flying vehicle cannot rest on
        the ground."""
        self._check_usable()
        target = np.array([0.0, 0.0, self.opts.altitude_m])
        if position is not None:
            target = as_batch(position, 1)[0].copy()
            if target[2] < self.opts.min_height_m:
                target[2] = self.opts.altitude_m
        self._fence.check_start(target)
        self._read_autopilot_brake()  # before any run clock starts: the fence guard asks it
        if not self._flying:
            self._take_off()
            self._request_rates()
        self.link.clear_telemetry_lost()
        self.command(np.zeros(3))
        target_ned = self._origin_ned + enu_to_ned(target)
        self._rest(target_ned)
        # The run clock starts on a setpoint slot, so a command due at t goes out by t + one
        # slot period, whatever the rest's length.
        self.link.wait_slot(self.link.slots, 1.0)
        self._t0_ms = self._telemetry().time_boot_ms
        return self.read()

    def command(self, velocity: np.ndarray) -> None:
        """Set the velocity command (ENU, m/s), clipped to the speed limits; NaN means hold."""
        v = as_batch(velocity, 1)[0]
        v = np.where(np.isfinite(v), v, 0.0)
        horiz = float(np.hypot(v[0], v[1]))
        if horiz > self.opts.max_speed_xy_mps:
            v[:2] *= self.opts.max_speed_xy_mps / horiz
        v[2] = np.clip(v[2], -self.opts.max_speed_z_mps, self.opts.max_speed_z_mps)
        self.commanded = v[None, :].copy()

    def step(self) -> State:
        """Send the command at the next setpoint slot (autopilot clock) and return the newest
        measured state. Raises :class:`~cotsuav.errors.SafetyStop` after a telemetry loss or
        a geofence breach, once the hold and the landing have been commanded."""
        self._check_usable()
        link = self.link
        k = link.slots
        link.stream_velocity(enu_to_ned(self.commanded[0]))
        if not link.wait_slot(k, timeout=self.dt + self.opts.telemetry_timeout_s + 0.5):
            self._safety_stop("setpoint stream stalled (the link thread is not sending)")
        self._check_flags()
        return self.read()

    def hold(self) -> None:
        """Hold the position the vehicle is at (a position setpoint there) until the next
        command or reset: between two runs a zero velocity is no hold on PX4 (a soft z loop
        sank 0.6-1.6 m in 6 s after a 1.1-1.3 m/s descent and stayed there; held, it went
        0.4 m past the point and came back)."""
        self._check_usable()
        self.link.stream_position(self._telemetry().position_ned)

    def read(self) -> State:
        """The newest measured state (ENU, relative to the origin; t since the last reset)."""
        tel = self._telemetry()
        origin = self._origin_ned if self._origin_ned is not None else tel.position_ned
        pos = ned_to_enu(tel.position_ned - origin)
        vel = ned_to_enu(tel.velocity_ned)
        t = (tel.time_boot_ms - self._t0_ms) / 1e3
        return State(t, pos[None, :], vel[None, :])

    @property
    def echoes_commands(self) -> bool:
        """Whether the autopilot echoes its setpoint and the runs' commands are timed by it."""
        return self._echo_answer == RESULT_ACCEPTED

    def recorded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every telemetry sample since the last :meth:`reset`, with the command in force.

        Returns
        -------
        t : ndarray, shape (n,)
            Sample times (s since the reset), from the autopilot's ``time_boot_ms``.
        command : ndarray, shape (n, 3)
            Velocity command in force at each sample (ENU, m/s): the last velocity setpoint
            sent before the sample's time on the autopilot clock, as sent (after the speed
            limits and the safety rules); zero before the first one and for a position
            setpoint.
        velocity : ndarray, shape (n, 3)
            Measured velocity (ENU, m/s).

        Where the autopilot echoes the setpoint its position controller used (PX4,
        :attr:`~.autopilot.Flavour.commands_by_echo`) and the echoes cover the run (none more
        than :data:`~.recording.ECHO_MAX_GAP_S` apart), the command in force at a sample is
        the last one echoed at or before it, as the autopilot took it: what it echoes on its
        own clock, and zero while it held a position. Else it is the last one sent before it,
        on the clock estimate, with a warning (:class:`RuntimeWarning`) that says why: once
        for a flight whose autopilot did not echo, for each run whose echoes had a gap
        (:mod:`~.recording`).

        Raises
        ------
        VehicleError
            If the run was longer than the link's recording buffer.
        """
        samples, sent, overflow = self.link.recorded_since(self._t0_ms)
        if overflow:
            raise VehicleError(
                f"mavlink:{self.url}: the run outgrew the telemetry buffer (runs up to "
                f"{self.link.samples.maxlen / self.opts.telemetry_hz:g} s)"
            )
        n = len(samples)
        tb = np.array([s.time_boot_ms for s in samples], dtype=np.int64)
        t = (tb - self._t0_ms) / 1e3
        vel = ned_to_enu(np.array([s.velocity_ned for s in samples]).reshape(n, 3))
        if self.echoes_commands and n:
            echoed, gap = echoed_commands(self.link.echoed_since(int(tb[0])), tb)
            if echoed is not None:
                return t, echoed, vel
            self._warn_sent_stamps(f"its echo of the setpoint has {gap} over this run")
        elif self.flavour is not None and self.flavour.commands_by_echo and n:
            answer = self._echo_answer
            why = "no answer" if answer is None else f"result {answer}"
            self._warn_sent_stamps(f"it did not echo its setpoint ({why})", once=True)
        return t, sent_commands(sent, tb), vel

    def _warn_sent_stamps(self, why: str, once: bool = False) -> None:
        """Say that a run's commands fall back to the sent stamps, and why."""
        if once and self._sent_stamps_warned:
            return
        self._sent_stamps_warned = True
        warnings.warn(
            f"mavlink:{self.url}: {why}: the commands are timed by the setpoints sent, on "
            "the clock estimate (PX4 SIH's were up to 0.18 s late)",
            RuntimeWarning,
            stacklevel=3,
        )

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        """No effect: a real vehicle carries what it really carries (a mission's simulated
        gripper cannot load it); warns once."""
        if not getattr(self, "_payload_warned", False):
            warnings.warn(
                "mavlink vehicle: set_payload has no effect on a real vehicle", stacklevel=2
            )
            self._payload_warned = True

    def land(self) -> None:
        """Zero velocity, hold ``hold_before_land_s``, land, and wait until disarmed."""
        if not self._flying:
            return
        gone = self._peer_gone()
        if gone is not None:  # nothing left to land: say why at once
            self._flying = False
            raise VehicleError(gone)
        link = self.link
        try:
            link.hold_zero(timeout=1.0)
            link.wait_for(lambda: False, self.opts.hold_before_land_s)
        finally:  # a second Ctrl-C during the hold still lands
            self._command_land()
        landed = link.wait_for(
            lambda: not is_armed(link.heartbeat) or self._peer_gone() is not None,
            self.opts.land_timeout_s,
        )
        gone = self._peer_gone()
        if gone is not None:
            self._flying = False
            raise VehicleError(gone)
        if not landed:
            raise VehicleError(
                f"mavlink:{self.url}: still armed {self.opts.land_timeout_s:g} s after the "
                "landing command; take over manually"
            )
        self._flying = False

    def close(self) -> None:
        """Land if flying (zero velocity, hold, land), then close the link. Safe twice."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            self.land()
        finally:
            self.link.stop_stream()
            self.link.close()

    def _peer_gone(self) -> str | None:
        """Why the autopilot can no longer be reached, or None: no heartbeat for
        ``HEARTBEAT_LOSS_S`` (the link is lost; the autopilot is on its own). A vehicle that
        launches its autopilot also reports a process that ended."""
        hb = self.link.heartbeat
        age = None if hb is None else time.time() - float(getattr(hb, "_timestamp", time.time()))
        if age is not None and age > HEARTBEAT_LOSS_S:
            return (
                f"mavlink:{self.url}: link lost (no heartbeat for {age:.0f} s); the autopilot is "
                "on its own (its guided-mode timeout or failsafe holds or lands it)"
            )
        return None

    # -- connection and take-off ---------------------------------------------------
    def _connect(self) -> None:
        link, o = self.link, self.opts
        if not link.wait_for(lambda: link.target_system is not None, o.connect_timeout_s):
            raise VehicleError(self._no_heartbeat_reason())
        self.flavour = flavour_of(link.autopilot)
        link.fixed_yaw = o.fixed_yaw
        self._request_rates()

    def _request_rates(self) -> None:
        """Ask for the telemetry rates (SET_MESSAGE_INTERVAL). Asked again after take-off: an
        autopilot connected to while it boots (a simulator cotsuav launched) sets its stream
        rates from its parameters when its start-up ends, and ArduCopter SITL then sent
        LOCAL_POSITION_NED every 60 ms instead of 20."""
        for msg_id, rate in (
            (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, self.opts.telemetry_hz),
            (mav.MAVLINK_MSG_ID_ATTITUDE, 10.0),
        ):
            if self.link.request_interval(msg_id, rate) is None:
                raise VehicleError(self._no_ack_reason("SET_MESSAGE_INTERVAL"))
        if self.opts.range_floor:  # optional: a downward range finder (PX4 SIH has one)
            self.link.request_interval(mav.MAVLINK_MSG_ID_DISTANCE_SENSOR, RANGE_HZ)
        if self.flavour is not None and self.flavour.commands_by_echo:
            # Optional: refused or unanswered, the sent setpoints time the commands.
            echo = mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
            self._echo_answer = self.link.request_interval(echo, self.opts.telemetry_hz)

    def _no_heartbeat_reason(self) -> str:
        link, t = self.link, self.opts.connect_timeout_s
        where = f"mavlink:{self.url}"
        if link.unsupported is not None:
            return (
                f"{where}: autopilot type {link.unsupported[0]} is not supported "
                "(cotsuav flies ArduPilot and PX4)"
            )
        if link.rejected:
            return (
                f"{where}: {link.rejected} message(s) rejected for a bad or missing MAVLink 2 "
                "signature (wrong signing key, or an unsigned autopilot?)"
            )
        return f"{where}: no heartbeat from an autopilot within {t:g} s (is it running? URL?)"

    def _no_ack_reason(self, what: str) -> str:
        hint = (
            " (signed link: wrong key?)"
            if self.link.signed
            else " (does the autopilot require MAVLink 2 signing?)"
        )
        return f"mavlink:{self.url}: the autopilot does not acknowledge {what}{hint}"

    def _take_off(self) -> None:
        link, o, fl = self.link, self.opts, self.flavour
        assert fl is not None
        deadline = time.monotonic() + o.estimate_timeout_s
        if not link.wait_for(lambda: link.telemetry is not None, o.estimate_timeout_s):
            raise VehicleError(
                f"mavlink:{self.url}: no LOCAL_POSITION_NED within {o.estimate_timeout_s:g} s "
                f"(no position estimate?{self._last_text()})"
            )
        start = self._telemetry().position_ned.copy()
        if o.yaw_deg is None:  # keep the heading at take-off (ATTITUDE comes at 10 Hz)
            link.wait_for(lambda: link.yaw_rad is not None, 1.0)
        yaw = np.radians(o.yaw_deg) if o.yaw_deg is not None else (link.yaw_rad or 0.0)
        link.yaw_target_rad = float(yaw)
        if fl.stream_before_switch:  # PX4: OFFBOARD only with setpoints already flowing
            link.stream_position(start)
            link.wait_slot(link.slots + int(0.5 * o.rate_hz), timeout=2.0)
        self._until_accepted("command", lambda: self._set_mode("command"), deadline)
        self._until_accepted("arming", self._arm, deadline)
        self._flying = True
        self._origin_ned = start
        if fl.name == "ardupilot":
            result = link.command_long(mav.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, o.altitude_m))

            # A lost ACK resends the command, and ArduCopter refuses a take-off once it is
            # taking off: a refusal stands only if the vehicle does not climb either.
            def rising() -> bool:
                return start[2] - link.telemetry.position_ned[2] >= TAKEOFF_RISE_M

            if result != RESULT_ACCEPTED and not link.wait_for(rising, TAKEOFF_RISE_WAIT_S):
                raise VehicleError(f"mavlink:{self.url}: take-off refused{self._last_text()}")
        else:
            link.stream_position(start + enu_to_ned(np.array([0.0, 0.0, o.altitude_m])))
        climbed = link.wait_for(
            lambda: start[2] - link.telemetry.position_ned[2] >= 0.95 * o.altitude_m - 0.05,
            o.takeoff_timeout_s,
        )
        if not climbed:
            raise VehicleError(
                f"mavlink:{self.url}: did not reach {o.altitude_m:g} m within "
                f"{o.takeoff_timeout_s:g} s"
            )
        self.link.fence_ned = self._fence.ned_box(self._origin_ned)
        if self.opts.range_floor:
            self.link.range_floor.floor_m = self.opts.min_height_m

    def _set_mode(self, mode: str) -> int | None:
        assert self.flavour is not None
        result = self.link.command_long(
            mav.MAV_CMD_DO_SET_MODE, self.flavour.set_mode_params(mode), timeout=0.5
        )
        if result == RESULT_ACCEPTED:
            self.link.wait_for(lambda: self.flavour.in_mode(self.link.heartbeat, mode), 2.5)
        return result

    def _arm(self) -> int | None:
        return self.link.command_long(mav.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), timeout=0.5)

    def _until_accepted(self, what: str, action, deadline: float) -> None:
        """Repeat ``action`` until ACCEPTED; refusals are retried until ``deadline``."""
        label = {"command": f"{self.flavour.name} command mode", "arming": "arming"}[what]
        answered = False
        while True:
            result = action()
            answered |= result is not None
            if result == RESULT_ACCEPTED:
                return
            if time.monotonic() + _RETRY_S > deadline:
                if not answered:
                    raise VehicleError(self._no_ack_reason(label))
                raise VehicleError(
                    f"mavlink:{self.url}: {label} refused for {self.opts.estimate_timeout_s:g} s"
                    f"{self._last_text()}"
                )
            self.link.wait_for(lambda: False, _RETRY_S)

    # -- safety ---------------------------------------------------------------------
    def _check_flags(self) -> None:
        """Safety-stop on a telemetry loss or a geofence breach the link has flagged."""
        link = self.link
        if link.telemetry_lost:
            self._safety_stop(
                f"telemetry lost: no LOCAL_POSITION_NED for {self.opts.telemetry_timeout_s:g} s"
            )
        if link.fence_breach is not None:
            self._safety_stop(
                self._fence.breach(link.fence_breach, self._origin_ned, link.breach_range_m)
            )

    def _safety_stop(self, reason: str) -> None:
        """Hold (zero velocity), land, and raise :class:`SafetyStop`."""
        self._stopped = reason
        self.commanded = np.zeros((1, 3))
        try:
            self.land()
        except VehicleError as exc:
            raise SafetyStop(f"mavlink:{self.url}: {reason}; not landed: {exc}") from None
        raise SafetyStop(f"mavlink:{self.url}: {reason}; held, then landed")

    def _command_land(self) -> None:
        link = self.link
        link.hold_zero(timeout=0.5)
        result = link.command_long(
            mav.MAV_CMD_DO_SET_MODE, self.flavour.set_mode_params("land"), timeout=0.5, attempts=5
        )
        if result != RESULT_ACCEPTED:
            link.command_long(mav.MAV_CMD_NAV_LAND, (), timeout=0.5, attempts=5)
        link.stop_stream()

    def _check_usable(self) -> None:
        if self._closed:
            raise VehicleError(f"mavlink:{self.url}: vehicle is closed")
        if self._stopped is not None:
            raise SafetyStop(f"mavlink:{self.url}: stopped earlier ({self._stopped})")

    def _telemetry(self):
        tel = self.link.telemetry
        if tel is None:
            raise VehicleError(f"mavlink:{self.url}: no telemetry yet")
        return tel

    def _last_text(self) -> str:
        texts = list(self.link.statustexts)
        return f': "{texts[-1]}"' if texts else ""
