"""Vehicles that run the autopilot themselves: ArduCopter SITL (``sitl``) and PX4 SIH
(``px4-sih``), each a simulator process (:mod:`cotsuav.vehicles.launcher`) flown over
MAVLink by a :class:`~cotsuav.vehicles.mavlink.MavlinkVehicle` on the process's own URL.

Names carry options after a ``?`` like ``mavlink:URL``, e.g.
``sitl?speedup=5&instance=1&mass_kg=4&fence_xy_m=30``: the launcher's options (below) and
every field of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`.

The process is started **lazily**, at the first :meth:`SitlVehicle.reset`: a payload is
frame mass from launch (ArduCopter SITL reads its frame mass once, from ``frame.json``; a
restart would throw away the boot and the EKF's convergence), so :meth:`SitlVehicle.configure`
must come before the first reset to carry one. Wind is applied by PARAM_SET once the
autopilot answers, before take-off (and again at once if configured while flying).

What maps to what:

* ArduCopter: wind speed -> ``SIM_WIND_SPD`` (m/s), wind direction -> ``SIM_WIND_DIR`` (deg,
  the direction it blows **from**, like cotsuav's), turbulence -> ``SIM_WIND_TURB`` (m/s);
  payload -> frame mass ``mass_kg`` (default 3.0 kg, SITL's quad) + payload, at launch.
* PX4 SIH: wind -> ``SIH_WIND_N``, ``SIH_WIND_E`` (m/s, pointing where the wind comes
  **from**: SIH's drag is ``-SIH_KDV (v + wind)``, so at rest it pushes against them;
  :func:`sih_wind`);
  payload -> ``SIH_MASS`` (kg, by PARAM_SET before take-off: its frame mass, ``mass_kg`` or
  the airframe's, plus the payload).

Autopilot parameters: an option named in capitals (``sitl?WPNAV_ACCEL=150&PSC_JERK_XY=2``,
``px4-sih?MPC_ACC_HOR=1.5``) is set by PARAM_SET (value in the parameter's own units) once the
autopilot answers, before take-off: a re-tuned autopilot (slower acceleration, jerk, input
time constant) to fly a controller designed on another tune.

What cannot be mapped: a payload picked up or dropped in flight (a mission's bricks, a
``payload_at_s`` > 0: the mass is there from take-off; :meth:`SitlVehicle.set_payload` warns
and does nothing), and gusts on PX4 (this SIH build has no turbulence parameter: refused).
"""

from __future__ import annotations

import atexit
import os
import time
import warnings

import numpy as np

from ..errors import ConfigError, VehicleError
from ..wind import dryden_parameters
from .base import State, Vehicle
from .launcher import ArduCopterSITL, SitlProcess
from .mavlink.options import MavlinkOptions, OptionLimits
from .mavlink.vehicle import MavlinkVehicle
from .px4_launcher import PX4SIH
from .sitl_names import coerce_sitl_options, parse_sitl_name

#: Longest wait for the simulator to accept the MAVLink connection (s).
START_TIMEOUT_S = 20.0


def turbulence_mps(wind_speed_mps: float, gust_intensity: float, height_m: float) -> float:
    """The horizontal Dryden turbulence sigma (m/s) of cotsuav's gust model at ``height_m``
    (``W20 = gust_intensity * wind_speed_mps``): what ``SIM_WIND_TURB`` is given."""
    if wind_speed_mps <= 0 or gust_intensity <= 0:
        return 0.0
    return float(dryden_parameters(height_m, gust_intensity * wind_speed_mps)["u"][0])


def sih_wind(speed_mps: float, from_deg: float) -> tuple[float, float]:
    """PX4 SIH's ``SIH_WIND_N``, ``SIH_WIND_E`` (m/s) for a wind of ``speed_mps`` (m/s) from
    ``from_deg`` (deg, clockwise from North, where it blows from).

    SIH adds them to the vehicle's velocity before its drag, ``-SIH_KDV (v + wind)``, so they
    point where the wind comes from (the air moves the other way). The recorded tunes show it:
    ``SIH_WIND_E=2.3`` left a first order 3.4 m/s^2 to speed up East and 6.4 West
    (``tests/data/px4_sih_x_tilt_drag.parquet``), ``-2.8`` 5.6 and 2.2.
    """
    frm = np.radians(from_deg)
    return speed_mps * float(np.cos(frm)), speed_mps * float(np.sin(frm))


