"""Options of the MAVLink backend: flight, safety and signing, with their defaults.

A vehicle name ``mavlink:URL`` may carry options after a ``?``, e.g.
``mavlink:tcp:127.0.0.1:5760?altitude_m=3&fence_xy_m=15&max_speed_xy_mps=2``;
the same names are keyword arguments of :class:`~cotsuav.vehicles.mavlink.MavlinkVehicle`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qsl

from ...errors import ConfigError

#: Environment variable read for the MAVLink 2 signing key when none is given.
KEY_ENV = "COTSUAV_MAVLINK_KEY"
#: Highest setpoint rate (Hz) the backend sends.
MAX_RATE_HZ = 50.0
#: Where a vehicle may rest before a run (:attr:`MavlinkOptions.rest`).
REST_MODES = ("auto", "hold", "velocity")


@dataclass(frozen=True)
class MavlinkOptions:
    """Flight and safety options (SI units; positions are ENU from the start point).

    Attributes
    ----------
    rate_hz : float
        Velocity setpoint rate (Hz), on the autopilot's clock; at most 50. ``Vehicle.dt`` is
        its inverse.
    telemetry_hz : float
        LOCAL_POSITION_NED rate asked for with SET_MESSAGE_INTERVAL (Hz).
    altitude_m : float
        Take-off height above the start point (m); ``reset()`` with no position hovers there.
        The ENU origin of the backend is the start point (where the vehicle armed).
    fixed_yaw : bool
        Send velocity plus a fixed yaw (type_mask 2503) so the vehicle keeps its heading;
        False sends velocity only (3527).
    yaw_deg : float or None
        The fixed heading (deg, clockwise from North); None keeps the heading at take-off.
    max_speed_xy_mps, max_speed_z_mps : float
        Speed limits (m/s): horizontal speed (norm) and vertical speed; commands are clipped.
    fence_xy_m : float
        Half-size (m) of the geofence box around the start point, East and North; leaving
        the box commands a hold, then a landing.
    fence_height_m : float
        The box's ceiling: the highest height above the start point allowed (m).
    min_height_m : float
        The box's floor: the lowest height above the start point allowed in flight (m).
    fence_brake_mps2 : float or None
        The braking (m/s^2) a run's fence guard counts on: an x/y run ends where its
        command toward a wall would take the vehicle, braking so after 0.3 s, to a stop
        less than 0.5 m inside it (:mod:`cotsuav.experiments.fence_guard`). None (default):
        4 m/s^2, or the autopilot's own braking where it shapes velocity commands and that
        is slower (ArduCopter: ``WPNAV_ACCEL`` read back).
    range_floor : bool
        Hold the floor on a downward range finder too, where the autopilot streams one
        (DISTANCE_SENSOR): three readings in a row under ``min_height_m`` are a breach,
        whatever the position estimate says. Off where the flight goes down onto things
        (a mission's grips on a real vehicle: over a brick the range is to its top).
    telemetry_timeout_s : float
        Telemetry older than this (s) -> zero velocity, and the run stops.
    command_timeout_s : float
        A moving command not renewed by ``step()`` for this long (s) turns into a position
        hold where the vehicle then is (a zero velocity drifts on PX4's velocity loop).
    hold_before_land_s : float
        Zero-velocity hold (s) before landing at the end or after a safety stop.
    connect_timeout_s : float
        Longest wait for the autopilot's heartbeat (s).
    estimate_timeout_s : float
        Longest wait for the position estimate, GUIDED / OFFBOARD being refused meanwhile (s).
    takeoff_timeout_s, land_timeout_s, reset_timeout_s : float
        Longest take-off, landing (until disarmed) and return to a start point (s).
    settle_s : float
        Time at rest before each run (s), after the flight to the start point.
    settle_tolerance_m : float
        Distance to the start point counted as there (m); resting on a zero-velocity command,
        the vehicle may drift three times that from it.
    rest : str
        Where the vehicle rests before a run: ``"hold"``, on the position hold at the start
        point (within ``settle_tolerance_m``); ``"velocity"``, on a zero-velocity command (the
        run's own mode) once it has arrived there; ``"auto"`` (default), on the hold until one
        does not come to rest within ``hold_rest_s`` of arriving, on zero velocity from then
        on. ArduCopter's hold rests, and its velocity mode keeps correcting the position error
        of a zero-velocity rest into the run; PX4 SIH's hold swings about its point.
    hold_rest_s : float
        How long (s) ``"auto"`` waits for the position hold to rest before it gives up on it.
    signing_key_file : str or None
        File with the MAVLink 2 signing key: 64 hex digits, or a passphrase (SHA-256 of it).
    signing_key_env : str
        Environment variable with the key when no file is given (default ``COTSUAV_MAVLINK_KEY``).
    source_system, source_component : int
        The MAVLink ids cotsuav sends as (a GCS by default).
    """

    rate_hz: float = 20.0
    telemetry_hz: float = 50.0
    altitude_m: float = 1.5
    fixed_yaw: bool = True
    yaw_deg: float | None = None
    max_speed_xy_mps: float = 5.0
    max_speed_z_mps: float = 3.0
    fence_xy_m: float = 20.0
    fence_height_m: float = 10.0
    min_height_m: float = 0.5
    fence_brake_mps2: float | None = None
    range_floor: bool = True
    telemetry_timeout_s: float = 0.5
    command_timeout_s: float = 0.5
    hold_before_land_s: float = 1.0
    connect_timeout_s: float = 30.0
    estimate_timeout_s: float = 90.0
    takeoff_timeout_s: float = 60.0
    land_timeout_s: float = 120.0
    reset_timeout_s: float = 60.0
    settle_s: float = 2.0
    settle_tolerance_m: float = 0.3
    rest: str = "auto"
    hold_rest_s: float = 20.0
    signing_key_file: str | None = None
    signing_key_env: str = KEY_ENV
    source_system: int = 255
    source_component: int = 190

    def __post_init__(self) -> None:
        if not 0 < self.rate_hz <= MAX_RATE_HZ:
            raise ConfigError(
                f"mavlink: rate_hz must be in (0, {MAX_RATE_HZ:g}] Hz, got {self.rate_hz}"
            )
        if not 0 < self.telemetry_hz <= 200:
            raise ConfigError(
                f"mavlink: telemetry_hz must be in (0, 200] Hz, got {self.telemetry_hz}"
            )
        positive = (
            "altitude_m",
            "max_speed_xy_mps",
            "max_speed_z_mps",
            "telemetry_timeout_s",
            "command_timeout_s",
            "connect_timeout_s",
            "settle_tolerance_m",
            "hold_rest_s",
            "fence_xy_m",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"mavlink: {name} must be > 0, got {getattr(self, name)}")
        brake = self.fence_brake_mps2
        number = isinstance(brake, (int, float)) and not isinstance(brake, bool)
        if brake is not None and not (number and math.isfinite(brake) and brake > 0):
            raise ConfigError(f"mavlink: fence_brake_mps2 must be > 0, got {brake}")
        if self.rest not in REST_MODES:
            raise ConfigError(
                f"mavlink: rest must be one of {', '.join(REST_MODES)}, got {self.rest!r}"
            )
        if not 0 <= self.min_height_m < self.altitude_m < self.fence_height_m:
            raise ConfigError(
                "mavlink: need 0 <= min_height_m < altitude_m < fence_height_m, got "
                f"{self.min_height_m:g}, {self.altitude_m:g}, {self.fence_height_m:g} m"
            )

    @property
    def dt(self) -> float:
        """Setpoint period (s)."""
        return 1.0 / self.rate_hz

    @property
    def fence_box_m(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The geofence box (ENU from the start point, m): its low and high corners."""
        xy = self.fence_xy_m
        return (-xy, -xy, self.min_height_m), (xy, xy, self.fence_height_m)

    def signing_key(self) -> bytes | None:
        """The 32-byte signing key from the file or the environment variable, or None."""
        if self.signing_key_file:
            path = Path(self.signing_key_file).expanduser()
            try:
                text = path.read_text(encoding="utf-8")
            except OSError as exc:
                raise ConfigError(f"{path}: cannot read the signing key ({exc.strerror})") from None
            return key_from_text(text, str(path))
        text = os.environ.get(self.signing_key_env)
        if text:
            return key_from_text(text, f"${self.signing_key_env}")
        return None


class OptionLimits:
    """The limits a vehicle flown on :class:`MavlinkOptions` (its ``opts``) states to the
    programs that fly it: speed limits, the geofence box, the fence guard's braking."""

    opts: MavlinkOptions

    @property
    def max_speed_mps(self) -> tuple[float, float, float]:
        """Speed limits (m/s) per ENU axis (x, y horizontal; z vertical)."""
        o = self.opts
        return (o.max_speed_xy_mps, o.max_speed_xy_mps, o.max_speed_z_mps)

    @property
    def fence_box_m(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The geofence box (ENU from the start point, m): its low and high corners."""
        return self.opts.fence_box_m

    @property
    def fence_brake_mps2(self) -> float | None:
        """The braking (m/s^2) a run's fence guard counts on (option ``fence_brake_mps2``);
        None: the guard's own, or the autopilot's (``autopilot_brake_mps2``) where slower."""
        return self.opts.fence_brake_mps2


def key_from_text(text: str, where: str = "key") -> bytes:
    """A MAVLink 2 signing key: 64 hex digits as is, any other text by SHA-256 (a passphrase)."""
    text = text.strip()
    if not text:
        raise ConfigError(f"{where}: the signing key is empty")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


_FIELDS = {f.name: f for f in dataclasses.fields(MavlinkOptions)}


def parse_vehicle_name(name: str) -> tuple[str, dict[str, object]]:
    """Split ``mavlink:URL?key=value&...`` into the pymavlink URL and typed options."""
    if not name.startswith("mavlink:"):
        raise ConfigError(f"not a MAVLink vehicle name: {name!r} (expected mavlink:URL)")
    rest = name[len("mavlink:") :]
    url, _, query = rest.partition("?")
    if not url:
        raise ConfigError("mavlink: no URL (e.g. mavlink:tcp:127.0.0.1:5760)")
    options = {k: v for k, v in parse_qsl(query, keep_blank_values=True)} if query else {}
    return url, coerce_options(options)


def coerce_options(raw: dict[str, object]) -> dict[str, object]:
    """Check option names and turn strings into the types :class:`MavlinkOptions` wants."""
    out: dict[str, object] = {}
    for key, value in raw.items():
        if key not in _FIELDS:
            known = ", ".join(sorted(_FIELDS))
            raise ConfigError(f"mavlink: unknown option {key!r} (known: {known})")
        out[key] = _coerce(key, value) if isinstance(value, str) else value
    return out


def _coerce(key: str, value: str) -> object:
    default = _FIELDS[key].default
    try:
        if isinstance(default, bool):
            if value.lower() not in ("1", "0", "true", "false", "yes", "no"):
                raise ValueError(value)
            return value.lower() in ("1", "true", "yes")
        if isinstance(default, int):
            return int(value)
        if isinstance(default, float) or key in ("yaw_deg", "fence_brake_mps2"):
            return None if value.lower() in ("", "none") else float(value)
    except ValueError:
        raise ConfigError(f"mavlink: option {key}={value!r} is not a valid value") from None
    return value
