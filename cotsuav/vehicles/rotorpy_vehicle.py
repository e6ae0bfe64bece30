"""The ``rotorpy`` backend: 6-DOF rigid-body physics from RotorPy behind an opaque stabilizer.

The stand-in for the maker's hardware-in-loop simulator: full quadrotor physics we did not
write (RotorPy's :class:`~rotorpy.vehicles.multirotor.Multirotor`: rigid body, first-order
motors, rotor drag, induced inflow, translational lift, parasitic drag against the air
velocity) driven by a stabilizer the user cannot see into:

1. **Firmware command shaping** (:class:`CommandShaper`): a NaN command is a hold (zero
   velocity), commands saturate at ``max_cmd_mps``, an integral trim removes steady velocity
   errors (drag, wind, an unknown payload) and the requested acceleration is limited
   (tilt, climb, descent short of zero thrust). It hands RotorPy a velocity set-point.
2. **RotorPy's ``cmd_vel`` controller**, unchanged: velocity P loop, SE(3) attitude PD loop and
   motor allocation -- evaluated on a second ``Multirotor`` built with the *nominal* mass and
   inertia. The physics ``Multirotor`` carries the payload; the stabilizer is never told.

Frames: RotorPy's world frame is ENU (z up, gravity along -z; its ArduPilot and PX4 bridges
convert ENU to NED), the same as cotsuav's, so positions, velocities and wind pass straight
through. Its body frame is x forward, y left, z up; the yaw set-point keeps body x East.

Speed: instead of ``Multirotor.step`` (``scipy.integrate.solve_ivp`` every call) each
stabilizer update is followed by one classical RK4 step over RotorPy's own state derivative
``Multirotor._s_dot_fn`` -- the same equations, a fixed step (see
``benchmarks/bench_rotorpy.py`` for the speed-up and the agreement with the stock stepper).
One vehicle per instance; the experiment runner flies runs in parallel processes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import ConfigError
from .base import State, Vehicle, as_batch
from .rotorpy_params import DEFAULT_ROTORPY_PARAMS, GRAVITY, RotorPyParams

try:
    from rotorpy.vehicles.multirotor import Multirotor
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ConfigError("the rotorpy vehicle needs RotorPy: pip install 'cotsuav[rotorpy]'") from exc

_N_STATE = 20  # RotorPy's packed state: x(3) v(3) q(4) w(3) wind(3) rotor speeds(4)
_POS, _VEL, _QUAT, _WIND, _ROTORS = slice(0, 3), slice(3, 6), slice(6, 10), slice(13, 16), 16


class CommandShaper:
    """The firmware between the user's velocity command and RotorPy's ``cmd_vel`` loop.

    It computes the acceleration the stabilizer should ask for,
    ``a = k_v (u - v) + trim`` with ``trim' = k_i (u - v)``, limits it, and returns the
    set-point ``v_sp = v + a / k_v`` for which RotorPy's ``a = k_v (v_sp - v)`` is exactly that
    limited acceleration.
    """

    def __init__(self, params: RotorPyParams) -> None:
        self.p = params
        self.k_v = np.asarray(params.k_v, dtype=float)
        self.k_i = np.asarray(params.k_i, dtype=float)
        self.max_cmd = np.asarray(params.max_cmd_mps, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.trim = np.zeros(3)

    def setpoint(self, cmd: np.ndarray, velocity: np.ndarray, h: float) -> np.ndarray:
        """Velocity set-point (m/s, ENU) for RotorPy's ``cmd_vel`` after a control period ``h``."""
        p = self.p
        u = np.clip(np.where(np.isfinite(cmd), cmd, 0.0), -self.max_cmd, self.max_cmd)
        err = u - velocity
        accel = self.k_v * err + self.trim
        limited = accel.copy()
        limited[2] = np.clip(accel[2], -p.max_descent_accel_mps2, p.max_climb_accel_mps2)
        # The lean-angle limit: horizontal force at most tan(tilt) times the vertical force.
        cap = min(
            p.max_horizontal_accel_mps2, (GRAVITY + limited[2]) * np.tan(np.radians(p.max_tilt_deg))
        )
        horizontal = float(np.hypot(accel[0], accel[1]))
        if horizontal > cap:
            limited[:2] *= cap / horizontal
        # Anti-windup: the trim only integrates on axes whose request was not limited (the
        # limits leave an unlimited entry bit for bit as it was).
        free = limited == accel
        trim = self.trim + free * self.k_i * err * h
        self.trim = np.clip(trim, -p.trim_limit_mps2, p.trim_limit_mps2)
        return velocity + limited / self.k_v


