"""The ``rotorpy`` backend for many vehicles at once: RotorPy's equations stepped with numpy.

:class:`RotorPyBatchVehicle` flies ``n`` copies of the vehicle of
:class:`~cotsuav.vehicles.rotorpy_vehicle.RotorPyVehicle` -- same airframe, same opaque
stabilizer (firmware shaping, RotorPy's ``cmd_vel`` SE(3) controller on the nominal mass,
the yaw-first mixer), same fixed-step RK4 at the stabilizer rate -- but evaluates RotorPy's
state derivative for the whole batch in one pass of array arithmetic instead of one
``Multirotor._s_dot_fn`` call per vehicle. The equations are RotorPy's
(:class:`~rotorpy.vehicles.multirotor.Multirotor` with ``aero=True``, no ground), written
out for arrays:

* rotor speeds: first-order lag ``w_r' = (w_cmd - w_r) / tau_m``;
* per rotor ``i`` at hub ``r_i`` (body frame), local air velocity ``u_i = v_a + omega x r_i``
  with ``v_a = R^T (v - wind)``; thrust ``k_eta w_i^2 + k_h (u_ix^2 + u_iy^2)`` along body z;
  rotor drag ``-w_i diag(k_d, k_d, k_z) u_i``; drag torque ``dir_i k_m w_i^2`` about body z;
* parasitic drag ``-|v_a| diag(c_D) v_a`` at the centre of mass;
* ``m v' = R F_B - m g e_z``, ``I omega' = M_B - omega x I omega``, ``q' = (1/2) q (x) omega``.

Every vehicle shares the airframe; only the payload (mass, roll/pitch inertia and the centre
of mass shift of :meth:`RotorPyParams.quad_params`) and the wind differ per vehicle. State
layout is RotorPy's 20-vector, stored component-major as ``(20, n)`` so each component is
one contiguous row. ``benchmarks/bench_rotorpy.py`` prints the cost per vehicle against
stock ``Multirotor.step``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..kinematics import shape_step
from .base import State, Vehicle, as_batch
from .rotorpy_params import DEFAULT_ROTORPY_PARAMS, GRAVITY, RotorPyParams
from .rotorpy_vehicle import rk4_step

_N_STATE = 20  # RotorPy's packed state: x(3) v(3) q(4) w(3) wind(3) rotor speeds(4)
_POS, _VEL, _QUAT, _RATE, _WIND, _ROT = (
    slice(0, 3),
    slice(3, 6),
    slice(6, 10),
    slice(10, 13),
    slice(13, 16),
    slice(16, 20),
)


def _rotation(q: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrices, shape ``(3, 3, n)``, of quaternions ``[x, y, z, w]``.

    Divides by ``|q|^2`` as scipy's ``Rotation.from_quat`` normalises (inside an RK4 stage
    the quaternion is not unit).
    """
    x, y, z, w = q
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    xw, yw, zw = s * x * w, s * y * w, s * z * w
    return np.array(
        [
            [1.0 - yy - zz, xy - zw, xz + yw],
            [xy + zw, 1.0 - xx - zz, yz - xw],
            [xz - yw, yz + xw, 1.0 - xx - yy],
        ]
    )


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for ``(3, n)`` arrays (np.cross wants the 3 on the last axis)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _fit(base: np.ndarray, d: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Per vehicle, the largest ``a`` in [0, 1] with ``lo <= base + a d <= hi`` on every rotor.

    ``base`` and ``d`` are ``(4, n)``; the elementwise twin of ``rotorpy_vehicle._fit``.
    """
    up, down = d > 0, d < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(up, (hi - base) / d, np.where(down, (lo - base) / d, 1.0))
    # A rotor already outside its range in the direction d pushes: nothing of d fits.
    a = np.where((up & (base < lo)) | (down & (base > hi)), np.minimum(a, 0.0), a)
    return np.clip(a.min(axis=0), 0.0, 1.0)


class BatchCommandShaper:
    """:class:`~cotsuav.vehicles.rotorpy_vehicle.CommandShaper` for ``n`` vehicles at once.

    Same formulas, per vehicle: saturation, ``a = k_v (u - v) + trim``, the climb/descent and
    lean-angle limits, anti-windup trim ``trim' = k_i (u - v)`` on unlimited axes only; it
    returns the set-point ``v_sp = v + a / k_v`` for RotorPy's ``cmd_vel`` loop.

    Parameters
    ----------
    params : RotorPyParams
        Stabilizer settings (gains in 1/s and 1/s^2, limits in m/s^2 and m/s).
    n : int
        Number of vehicles.
    """

    def __init__(self, params: RotorPyParams, n: int) -> None:
        self.p, self.n = params, n
        self.k_v = np.asarray(params.k_v, dtype=float)
        self.k_i = np.asarray(params.k_i, dtype=float)
        self.max_cmd = np.asarray(params.max_cmd_mps, dtype=float)
        self._tan_tilt = np.tan(np.radians(params.max_tilt_deg))
        self.reset()

    def reset(self) -> None:
        """Zero the integral trim (m/s^2), shape ``(n, 3)``."""
        self.trim = np.zeros((self.n, 3))

    def setpoint(self, cmd: np.ndarray, velocity: np.ndarray, h: float) -> np.ndarray:
        """Velocity set-points (m/s, ENU), shape ``(n, 3)``, after a control period ``h`` (s).

        ``cmd`` and ``velocity`` (m/s) are ``(n, 3)``; a NaN command is a hold (zero).
        """
        p = self.p
        u = np.clip(np.where(np.isfinite(cmd), cmd, 0.0), -self.max_cmd, self.max_cmd)
        err = u - velocity
        accel = self.k_v * err + self.trim
        limited = accel.copy()
        limited[:, 2] = np.clip(accel[:, 2], -p.max_descent_accel_mps2, p.max_climb_accel_mps2)
        cap = np.minimum(p.max_horizontal_accel_mps2, (GRAVITY + limited[:, 2]) * self._tan_tilt)
        horizontal = np.hypot(accel[:, 0], accel[:, 1])
        over = horizontal > cap
        # Scale only where over the cap, so an unlimited entry stays bit for bit as it was
        # (the anti-windup test below compares for equality).
        with np.errstate(divide="ignore", invalid="ignore"):
            limited[:, :2] *= np.where(over, cap / horizontal, 1.0)[:, None]
        free = limited == accel
        trim = self.trim + free * self.k_i * err * h
        self.trim = np.clip(trim, -p.trim_limit_mps2, p.trim_limit_mps2)
        return velocity + limited / self.k_v


class RotorPyBatchVehicle(Vehicle):
    """``n`` heavy-lift quadrotors on RotorPy's physics, stepped together (module docstring).

    Interface and semantics are those of
    :class:`~cotsuav.vehicles.rotorpy_vehicle.RotorPyVehicle`, with every array carrying one
    row per vehicle: commands and wind ``(n, 3)`` (m/s, ENU), payload ``(n,)`` (kg).

    Parameters
    ----------
    params : RotorPyParams
        Airframe, stabilizer and simulation settings, shared by every vehicle.
    seed : int, optional
        Seed of the measurement noise (for ``n = 1`` the same draws as ``RotorPyVehicle``).
    n : int
        Number of vehicles, >= 1.
    """

    def __init__(
        self, params: RotorPyParams = DEFAULT_ROTORPY_PARAMS, seed: int | None = None, n: int = 1
    ) -> None:
        if n < 1:
            raise ConfigError(f"rotorpy batch vehicle: n must be >= 1, got {n}")
        if params.substeps < 1:
            raise ConfigError("rotorpy batch vehicle: substeps must be >= 1")
        self.params, self.n, self.dt = params, int(n), params.dt
        self._h = params.dt / params.substeps
        self._rng = np.random.default_rng(seed)
        self.shaper = BatchCommandShaper(params, self.n)
        # Constants shared by the batch, read from the same quad_params dict RotorPy gets.
        qp = params.quad_params(0.0)
        hubs = np.array([qp["rotor_pos"][k] for k in ("r1", "r2", "r3", "r4")])
        self._rx, self._ry = hubs[:, 0:1], hubs[:, 1:2]  # (4, 1): broadcast over vehicles
        self._dir = np.asarray(qp["rotor_directions"], dtype=float)
        self._k_eta, self._k_m, self._k_h = qp["k_eta"], qp["k_m"], qp["k_h"]
        self._k_d, self._k_z, self._tau = qp["k_d"], qp["k_z"], qp["tau_m"]
        self._c_d = np.array([qp["c_Dx"], qp["c_Dy"], qp["c_Dz"]])[:, None]
        # The stabilizer: nominal mass and inertia, RotorPy's allocation matrix (thrust, roll
        # and pitch moments from r x e_z, yaw from k_m / k_eta) -- never told of a payload.
        self._m0 = qp["mass"]
        self._i0 = np.array([qp["Ixx"], qp["Iyy"], qp["Izz"]])[:, None]
        f_to_tm = np.vstack(
            [np.ones(4), hubs[:, 1], -hubs[:, 0], self._k_m / self._k_eta * self._dir]
        )
        self._tm_to_f = np.linalg.inv(f_to_tm)
        self._k_v = np.asarray(params.k_v, dtype=float)[:, None]
        self._f_lo = self._k_eta * params.rotor_speed_min**2
        self._f_hi = self._k_eta * params.rotor_speed_max**2
        self._payload = np.zeros(self.n)
        self._mass, self._rz = np.empty(self.n), np.empty(self.n)
        self._inertia = np.empty((3, self.n))
        self._set_plant(np.ones(self.n, dtype=bool))
        self._wind = np.zeros((self.n, 3))
        self.reset()

    # -- interface ------------------------------------------------------------------------
    def reset(self, position: np.ndarray | None = None) -> State:
        """Every vehicle at rest in the air at ``position`` (m, ENU; default the origin)."""
        self.t = 0.0
        s = np.zeros((_N_STATE, self.n))
        if position is not None:
            s[_POS] = as_batch(position, self.n).T
        s[9] = 1.0  # identity attitude, quaternion [x, y, z, w]
        # Rotors spinning at the speed that holds each vehicle's actual mass.
        s[_ROT] = np.sqrt(self._mass * GRAVITY / (4 * self._k_eta))
        s[_WIND] = self._wind.T
        self._s = s
        self._cmd = np.zeros((self.n, 3))
        self._rotor_cmd = s[_ROT].copy()
        self.shaper.reset()
        if getattr(self, "_shaping", None) is not None:
            self._ref = np.zeros((self.n, 3))
            self._ref_accel = np.zeros((self.n, 3))
        self._state = self._measure()
        return self._state

    def command(self, velocity: np.ndarray) -> None:
        """Velocity command (m/s, ENU), ``(n, 3)`` or ``(3,)``; kept as sent (NaN: hold)."""
        self._cmd = as_batch(velocity, self.n).copy()

    def set_wind(self, wind: np.ndarray) -> None:
        """Air velocity (m/s, ENU) per vehicle, ``(n, 3)`` or ``(3,)``."""
        self._wind = as_batch(wind, self.n).copy()

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        """Payload (kg) per vehicle, ``(n,)`` or scalar; the plant changes, the stabilizer not."""
        payload = as_batch(mass_kg, self.n, width=1)
        if np.any(payload < 0) or not np.all(np.isfinite(payload)):
            raise ValueError("payload mass must be finite and >= 0 kg")
        changed = payload != self._payload
        if changed.any():
            self._payload = payload
            self._set_plant(changed)

    @property
    def payload(self) -> np.ndarray:
        """Carried payload (kg), shape ``(n,)``."""
        return self._payload.copy()

    def set_shaping(self, accel_mps2: np.ndarray, jerk_mps3: np.ndarray | None = None) -> None:
        """Autopilot-style command shaping per vehicle and axis, ``(n, 3)``: the command is
        followed at most at ``accel_mps2`` (m/s^2), its acceleration changing at most at
        ``jerk_mps3`` (m/s^3; ``inf`` or None: no jerk limit), as
        :func:`cotsuav.kinematics.shape_step` (robustness campaigns). Reported back by
        :attr:`accel_limits_mps2`, as an autopilot reports its configured limits."""
        accel = np.broadcast_to(np.asarray(accel_mps2, float), (self.n, 3)).copy()
        if not np.all(np.isfinite(accel) & (accel > 0)):
            raise ValueError("rotorpy batch vehicle: acceleration limits must be > 0 m/s^2")
        jerk = (
            None
            if jerk_mps3 is None
            else np.broadcast_to(np.asarray(jerk_mps3, float), (self.n, 3))
        )
        self._shaping = (accel, jerk)
        self._ref = np.zeros((self.n, 3))
        self._ref_accel = np.zeros((self.n, 3))

    @property
    def accel_limits_mps2(self) -> np.ndarray | None:
        """The shaping's acceleration limits (m/s^2), ``(n, 3)``; None without shaping."""
        shaping = getattr(self, "_shaping", None)
        return None if shaping is None else shaping[0].copy()

    def step(self) -> State:
        """Advance ``dt`` (s): ``substeps`` stabilizer updates, each followed by one RK4 step."""
        shaping = getattr(self, "_shaping", None)
        sent = self._cmd
        if shaping is not None:  # the shaped reference stands in for the command this step
            target = np.where(np.isfinite(sent), sent, 0.0)
            self._ref, self._ref_accel = shape_step(
                self._ref, self._ref_accel, target, self.dt, *shaping
            )
            self._cmd = self._ref
        for _ in range(self.params.substeps):
            self._control_step(self._h)
        self._cmd = sent
        self.t += self.dt
        self._state = self._measure()
        return self._state

    def read(self) -> State:
        return self._state

    # -- plant ----------------------------------------------------------------------------
    def _set_plant(self, which: np.ndarray) -> None:
        """Mass (kg), inertia (kg m^2) and hub height (m) above the CoM of vehicles ``which``."""
        for mp in np.unique(self._payload[which]):
            qp = self.params.quad_params(float(mp))
            sel = which & (self._payload == mp)
            self._mass[sel] = qp["mass"]
            self._inertia[:, sel] = np.array([[qp["Ixx"]], [qp["Iyy"]], [qp["Izz"]]])
            # The payload moves the CoM down along body z only: every hub rises by as much.
            self._rz[sel] = qp["rotor_pos"]["r1"][2]

    def _s_dot(self, s: np.ndarray, rotor_cmd: np.ndarray) -> np.ndarray:
        """RotorPy's state derivative for the batch: ``s`` is ``(20, n)``, ``rotor_cmd`` (rad/s)
        ``(4, n)``. Inertia is diagonal and the flapping moment is zero (k_flap = 0) for every
        vehicle ``RotorPyParams`` describes, so both are left out."""
        q, rate, omega = s[_QUAT], s[_RATE], s[_ROT]
        rot = _rotation(q)
        air = s[_VEL] - s[_WIND]
        va = rot[0] * air[0] + rot[1] * air[1] + rot[2] * air[2]  # R^T (v - wind)
        wx, wy, wz = rate
        rx, ry, rz = self._rx, self._ry, self._rz
        # Air velocity at each hub, (4, n) per component: v_a + omega x r_i.
        ux = va[0] + (wy * rz - wz * ry)
        uy = va[1] + (wz * rx - wx * rz)
        uz = va[2] + (wx * ry - wy * rx)
        om2 = omega * omega
        fx = -self._k_d * omega * ux
        fy = -self._k_d * omega * uy
        fz = self._k_eta * om2 + self._k_h * (ux * ux + uy * uy) - self._k_z * omega * uz
        sx, sy, sz = fx.sum(axis=0), fy.sum(axis=0), fz.sum(axis=0)
        drag = -np.sqrt(va[0] ** 2 + va[1] ** 2 + va[2] ** 2) * self._c_d * va
        force = np.array([sx, sy, sz]) + drag
        # Sum of r_i x f_i (rz shared by the hubs) plus the rotors' drag torques about z.
        moment = np.array(
            [
                (ry * fz).sum(axis=0) - rz * sy,
                rz * sx - (rx * fz).sum(axis=0),
                (rx * fy - ry * fx).sum(axis=0) + self._k_m * (self._dir @ om2),
            ]
        )
        inertia = self._inertia
        out = np.empty_like(s)
        out[_POS] = s[_VEL]
        out[_VEL] = (
            rot[:, 0] * force[0] + rot[:, 1] * force[1] + rot[:, 2] * force[2]
        ) / self._mass
        out[5] -= GRAVITY
        qx, qy, qz, qw = q
        out[6] = 0.5 * (qw * wx - qz * wy + qy * wz)
        out[7] = 0.5 * (qz * wx + qw * wy - qx * wz)
        out[8] = 0.5 * (-qy * wx + qx * wy + qw * wz)
        out[9] = -0.5 * (qx * wx + qy * wy + qz * wz)
        out[_RATE] = (moment - _cross(rate, inertia * rate)) / inertia
        out[_WIND] = 0.0  # RotorPy keeps the air velocity in the state; it has no dynamics
        out[_ROT] = (rotor_cmd - omega) / self._tau
        return out

    def _stabilizer(self, s: np.ndarray, v_sp: np.ndarray) -> np.ndarray:
        """Rotor speed commands (rad/s), ``(4, n)``: RotorPy's ``cmd_vel`` SE(3) controller on
        the nominal mass and inertia, then the yaw-first mixer of ``rotorpy_vehicle.desaturate``.
        ``v_sp`` is the velocity set-point (m/s), ``(3, n)``."""
        rot, rate = _rotation(s[_QUAT]), s[_RATE]
        f_des = self._m0 * (self._k_v * (v_sp - s[_VEL]))
        f_des[2] += self._m0 * GRAVITY
        thrust = (f_des * rot[:, 2]).sum(axis=0)
        b3 = f_des / np.sqrt((f_des * f_des).sum(axis=0))
        # b2 = b3 x e_x normalised (the yaw set-point keeps body x East), b1 = b2 x b3.
        b2 = np.array([np.zeros(self.n), b3[2], -b3[1]]) / np.hypot(b3[1], b3[2])
        b1 = _cross(b2, b3)

        def dot(a: np.ndarray, k: int) -> np.ndarray:  # a . (column k of R)
            return (a * rot[:, k]).sum(axis=0)

        # vee of (R_des^T R - R^T R_des) / 2, from the off-diagonal entries of R_des^T R.
        att_err = 0.5 * np.array(
            [dot(b3, 1) - dot(b2, 2), dot(b1, 2) - dot(b3, 0), dot(b2, 0) - dot(b1, 1)]
        )
        i0 = self._i0
        p = self.params
        moment = i0 * (-p.kp_att * att_err - p.kd_att * rate) + _cross(rate, i0 * rate)
        # The mixer: thrust kept, then as much roll/pitch as fits, then as much yaw.
        inv = self._tm_to_f
        base = inv[:, 0:1] * thrust
        roll_pitch = inv[:, 1:3] @ moment[0:2]
        yaw = inv[:, 3:4] * moment[2]
        forces = base + roll_pitch + yaw
        lo, hi = self._f_lo, self._f_hi
        bad = ~np.all((forces >= lo) & (forces <= hi), axis=0)
        if bad.any():
            a_rp = _fit(base, roll_pitch, lo, hi)
            a_yaw = np.where(a_rp == 1.0, _fit(base + a_rp * roll_pitch, yaw, lo, hi), 0.0)
            forces = np.where(bad, base + a_rp * roll_pitch + a_yaw * yaw, forces)
        return np.sqrt(np.clip(forces, lo, hi) / self._k_eta)

    def _control_step(self, h: float) -> None:
        """One stabilizer update, then ``h`` seconds of physics with the motor command held."""
        s = self._s
        s[_WIND] = self._wind.T
        v_sp = self.shaper.setpoint(self._cmd, s[_VEL].T, h).T
        cmd = self._rotor_cmd = self._stabilizer(s, v_sp)
        s = rk4_step(lambda x: self._s_dot(x, cmd), s, h)
        s[_QUAT] /= np.sqrt((s[_QUAT] ** 2).sum(axis=0))  # as Multirotor.step after its solver
        self._s = s

    def _measure(self) -> State:
        p = self.params
        pos = self._s[_POS].T + p.pos_noise_m * self._rng.standard_normal((self.n, 3))
        vel = self._s[_VEL].T + p.vel_noise_mps * self._rng.standard_normal((self.n, 3))
        return State(self.t, pos, vel)

    # -- ground truth (simulation only) ---------------------------------------------------
    @property
    def true_position(self) -> np.ndarray:
        """Noise-free position (m, ENU), shape ``(n, 3)``."""
        return self._s[_POS].T.copy()

    @property
    def true_velocity(self) -> np.ndarray:
        """Noise-free velocity (m/s, ENU), shape ``(n, 3)``."""
        return self._s[_VEL].T.copy()

    @property
    def acceleration(self) -> np.ndarray:
        """True acceleration (m/s^2, ENU) at the current state, shape ``(n, 3)``."""
        return self._s_dot(self._s, self._rotor_cmd)[_VEL].T.copy()

    @property
    def attitude(self) -> np.ndarray:
        """Body-to-world attitude quaternions ``[x, y, z, w]``, shape ``(n, 4)``."""
        return self._s[_QUAT].T.copy()

    @property
    def rotor_speeds(self) -> np.ndarray:
        """Rotor speeds (rad/s), shape ``(n, 4)``."""
        return self._s[_ROT].T.copy()