class _LaunchedMavlink(MavlinkVehicle):
    """A MAVLink vehicle that knows its autopilot's process (to stop waiting once it died)."""

    def __init__(self, process: SitlProcess, url: str, **options: object) -> None:
        self._process = process
        super().__init__(url, **options)

    def _peer_gone(self) -> str | None:
        return self._process.dead_reason() or super()._peer_gone()


class SitlVehicle(OptionLimits, Vehicle):
    """ArduCopter SITL as a vehicle: the simulator process plus the MAVLink backend.

    Parameters
    ----------
    seed : int, optional
        Ignored (the simulator has its own noise); accepted for the common signature.
    binary : str, optional
        Simulator binary (else ``$COTSUAV_SITL_BINARY``, else ``arducopter`` on PATH).
    defaults : str, optional
        Parameter defaults file (default: ``copter.parm`` beside the binary).
    speedup : float
        Simulation speed over wall time; 5 by default (10 delays setpoints in vehicle time).
    instance : int
        SITL instance N (MAVLink on TCP 127.0.0.1:5760+10N).
    mass_kg : float, optional
        Frame mass (kg) without payload; default SITL's quad, 3.0 kg.
    keep_logs : str, optional
        Folder the onboard logs are copied to on :meth:`close`.
    **options
        Any field of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`.
    """

    realtime = True
    #: The vehicle name.
    kind = "sitl"

    def __init__(
        self,
        seed: int | None = None,
        binary: str | None = None,
        defaults: str | None = None,
        speedup: float = 5.0,
        instance: int = 0,
        mass_kg: float | None = None,
        keep_logs: str | os.PathLike[str] | None = None,
        params: dict[str, float] | None = None,
        **options: object,
    ) -> None:
        self._closed = True  # until fully built: close() then has nothing to do
        self.params = dict(params or {})
        self.n = 1
        self.opts = MavlinkOptions(**options)  # type: ignore[arg-type]  (checked now)
        self._mav_options = options
        self.dt = self.opts.dt
        self.keep_logs = None if keep_logs is None else str(keep_logs)
        self.mass_kg = mass_kg
        self.process = self._make_process(binary, defaults, speedup, instance)
        self.vehicle: MavlinkVehicle | None = None
        self.wind_speed_mps = 0.0
        self.wind_dir_deg = 0.0
        self.turbulence_mps = 0.0
        self.payload_kg = 0.0
        self._launched_payload_kg: float | None = None
        self._commanded = np.zeros((1, 3))
        self._closed = False
        atexit.register(self.close)

    def _make_process(self, binary, defaults, speedup, instance) -> SitlProcess:
        return ArduCopterSITL(binary=binary, instance=instance, defaults=defaults, speedup=speedup)

    # -- environment ------------------------------------------------------------------
    def configure(
        self,
        wind_speed_mps: float = 0.0,
        wind_dir_deg: float = 0.0,
        turbulence_mps: float = 0.0,
        payload_kg: float = 0.0,
    ) -> None:
        """Set the simulated wind and payload; call before the first :meth:`reset`.

        Parameters
        ----------
        wind_speed_mps : float
            Mean wind speed (m/s).
        wind_dir_deg : float
            Direction the wind blows from (deg clockwise from North).
        turbulence_mps : float
            Turbulence intensity (m/s, ArduCopter ``SIM_WIND_TURB``).
        payload_kg : float
            Payload (kg), added to the frame mass from take-off; the autopilot is not told.

        Raises
        ------
        ConfigError
            A negative value, or a payload changed once the simulator runs.
        """
        for name, value in (
            ("wind_speed_mps", wind_speed_mps),
            ("turbulence_mps", turbulence_mps),
            ("payload_kg", payload_kg),
        ):
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"{self.kind}: {name} must be a finite number >= 0, got {value}")
        self._check_turbulence(float(turbulence_mps))
        if self._launched_payload_kg is not None and payload_kg != self._launched_payload_kg:
            raise ConfigError(
                f"{self.kind}: the payload is frame mass from launch "
                f"({self._launched_payload_kg:g} kg); it cannot change to {payload_kg:g} kg "
                "once the simulator runs"
            )
        self.wind_speed_mps = float(wind_speed_mps)
        self.wind_dir_deg = float(wind_dir_deg)
        self.turbulence_mps = float(turbulence_mps)
        self.payload_kg = float(payload_kg)
        if self.vehicle is not None:
            self._apply_wind()

    def _check_turbulence(self, turbulence: float) -> None:
        return None

    def _apply_wind(self) -> None:
        link = self._mav().link
        link.set_param("SIM_WIND_DIR", self.wind_dir_deg % 360.0)
        link.set_param("SIM_WIND_TURB", self.turbulence_mps)
        link.set_param("SIM_WIND_SPD", self.wind_speed_mps)

    def _apply_mass(self) -> None:
        """Before the launch (ArduCopter: frame.json); after connecting (PX4: SIH_MASS)."""
        if self.payload_kg > 0 or self.mass_kg is not None:
            base = ArduCopterSITL.DEFAULT_MASS_KG if self.mass_kg is None else self.mass_kg
            self.process.mass_kg = base + self.payload_kg  # type: ignore[attr-defined]

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        """No effect: the payload is frame mass from launch (:meth:`configure`); warns once."""
        if not getattr(self, "_payload_warned", False):
            warnings.warn(
                f"{self.kind} vehicle: set_payload has no effect (a payload is frame mass from "
                "launch: configure(payload_kg=...) before the first reset)",
                stacklevel=2,
            )
            self._payload_warned = True

    # -- the Vehicle interface --------------------------------------------------------
    @property
    def url(self) -> str:
        """The simulator's pymavlink connection string."""
        return self.process.url

    @property
    def autopilot_brake_mps2(self) -> float | None:
        """The autopilot's braking of a velocity command (m/s^2), read back from it
        (:attr:`MavlinkVehicle.autopilot_brake_mps2`); None before the launch."""
        return None if self.vehicle is None else self.vehicle.autopilot_brake_mps2

    @property
    def commanded(self) -> np.ndarray:
        """The last velocity command after clipping (ENU, m/s), shape ``(1, 3)``."""
        return self.vehicle.commanded if self.vehicle is not None else self._commanded

    def reset(self, position: np.ndarray | None = None) -> State:
        """Launch the simulator if needed (see module docstring), then
        :meth:`MavlinkVehicle.reset` (take off, fly to ``position``, settle)."""
        if self._closed:
            raise VehicleError(f"{self.kind}: vehicle is closed")
        if self.vehicle is None:
            self._launch()
        return self._guard(lambda: self._mav().reset(position))

    def command(self, velocity: np.ndarray) -> None:
        """Set the velocity command (ENU, m/s); see :meth:`MavlinkVehicle.command`."""
        if self.vehicle is None:
            self._commanded = np.asarray(velocity, float).reshape(1, 3).copy()
            return
        self.vehicle.command(velocity)

    def step(self) -> State:
        """Send the command at the next setpoint slot and return the measured state."""
        return self._guard(lambda: self._mav().step())

    def read(self) -> State:
        """The newest measured state."""
        return self._guard(lambda: self._mav().read())

    def recorded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every telemetry sample since the last :meth:`reset`, with the command in force
        (:meth:`MavlinkVehicle.recorded`): what an acquisition records, not one per slot."""
        return self._guard(lambda: self._mav().recorded())

    def hold(self) -> None:
        """Hold where it is until the next command or reset (:meth:`MavlinkVehicle.hold`)."""
        if self.vehicle is not None:
            self._guard(self.vehicle.hold)

    def land(self) -> None:
        """Zero velocity, hold, land and wait until disarmed (the process keeps running)."""
        if self.vehicle is not None:
            self._guard(self.vehicle.land)

    def close(self) -> None:
        """Land (:meth:`MavlinkVehicle.close`), then stop the simulator process, also after an
        exception or Ctrl-C; copy the onboard logs to ``keep_logs`` first. Safe twice."""
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        try:
            if self.vehicle is not None:
                self._guard(self.vehicle.close)
        finally:
            self.process.stop(copy_logs_to=self.keep_logs)

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        """Close; a landing that fails while an error is already on its way (a dead link)
        does not hide that error: the process is stopped all the same."""
        try:
            self.close()
        except VehicleError:
            if exc_type is None:
                raise

    # -- internals ----------------------------------------------------------------------
    def _mav(self) -> MavlinkVehicle:
        if self.vehicle is None:
            raise VehicleError(f"{self.kind}: not started (reset() launches the simulator)")
        return self.vehicle

    def _guard(self, action):
        """Run ``action``; if the simulator process died meanwhile, say that instead."""
        try:
            return action()
        except VehicleError:
            # A killed simulator resets its socket as it exits: give the exit a moment to
            # become visible before blaming the link.
            reason = self.process.dead_reason()
            deadline = time.monotonic() + 1.0
            while reason is None and time.monotonic() < deadline:
                time.sleep(0.05)
                reason = self.process.dead_reason()
            if reason is not None:
                raise VehicleError(f"{self.kind}: {reason}") from None
            raise

    def _launch(self) -> None:
        self._apply_mass()
        self._launched_payload_kg = self.payload_kg
        self.process.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                self.vehicle = _LaunchedMavlink(self.process, self.url, **self._mav_options)
                break
            except VehicleError as exc:  # the simulator is not listening yet
                reason = self.process.dead_reason()
                if reason is not None:
                    raise VehicleError(f"{self.kind}: {reason}") from None
                if "cannot connect" not in str(exc) or time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.vehicle.command(self._commanded)
        self._guard(self._apply_params)
        self._guard(self._after_connect)

    def _apply_params(self) -> None:
        link = self._mav().link
        for name, value in self.params.items():
            link.set_param(name, value)

    def _after_connect(self) -> None:
        if self.wind_speed_mps > 0 or self.turbulence_mps > 0:
            self._apply_wind()

    @property
    def autopilot_speeds_mps(self) -> tuple[float, float, float] | None:
        """The autopilot's configured speed limits (m/s: horizontal, climb, descent), read back
        from it (:attr:`MavlinkVehicle.autopilot_speeds_mps`). The simulator is launched for
        them if it is not yet: a campaign is fitted to them before its first run."""
        if self._closed:
            raise VehicleError(f"{self.kind}: vehicle is closed")
        if self.vehicle is None:
            self._launch()
        return self._guard(lambda: self._mav().autopilot_speeds_mps)

    @property
    def accel_limits_mps2(self) -> tuple[float, float, float] | None:
        """The autopilot's configured acceleration limits (m/s^2) per ENU axis, read back
        from it (:attr:`MavlinkVehicle.accel_limits_mps2`); None before launch or if
        unreadable."""
        return None if self.vehicle is None else self.vehicle.accel_limits_mps2


class PX4SIHVehicle(SitlVehicle):
    """PX4 SITL with SIH as a vehicle (real time; see module docstring).

    Parameters
    ----------
    seed : int, optional
        Ignored; accepted for the common signature.
    binary : str, optional
        The ``px4`` binary (else ``$COTSUAV_PX4_BINARY``, else ``px4`` on PATH).
    instance : int
        PX4 instance N (cotsuav listens on UDP 127.0.0.1:14540+N).
    mass_kg : float, optional
        Vehicle mass ``SIH_MASS`` (kg) without payload; default the airframe's.
    keep_logs : str, optional
        Folder the ULog files are copied to on :meth:`close`.
    **options
        Any field of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`.
    """

    kind = "px4-sih"
    #: Options that differ from the MAVLink defaults unless given: SIH's position estimate
    #: wanders by 0.1-0.6 m (``benchmarks/px4_hold.py``), so "at rest at the start point"
    #: within the default 0.3 m could take longer than its 60 s, or never come.
    DEFAULT_OPTIONS: dict[str, object] = {"settle_tolerance_m": 0.6}
    #: Autopilot parameters set at boot unless given: the height estimate on SIH's range finder
    #: (flat ground, 0.1 m off the truth to 100 m) rather than its GPS, which reports 1.78 m
    #: of vertical accuracy (its error is 0.1 m), so the EKF dead-reckons the height for
    #: minutes: up to 1.7-2.3 m high in the z steps, two floor breaches in six random tunes,
    #: and 0.15 m/s rms on the vertical velocity (0.10 on the range finder).
    DEFAULT_PARAMS: dict[str, float] = {"EKF2_HGT_REF": 2, "EKF2_RNG_CTRL": 2}

    def __init__(
        self,
        seed: int | None = None,
        binary: str | None = None,
        instance: int = 0,
        mass_kg: float | None = None,
        keep_logs: str | os.PathLike[str] | None = None,
        params: dict[str, float] | None = None,
        **options: object,
    ) -> None:
        if mass_kg is not None and not 0 < mass_kg < 100:
            raise ConfigError(f"px4-sih: mass_kg must be in (0, 100) kg, got {mass_kg}")
        options = {**self.DEFAULT_OPTIONS, **options}
        super().__init__(
            seed,
            binary,
            instance=instance,
            mass_kg=mass_kg,
            keep_logs=keep_logs,
            params=params,
            **options,
        )

    def _make_process(self, binary, defaults, speedup, instance) -> SitlProcess:
        # Every parameter at boot too: the estimator's are read only then (PX4SIH).
        boot = {**self.DEFAULT_PARAMS, **self.params}
        return PX4SIH(binary=binary, instance=instance, boot_params=boot)

    def _check_turbulence(self, turbulence: float) -> None:
        if turbulence > 0:
            raise ConfigError(
                "px4-sih: PX4 SIH has no turbulence parameter (only SIH_WIND_N, SIH_WIND_E); "
                "fly without gusts"
            )

    def _apply_mass(self) -> None:
        return None  # by SIH_MASS once connected

    def _apply_wind(self) -> None:
        link = self._mav().link
        north, east = sih_wind(self.wind_speed_mps, self.wind_dir_deg)
        link.set_param("SIH_WIND_N", north)
        link.set_param("SIH_WIND_E", east)

    def _after_connect(self) -> None:
        if self.payload_kg > 0 or self.mass_kg is not None:
            link = self._mav().link
            base = self.mass_kg
            if base is None:
                base = link.get_param("SIH_MASS", timeout=3.0)
                if base is None:
                    raise VehicleError(f"{self.kind}: SIH_MASS not readable (no PARAM_VALUE)")
            mass = base + self.payload_kg
            thrust = link.get_param("SIH_T_MAX", timeout=3.0)
            if thrust is not None and mass * 9.81 >= 0.9 * 4 * thrust:
                raise ConfigError(
                    f"{self.kind}: {mass:g} kg is more than the SIH quad lifts with margin "
                    f"(4 x SIH_T_MAX = {4 * thrust:g} N: at most {0.9 * 4 * thrust / 9.81:.2f} kg);"
                    " fly a smaller payload or raise SIH_T_MAX"
                )
            link.set_param("SIH_MASS", mass)
        if self.wind_speed_mps > 0:
            self._apply_wind()


def make_sitl_vehicle(name: str, seed: int | None = None, **options: object) -> SitlVehicle:
    """Build a ``sitl`` or ``px4-sih`` vehicle from its name (options after ``?``) and
    keyword options (which win over the name's)."""
    kind, named = parse_sitl_name(name)
    extra = coerce_sitl_options(kind, dict(options)) if options else {}
    cls = SitlVehicle if kind == "sitl" else PX4SIHVehicle
    return cls(seed=seed, **{**named, **extra})