def _build(params: RotorPyParams, payload_kg: float) -> Multirotor:
    # Ground contact off: every run is flown in the air, and RotorPy's ground model would
    # clamp a vehicle reset at z = 0.
    return Multirotor(
        params.quad_params(payload_kg),
        control_abstraction="cmd_vel",
        aero=True,
        enable_ground=False,
    )


def _fit(base: np.ndarray, d: np.ndarray, lo: float, hi: float) -> float:
    """Largest ``a`` in [0, 1] with ``lo <= base + a d <= hi`` on every rotor (0 if none)."""
    a = 1.0
    for b, di in zip(base, d, strict=True):
        if di > 0:
            a = min(a, (hi - b) / di)
            if b < lo:
                a = min(a, 0.0)
        elif di < 0:
            a = min(a, (lo - b) / di)
            if b > hi:
                a = min(a, 0.0)
    return max(a, 0.0)


def desaturate(vehicle: Multirotor, speeds: np.ndarray) -> np.ndarray:
    """Motor speeds within the rotors' limits, giving up yaw first, then roll and pitch.

    RotorPy's allocation returns whatever speeds the wrench needs, even beyond the motors'
    range; clipping each motor then distorts the roll and pitch moments too, and a large yaw
    demand in fast flight can tumble the vehicle. A flight controller's mixer instead keeps the
    thrust, scales the yaw moment down until every motor fits, and only then the roll and
    pitch moments.
    """
    k = vehicle.k_eta
    lo, hi = k * vehicle.rotor_speed_min**2, k * vehicle.rotor_speed_max**2
    forces = k * np.sign(speeds) * speeds**2
    tm = vehicle.f_to_TM @ forces
    inv = vehicle.TM_to_f
    thrust_only = inv[:, 0] * tm[0]
    roll_pitch = inv[:, 1:3] @ tm[1:3]
    yaw = inv[:, 3] * tm[3]
    if not np.all((thrust_only + roll_pitch + yaw >= lo) & (thrust_only + roll_pitch + yaw <= hi)):
        a_rp = _fit(thrust_only, roll_pitch, lo, hi)
        a_yaw = _fit(thrust_only + a_rp * roll_pitch, yaw, lo, hi) if a_rp == 1.0 else 0.0
        forces = thrust_only + a_rp * roll_pitch + a_yaw * yaw
    forces = np.clip(forces, lo, hi)
    return np.sqrt(forces / k)


