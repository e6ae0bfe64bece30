"""What differs between ArduPilot and PX4: mode numbers and the way into the command mode.

* **ArduCopter** flies velocity setpoints in GUIDED (custom mode 4): set GUIDED, arm,
  MAV_CMD_NAV_TAKEOFF to a height relative to home, then stream setpoints. GUIDED and arming
  are refused ("PreArm: Need Position Estimate") until the EKF has a position, tens of
  seconds after boot, so both are retried within a bound.
* **PX4** flies them in OFFBOARD (main mode 6), which it only accepts while setpoints are
  already streaming: stream a position hold, switch to OFFBOARD, arm, then climb with a
  position setpoint. PX4's custom mode is ``main << 16 | sub << 24``.

Both land with DO_SET_MODE (ArduPilot LAND = 9, PX4 AUTO.LAND = main 4, sub 6) and disarm
by themselves on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

from .wire import AUTOPILOT_ARDUPILOT, AUTOPILOT_PX4

ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM_MODE_FLAG = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def px4_mode(main: int, sub: int = 0) -> int:
    """PX4 custom_mode word of a main mode and sub mode."""
    return (main << 16) | (sub << 24)


@dataclass(frozen=True)
class Flavour:
    """One autopilot family: its name and custom-mode numbers."""

    name: str
    #: mode name -> (custom_mode as seen in HEARTBEAT, DO_SET_MODE param2, param3)
    modes: dict[str, tuple[int, int, int]]
    #: True if the command mode needs setpoints streaming before the switch (PX4).
    stream_before_switch: bool
    #: True if the recorded command is timed by the autopilot's echo of it
    #: (POSITION_TARGET_LOCAL_NED): PX4 stamps it with its position controller's cycle
    #: (``vehicle_local_position_setpoint``), within 20 ms after it took the setpoint in, where
    #: the clock estimate stamped PX4 SIH's setpoints up to 0.18 s late (its clock's rate
    #: wanders, 0.85-0.97 of real time). ArduPilot stamps the echo when it sends it, one
    #: stream period late, and its own clock held the estimate within 1 ms (every edge of a
    #: SITL flight echoed exactly 20 ms after its stamp).
    commands_by_echo: bool = False
    #: Its acceleration-limit parameters per ENU axis (x, y, z; the least where several
    #: apply) and their scale to m/s^2.
    accel_params: tuple[tuple[str, ...], ...] = ((), (), ())
    accel_scale: float = 1.0
    #: Whether its command mode shapes every velocity change at the horizontal limit of
    #: ``accel_params`` (ArduCopter's GUIDED at ``WPNAV_ACCEL``): then that is how fast it
    #: brakes. PX4's OFFBOARD velocity setpoints go to its velocity loop as they are
    #: (``MPC_ACC_HOR`` is its position-mode trajectory's; the tilt limit bounds it).
    shapes_velocity: bool = False
    #: The braking (m/s^2) counted on where the shaping's parameter cannot be read: the
    #: autopilot's own default (ArduCopter's ``WPNAV_ACCEL`` 250 cm/s^2).
    default_brake_mps2: float | None = None
    #: Its speed-limit parameters (horizontal, climb, descent) and their scale to m/s. PX4
    #: clips an OFFBOARD velocity setpoint to them; ArduCopter's GUIDED does not, but where
    #: its shaped velocity passes the climb or descent limit it raises its z acceleration
    #: and jerk limits by twice the ratio (a z campaign past ``WPNAV_SPEED_DN`` 1 m/s
    #: validated at 12.6 / 16.3 % MAPD, its limit read 1.51 for 1.0 m/s^2).
    speed_params: tuple[str, str, str] | None = None
    speed_scale: float = 1.0

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        """DO_SET_MODE parameters 1-3 for ``mode``."""
        _, p2, p3 = self.modes[mode]
        return float(CUSTOM_MODE_FLAG), float(p2), float(p3)

    def in_mode(self, heartbeat: object, mode: str) -> bool:
        """Whether a HEARTBEAT reports ``mode``."""
        if heartbeat is None:
            return False
        want = self.modes[mode][0]
        have = int(heartbeat.custom_mode)  # type: ignore[attr-defined]
        if self.name == "px4":  # compare main and sub mode only
            return (have & 0xFFFF0000) == want
        return have == want

    def mode_name(self, heartbeat: object) -> str:
        """The name of the mode a HEARTBEAT reports (or its number)."""
        for name in self.modes:
            if self.in_mode(heartbeat, name):
                return name
        return str(getattr(heartbeat, "custom_mode", "?"))


ARDUPILOT = Flavour(
    "ardupilot",
    {"command": (4, 4, 0), "land": (9, 9, 0), "hold": (5, 5, 0)},
    stream_before_switch=False,
    accel_params=(("WPNAV_ACCEL",), ("WPNAV_ACCEL",), ("WPNAV_ACCEL_Z",)),  # cm/s^2
    accel_scale=0.01,
    shapes_velocity=True,
    default_brake_mps2=2.5,
    speed_params=("WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN"),  # cm/s
    speed_scale=0.01,
)
PX4 = Flavour(
    "px4",
    {
        "command": (px4_mode(6), 6, 0),
        "land": (px4_mode(4, 6), 4, 6),
        "hold": (px4_mode(4, 3), 4, 3),
    },
    stream_before_switch=True,
    commands_by_echo=True,
    accel_params=(("MPC_ACC_HOR",), ("MPC_ACC_HOR",), ("MPC_ACC_UP_MAX", "MPC_ACC_DOWN_MAX")),
    speed_params=("MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN"),
)


def flavour_of(autopilot: int) -> Flavour:
    """The :class:`Flavour` of a HEARTBEAT ``autopilot`` value."""
    return {AUTOPILOT_ARDUPILOT: ARDUPILOT, AUTOPILOT_PX4: PX4}[autopilot]


def is_armed(heartbeat: object) -> bool:
    """Whether a HEARTBEAT says the vehicle is armed."""
    return heartbeat is not None and bool(int(heartbeat.base_mode) & ARMED_FLAG)  # type: ignore[attr-defined]
