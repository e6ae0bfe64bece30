"""What the simulated autopilot (:mod:`.peer`) does, as plain data: its configuration and
the messages it accepted."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..builtin import DEFAULT_PARAMS, BuiltinParams

#: The built-in vehicle behind ArduCopter-like setpoint shaping: a 1 m/s step on ArduCopter
#: V4.7 SITL (GUIDED, default parameters) starts to move the vehicle about 0.2 s after the
#: setpoint and accelerates at up to 2.5-2.8 m/s^2 horizontally, 1.1 m/s^2 vertically, its
#: acceleration ramping in about 0.5 s (jerk ~5 m/s^3).
AUTOPILOT_PARAMS = replace(
    DEFAULT_PARAMS,
    delay_s=0.2,
    rate_limit_mps2=(2.5, 2.5, 1.0),
    jerk_limit_mps3=(5.0, 5.0, 5.0),
)
#: The speed limits an autopilot ships with (ArduCopter: cm/s; PX4: m/s), as the peer
#: answers them by default.
DEFAULT_SPEEDS = {
    "ardupilot": {"WPNAV_SPEED": 1000.0, "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0},
    "px4": {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_VEL_MAX_DN": 1.5},
}
#: Period of the position hold's swing (``PeerConfig.hold_swing_mps``, s).
HOLD_SWING_PERIOD_S = 6.0


@dataclass
class PeerConfig:
    """Behaviour of the simulated autopilot (SI units)."""

    autopilot: str = "ardupilot"  # or "px4"
    system_id: int = 1
    component_id: int = 1
    estimate_after_s: float = 0.0
    loss: float = 0.0
    delay_s: float = 0.0
    signing_key: bytes | None = None
    params: BuiltinParams = DEFAULT_PARAMS
    seed: int = 0
    #: Where the vehicle stands at boot (NED, m, from the EKF origin) and its heading (rad).
    home_ned: tuple[float, float, float] = (1.5, -0.7, 0.0)
    yaw_rad: float = 0.3
    climb_mps: float = 2.5
    land_mps: float = 1.5
    position_gain: float = 1.5
    position_speed_mps: float = 2.0
    #: A position hold that never comes to rest (PX4 SIH's swings on its wandering estimate):
    #: this much velocity (m/s) along East added to every position setpoint's command,
    #: swinging with a period of :data:`HOLD_SWING_PERIOD_S`.
    hold_swing_mps: float = 0.0
    #: A velocity loop that carries on after braking (PX4's integrator, charged while the
    #: position setpoints stopped the vehicle): this much velocity (m/s) along East added to
    #: the command of velocity setpoints, decaying with ``rest_creep_tau_s`` (s) from the
    #: first of them after any other kind (or none).
    rest_creep_mps: float = 0.0
    rest_creep_tau_s: float = 1.0
    #: A simulator that runs slower than real time, and not steadily (PX4 SIH: 0.85-0.97 of
    #: real time): the simulation clock runs at these rates of real time in turn, each for
    #: ``clock_rate_period_s`` (s of real time).
    clock_rates: tuple[float, ...] = (1.0,)
    clock_rate_period_s: float = 2.0
    #: A position estimate whose height drifts from the truth at this rate (m/s) from arming
    #: on (PX4 SIH's wandered -0.8 to +2.2 m from its truth over a flight): the autopilot
    #: flies, and reports, its estimate.
    height_drift_mps: float = 0.0
    #: Whether it streams a downward DISTANCE_SENSOR of the true height when asked (PX4 SIH's).
    range_finder: bool = False
    #: Whether it streams POSITION_TARGET_LOCAL_NED when asked (PX4's echo of its setpoint).
    echoes_setpoints: bool = True
    setpoint_timeout_s: float | None = None  # default: ArduPilot 3 s, PX4 1 s
    #: Parameters it answers PARAM_REQUEST_READ for (others go unanswered, as an unknown
    #: name does); None: its command shaping's acceleration, ArduPilot's ``WPNAV_ACCEL``
    #: (cm/s^2) or PX4's ``MPC_ACC_HOR`` (m/s^2), 10 m/s^2 where it shapes none, and the
    #: autopilot's default speed limits (:data:`DEFAULT_SPEEDS`).
    param_values: dict[str, float] | None = None
    #: Commands (MAV_CMD ids) whose first COMMAND_ACK is lost on the way back: the sender
    #: resends, and the autopilot sees the command twice.
    lose_first_ack: tuple[int, ...] = ()
    gimbal_heartbeat: bool = True
    heartbeat_hz: float = 1.0
    transport: str = "tcp"  # or "udp"


@dataclass
class Received:
    """A message the peer accepted, with its simulation time (ms)."""

    time_boot_ms: int
    kind: str
    fields: dict = field(default_factory=dict)
