"""Built-in reduced-order COTS multirotor: the default stand-in for a maker's HiL simulator.

Per axis (ENU; index 0 = x East, 1 = y North, 2 = z Up) the vehicle is

* a **transport delay** of ``delay_s`` on the command, then **saturation** at
  ``max_cmd_mps`` and optional autopilot-style **command shaping**: an acceleration limit
  ``rate_limit_mps2`` (m/s^2) on the velocity reference and, with it, a jerk limit
  ``jerk_limit_mps3`` (m/s^3): the reference accelerates toward the command along the
  braking curve of :mod:`cotsuav.kinematics` (so it stops accelerating without overshoot),
  its acceleration changing at most at the jerk limit, as ArduPilot's and PX4's position
  controllers shape a velocity setpoint;
* an opaque **stabilizer**: a PI velocity loop on the scaled reference
  ``r = stabilizer_gain * u`` that computes force with the *nominal* mass ``m0 = mass_kg``:
  ``F_des = m0 (kp (r - v) + ki I)``, ``I' = r - v``;
* the **attitude / thrust loop** as a second-order lag ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``
  from ``F_des`` to the achieved force ``F``;
* **rigid-body physics** with the *actual* mass ``m = m0 + payload``:
  ``m v' = F - c (v - w) - (m - m0) g`` (linear drag ``c`` against the air velocity ``w``;
  the payload's weight acts on z only);
* measured velocity and position with white **sensor noise**.

The defaults (:data:`DEFAULT_PARAMS`) were solved for so that the vehicle's *true* response,
fitted over the campaign band 0.4-15 rad/s (complex response, with a dead time), is the paper's
``Gx = Gy = 1.16/(1+0.75 s)`` and ``Gz = 0.98/(1+0.30 s)``, with about 0.085 s of equivalent
dead time (0.04 s delay, the attitude loop, the 50 Hz sampling). The unmodelled dynamics are
the attitude loop and the PI's slow pole-zero pair: the integral gain is above the one that
would cancel the drag pole (``ki = kp c / m0``: 1.6 x on x/y, 2.5 x on z), so a step overshoots
by a few per cent and then settles slowly to the maker's scaling ``stabilizer_gain`` (7 % below
the band's K), as the paper's steps did (its MAPD: 9 % mean, 16 % max). The paper's own steps
(``K`` read at 0.4 rad/s) read ``K`` low here, as on any first-order vehicle
(``1/sqrt(1 + (0.4 tau)^2)``). A payload makes the vehicle slower and, on z, makes it sink
until the integrator has learned the extra weight; the stabilizer is never told. Wind pushes
the vehicle downwind until the integrator catches up, and gusts keep pushing it.

The model is linear between payload changes, so each step is the exact zero-order-hold
discretisation (matrix exponential), computed once per mass and applied to all ``n``
vehicles at once with numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy.linalg import expm

from ..kinematics import shape_step
from .base import State, Vehicle, as_batch

GRAVITY = 9.81
_NX = 5  # per-axis states: p, v, F, F', velocity-error integral I
_NU = 3  # per-axis inputs: reference r, wind w, payload weight (m - m0) g


def _axes(x: float, y: float, z: float) -> tuple[float, float, float]:
    return (float(x), float(y), float(z))


@dataclass(frozen=True)
class BuiltinParams:
    """Parameters of the built-in vehicle; tuples are per axis (x, y, z), SI units."""

    #: Nominal (take-off) mass the stabilizer computes with (kg).
    mass_kg: float = 6.0
    #: Stabilizer velocity-loop proportional gain kp (1/s).
    kp: tuple[float, float, float] = _axes(1.3341, 1.3341, 3.1161)
    #: Stabilizer velocity-loop integral gain ki (1/s^2).
    ki: tuple[float, float, float] = _axes(0.4269, 0.4269, 1.5580)
    #: Scale from command to velocity reference (the maker's calibration).
    stabilizer_gain: tuple[float, float, float] = _axes(1.0789, 1.0789, 0.9121)
    #: Linear drag coefficient c (N s/m).
    drag_ns_per_m: tuple[float, float, float] = _axes(1.2, 1.2, 1.2)
    #: Natural frequency (rad/s) and damping of the attitude / thrust loop.
    wn_rad_s: tuple[float, float, float] = _axes(35.0, 35.0, 40.0)
    zeta: tuple[float, float, float] = _axes(0.6, 0.6, 0.6)
    #: Command saturation (m/s).
    max_cmd_mps: tuple[float, float, float] = _axes(12.0, 12.0, 6.0)
    #: Optional rate limit on the velocity reference (m/s^2); None for none.
    rate_limit_mps2: tuple[float, float, float] | None = None
    #: Optional jerk limit of the command shaping (m/s^3); needs ``rate_limit_mps2``.
    jerk_limit_mps3: tuple[float, float, float] | None = None
    delay_s: float = 0.04
    vel_noise_mps: float = 0.02
    pos_noise_m: float = 0.005
    dt: float = 0.02

    def linear_model(self, axis: int, payload_kg: float = 0.0) -> ct.StateSpace:
        """Noise-free, delay-free linear model from command (m/s) to velocity (m/s) on ``axis``."""
        a, b = continuous_matrices(self, self.mass_kg + payload_kg, axis)
        c = np.zeros((1, _NX))
        c[0, 1] = 1.0
        return ct.ss(a, b[:, [0]] * self.stabilizer_gain[axis], c, 0.0)


def continuous_matrices(p: BuiltinParams, mass: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``(A, B)`` of one axis; states p, v, F, F', I; inputs r, w, weight."""
    m0, m = p.mass_kg, mass
    kp, c = p.kp[axis], p.drag_ns_per_m[axis]
    wn, z, ki = p.wn_rad_s[axis], p.zeta[axis], p.ki[axis]
    a = np.zeros((_NX, _NX))
    b = np.zeros((_NX, _NU))
    # p' = v
    a[0, 1] = 1.0
    # m v' = F - c v + c w - (m - m0) g    (third input carries (m - m0) g, zero off z)
    a[1, 1], a[1, 2] = -c / m, 1.0 / m
    b[1, 1], b[1, 2] = c / m, -1.0 / m
    # F'' = wn^2 (F_des - F) - 2 zeta wn F',  F_des = m0 (kp (r - v) + ki I)
    a[2, 3] = 1.0
    a[3, 1] = -(wn**2) * m0 * kp
    a[3, 2] = -(wn**2)
    a[3, 3] = -2 * z * wn
    a[3, 4] = wn**2 * m0 * ki
    b[3, 0] = wn**2 * m0 * kp
    # I' = r - v
    a[4, 1] = -1.0
    b[4, 0] = 1.0
    return a, b