def rk4_step(f: Callable[[np.ndarray], np.ndarray], s: np.ndarray, h: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of ``s' = f(s)`` over ``h``."""
    k1 = f(s)
    k2 = f(s + 0.5 * h * k1)
    k3 = f(s + 0.5 * h * k2)
    k4 = f(s + h * k3)
    return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class RotorPyVehicle(Vehicle):
    """One heavy-lift quadrotor on RotorPy physics (see module docstring).

    Parameters
    ----------
    params : RotorPyParams
        Airframe, stabilizer and simulation settings (:mod:`cotsuav.vehicles.rotorpy_params`).
    seed : int, optional
        Seed of the measurement noise.
    n : int
        Must be 1: one vehicle per instance (run several instances in parallel processes).
    """

    def __init__(
        self, params: RotorPyParams = DEFAULT_ROTORPY_PARAMS, seed: int | None = None, n: int = 1
    ) -> None:
        if n != 1:
            raise ConfigError(f"rotorpy vehicle: one vehicle per instance, got n={n}")
        if params.substeps < 1:
            raise ConfigError("rotorpy vehicle: substeps must be >= 1")
        self.params, self.n, self.dt = params, 1, params.dt
        self._h = params.dt / params.substeps
        self._rng = np.random.default_rng(seed)
        self.shaper = CommandShaper(params)
        #: Nominal-mass Multirotor whose cmd_vel controller is the stabilizer.
        self.stabilizer = _build(params, 0.0)
        #: Multirotor with the actual mass and inertia: the physics.
        self.plant = _build(params, 0.0)
        self._payload = 0.0
        self._wind = np.zeros(3)
        self.reset()

    # -- interface ------------------------------------------------------------------------
    def reset(self, position: np.ndarray | None = None) -> State:
        self.t = 0.0
        s = np.zeros(_N_STATE)
        if position is not None:
            s[_POS] = as_batch(position, 1)[0]
        s[_QUAT] = (0.0, 0.0, 0.0, 1.0)
        # Rotors spinning at the speed that holds the actual mass: at rest in the air.
        s[_ROTORS:] = self.params.hover_rotor_speed(self._payload)
        s[_WIND] = self._wind
        self._s = s
        self._cmd = np.zeros(3)
        self._rotor_cmd = s[_ROTORS:].copy()
        self.shaper.reset()
        self._state = self._measure()
        return self._state

    def command(self, velocity: np.ndarray) -> None:
        # Kept as sent (NaN included): the shaper turns a NaN into a hold.
        self._cmd = as_batch(velocity, 1)[0].copy()

    def set_wind(self, wind: np.ndarray) -> None:
        self._wind = as_batch(wind, 1)[0].copy()

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        payload = float(as_batch(mass_kg, 1, width=1)[0])
        if payload < 0 or not np.isfinite(payload):
            raise ValueError("payload mass must be finite and >= 0 kg")
        if payload != self._payload:
            self._payload = payload
            self.plant = _build(self.params, payload)

    @property
    def payload(self) -> np.ndarray:
        """Carried payload (kg), shape ``(1,)``."""
        return np.array([self._payload])

    def step(self) -> State:
        for _ in range(self.params.substeps):
            self._control_step(self._h)
        self.t += self.dt
        self._state = self._measure()
        return self._state

    def read(self) -> State:
        return self._state

    # -- simulation -----------------------------------------------------------------------
    def _control_step(self, h: float) -> None:
        """One stabilizer update, then ``h`` seconds of physics with the motor command held."""
        s = self._s
        s[_WIND] = self._wind  # RotorPy keeps the air velocity in the state; it has no dynamics
        v_sp = self.shaper.setpoint(self._cmd, s[_VEL], h)
        state = Multirotor._unpack_state(s)
        cmd = self.stabilizer.get_cmd_motor_speeds(state, {"cmd_v": v_sp})
        self._rotor_cmd = desaturate(self.stabilizer, cmd)
        s = self.integrate(s, self._rotor_cmd, h)
        s[_QUAT] /= np.linalg.norm(s[_QUAT])  # as Multirotor.step does after its solver
        self._s = s

    def integrate(self, s: np.ndarray, rotor_cmd: np.ndarray, h: float) -> np.ndarray:
        """Advance RotorPy's state vector ``s`` by ``h`` with constant rotor command (RK4)."""
        plant = self.plant
        return rk4_step(lambda x: plant._s_dot_fn(0.0, x, rotor_cmd), s, h)

    def _measure(self) -> State:
        p = self.params
        pos = self._s[_POS] + p.pos_noise_m * self._rng.standard_normal(3)
        vel = self._s[_VEL] + p.vel_noise_mps * self._rng.standard_normal(3)
        return State(self.t, pos[None, :], vel[None, :])

    # -- ground truth (simulation only) ---------------------------------------------------
    @property
    def true_position(self) -> np.ndarray:
        """Noise-free position (m, ENU), shape ``(1, 3)``."""
        return self._s[_POS][None, :].copy()

    @property
    def true_velocity(self) -> np.ndarray:
        """Noise-free velocity (m/s, ENU), shape ``(1, 3)``."""
        return self._s[_VEL][None, :].copy()

    @property
    def acceleration(self) -> np.ndarray:
        """True acceleration (m/s^2, ENU) at the current state, shape ``(1, 3)``."""
        s_dot = self.plant._s_dot_fn(0.0, self._s, self._rotor_cmd)
        return s_dot[_VEL][None, :].copy()

    @property
    def attitude(self) -> np.ndarray:
        """Body-to-world attitude quaternion ``[x, y, z, w]``, shape ``(1, 4)``."""
        return self._s[_QUAT][None, :].copy()

    @property
    def rotor_speeds(self) -> np.ndarray:
        """Rotor speeds (rad/s), shape ``(1, 4)``."""
        return self._s[_ROTORS:][None, :].copy()