#: The default vehicle: its true response is the paper's Gx = Gy = 1.16/(1+0.75 s),
#: Gz = 0.98/(1+0.30 s) (plus the unmodelled attitude loop and delay).
DEFAULT_PARAMS = BuiltinParams()


@dataclass
class BuiltinVehicle(Vehicle):
    """A batch of ``n`` built-in vehicles (see module docstring).

    ``delay_s`` (s, shape ``(n,)``), ``accel_limit_mps2`` and ``jerk_limit_mps3`` (m/s^2,
    m/s^3, shape ``(n, 3)``; ``inf`` jerk: none) give each vehicle of the batch its own dead
    time and command shaping, in place of ``params``' (robustness campaigns).
    """

    n: int = 1
    params: BuiltinParams = field(default_factory=BuiltinParams)
    seed: int | None = None
    delay_s: np.ndarray | None = None
    accel_limit_mps2: np.ndarray | None = None
    jerk_limit_mps3: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = self.params
        self.dt = p.dt
        self._rng = np.random.default_rng(self.seed)
        delay = np.full(self.n, p.delay_s) if self.delay_s is None else self.delay_s
        delay = np.broadcast_to(np.asarray(delay, float), (self.n,))
        if not np.all(np.isfinite(delay) & (delay >= 0)):
            raise ValueError("builtin vehicle: delay_s must be finite and >= 0 s")
        self._delays = np.round(delay / p.dt).astype(int)
        self._delay = int(self._delays.max())
        self._payload = np.zeros(self.n)
        self._wind = np.zeros((self.n, 3))
        self._cmd = np.zeros((self.n, 3))
        self._max = np.asarray(p.max_cmd_mps, dtype=float)
        rate = p.rate_limit_mps2 if self.accel_limit_mps2 is None else self.accel_limit_mps2
        jerk = p.jerk_limit_mps3 if self.jerk_limit_mps3 is None else self.jerk_limit_mps3
        self._rate = None if rate is None else np.broadcast_to(np.asarray(rate, float), (self.n, 3))
        self._jerk = None if jerk is None else np.broadcast_to(np.asarray(jerk, float), (self.n, 3))
        if self._jerk is not None and self._rate is None:
            raise ValueError("builtin vehicle: a jerk limit needs an acceleration limit")
        if self._rate is not None and not np.all(self._rate > 0):
            raise ValueError("builtin vehicle: acceleration limits must be > 0 m/s^2")
        self._mats_for(self._payload)
        self.reset()

    # -- discretisation -------------------------------------------------------------
    def _mats_for(self, payload: np.ndarray, which: np.ndarray | None = None) -> None:
        """Exact ZOH matrices per vehicle and axis for the given payloads.

        ``which`` (bool mask) limits the update to the vehicles whose payload changed.
        """
        if which is None:
            self._ad = np.empty((self.n, 3, _NX, _NX))
            self._bd = np.empty((self.n, 3, _NX, _NU))
            which = np.ones(self.n, dtype=bool)
        masses = self.params.mass_kg + payload[which]
        unique, inverse = np.unique(masses, return_inverse=True)
        aug = np.zeros((len(unique), 3, _NX + _NU, _NX + _NU))
        for k, m in enumerate(unique):
            for ax in range(3):
                a, b = continuous_matrices(self.params, float(m), ax)
                aug[k, ax, :_NX, :_NX] = a
                aug[k, ax, :_NX, _NX:] = b
        phi = expm(aug * self.dt)
        self._ad[which] = phi[inverse, :, :_NX, :_NX]
        self._bd[which] = phi[inverse, :, :_NX, _NX:]

    # -- interface ------------------------------------------------------------------
    def reset(self, position: np.ndarray | None = None) -> State:
        self.t = 0.0
        self._x = np.zeros((self.n, 3, _NX))
        if position is not None:
            self._x[:, :, 0] = as_batch(position, self.n)
        self._queue = np.zeros((self._delay + 1, self.n, 3))
        self._ref = np.zeros((self.n, 3))
        self._ref_accel = np.zeros((self.n, 3))
        self._cmd = np.zeros((self.n, 3))
        self._state = self._measure()
        return self._state

    def command(self, velocity: np.ndarray) -> None:
        cmd = as_batch(velocity, self.n)
        # A NaN command is never passed on: the vehicle holds (zero velocity) instead.
        self._cmd = np.where(np.isfinite(cmd), cmd, 0.0)

    def set_wind(self, wind: np.ndarray) -> None:
        self._wind = as_batch(wind, self.n)

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        payload = as_batch(mass_kg, self.n, width=1)
        if np.any(payload < 0) or not np.all(np.isfinite(payload)):
            raise ValueError("payload mass must be finite and >= 0 kg")
        changed = payload != self._payload
        if changed.any():
            self._payload = payload
            self._mats_for(payload, changed)

    @property
    def accel_limits_mps2(self) -> tuple[float, float, float] | np.ndarray | None:
        """The command shaping's acceleration limits (m/s^2) per axis, as an autopilot
        reports its configured ones (per vehicle, ``(n, 3)``, when each has its own); None
        without shaping."""
        if self.accel_limit_mps2 is not None:
            return self._rate.copy()
        lim = self.params.rate_limit_mps2
        return None if lim is None else tuple(float(v) for v in lim)  # type: ignore[return-value]

    @property
    def payload(self) -> np.ndarray:
        """Carried payload (kg) per vehicle."""
        return self._payload.copy()

    def step(self) -> State:
        # Transport delay: the command applied now was sent `delay` steps ago.
        self._queue = np.roll(self._queue, -1, axis=0)
        self._queue[-1] = self._cmd
        # Each vehicle reads the command sent its own number of steps ago.
        sent = self._queue[self._delay - self._delays, np.arange(self.n)]
        u = np.clip(sent, -self._max, self._max)
        target = u * np.asarray(self.params.stabilizer_gain)
        self._ref = self._shape(target)
        inputs = np.zeros((self.n, 3, _NU))
        inputs[:, :, 0] = self._ref
        inputs[:, :, 1] = self._wind
        inputs[:, 2, 2] = self._payload * GRAVITY
        self._x = np.einsum("naij,naj->nai", self._ad, self._x) + np.einsum(
            "naij,naj->nai", self._bd, inputs
        )
        self.t += self.dt
        self._state = self._measure()
        return self._state

    def read(self) -> State:
        return self._state

    def _shape(self, target: np.ndarray) -> np.ndarray:
        """The velocity reference after the command shaping (module docstring)."""
        if self._rate is None:
            return target
        self._ref, self._ref_accel = shape_step(
            self._ref, self._ref_accel, target, self.dt, self._rate, self._jerk
        )
        return self._ref

    @property
    def true_position(self) -> np.ndarray:
        """Noise-free position (m), for scoring in simulation only."""
        return self._x[:, :, 0].copy()

    @property
    def true_velocity(self) -> np.ndarray:
        """Noise-free velocity (m/s), for scoring in simulation only."""
        return self._x[:, :, 1].copy()

    @property
    def acceleration(self) -> np.ndarray:
        """Current true acceleration (m/s^2) per vehicle and axis (payload grip checks)."""
        p = self.params
        m = (p.mass_kg + self._payload)[:, None]
        c = np.asarray(p.drag_ns_per_m)[None, :]
        x = self._x
        weight = np.zeros((self.n, 3))
        weight[:, 2] = self._payload * GRAVITY
        return (x[:, :, 2] - c * (x[:, :, 1] - self._wind) - weight) / m

    def _measure(self) -> State:
        p = self.params
        pos = self._x[:, :, 0] + p.pos_noise_m * self._rng.standard_normal((self.n, 3))
        vel = self._x[:, :, 1] + p.vel_noise_mps * self._rng.standard_normal((self.n, 3))
        return State(self.t, pos, vel)
