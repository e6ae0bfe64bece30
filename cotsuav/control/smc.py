"""Sliding-mode position control on a first-order velocity model (paper, Section 5).

Per axis the model ``G(s) = K / (1 + tau s)`` in state space is ``y' = A y + B u`` with
``A = -1/tau`` and ``B = K/tau`` (``y`` velocity, ``u`` velocity command). With the position
error ``e = p - p_d`` and a resting target (``p_d' = 0``):

* sliding surface ``s = lambda e + e'`` (so ``e' = y``);
* reaching law ``s' = -k_s sign(s) - q s`` (the paper calls both ``k_s`` and the model gain
  ``K``; they are kept apart here);
* control ``u = (-k_s sign(s) - q s - A y - lambda y) / B``.

Beyond the paper, as a flying tool needs: ``sign`` replaced by ``sat(s / phi)`` in a boundary
layer of width ``phi`` (against chattering), the command saturated at ``u_max`` per axis, and
an optional bound ``a_max`` on the command's rate of change (gentle when laden), and the
autopilot's own speed limits where it reports them (:mod:`~cotsuav.control.envelope`). A NaN in the
measured state gives a zero (hold) command on that vehicle, never a NaN command.

**Braking surface** (optional, ``a_brake`` finite): far from the target the straight surface
``e' = -lambda e`` asks for a deceleration ``lambda |e'|`` that a vehicle with an acceleration
limit does not have: it overshoots the surface and the reaching law then fights its own lag.
The surface is bent there into the constant-deceleration curve of
:func:`~cotsuav.kinematics.braking_curve`: ``s = sigma(e) + e'`` with ``sigma(e) = lambda e``
for ``|e| <= a_brake / lambda^2`` (the paper's surface, unchanged near the target) and
``sign(e) sqrt(2 a_brake |e| - (a_brake / lambda)^2)`` beyond, which brakes at ``a_brake``.
The control keeps the paper's form with ``lambda`` replaced by the local slope ``sigma'(e)``:
``u = (-k_s sat(s/phi) - q s - A y - sigma'(e) y) / B``. ``a_brake = inf`` is the paper's law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import braking_curve, braking_slope
from .envelope import SpeedEnvelope


def _as(value: object, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n, 3)).copy()


@dataclass
class SMCGains:
    """Sliding-mode gains per axis (arrays broadcastable to ``(n, 3)``), SI units.

    Attributes
    ----------
    lam : sliding-surface slope lambda (1/s)
    k_s : constant-rate reaching gain (m/s^2)
    q : proportional reaching gain (1/s)
    phi : boundary-layer width (m/s); 0 for the pure ``sign``
    u_max : command saturation (m/s)
    a_max : bound on the command's rate of change (m/s^2); inf for none
    a_brake : deceleration of the braking surface (m/s^2); inf for the paper's straight one
    """

    lam: np.ndarray
    k_s: np.ndarray
    q: np.ndarray
    phi: np.ndarray
    u_max: np.ndarray
    a_max: np.ndarray
    a_brake: np.ndarray | float = np.inf


class SlidingModeController(SpeedEnvelope):
    """Sliding-mode position controller for a batch of ``n`` vehicles, three axes each.

    Parameters
    ----------
    gain, tau : array_like, broadcastable to (n, 3)
        Model gain ``K`` (m/s per m/s) and time constant ``tau`` (s) per axis.
    gains : SMCGains
        Controller gains per axis.
    n : int
        Batch size.
    dt : float
        Control period (s), for the rate bound.
    """

    kind = "smc"

    def __init__(
        self, gain: object, tau: object, gains: SMCGains, n: int = 1, dt: float = 0.02
    ) -> None:
        self.n, self.dt = n, dt
        tau = _as(tau, n)
        self.a = -1.0 / tau
        self.b = _as(gain, n) / tau
        self._brake_cap = np.full((n, 3), np.inf)
        self.set_gains(gains)
        self.reset()

    def set_gains(self, gains: SMCGains) -> None:
        """Switch gains (e.g. laden/unladen profile) without resetting the controller."""
        n = self.n
        self.lam, self.k_s, self.q = _as(gains.lam, n), _as(gains.k_s, n), _as(gains.q, n)
        self.phi, self.u_max, self.a_max = (
            _as(gains.phi, n),
            _as(gains.u_max, n),
            _as(gains.a_max, n),
        )
        # Never brake harder than the vehicle allows (limit_braking), whatever the profile.
        self.a_brake = np.minimum(_as(gains.a_brake, n), self._brake_cap)

    def limit_braking(self, accel_limits_mps2: object, fraction: float = 0.8) -> None:
        """Brake no harder than ``fraction`` of the vehicle's acceleration limits (m/s^2 per
        axis, NaN where unknown): an autopilot re-tuned slower than the one the design
        assumed still gets a surface it can follow. Kept across :meth:`set_gains`."""
        limits = _as(accel_limits_mps2, self.n)
        known = np.isfinite(limits) & (limits > 0)
        self._brake_cap = np.where(known, fraction * limits, np.inf)
        self.a_brake = np.minimum(self.a_brake, self._brake_cap)

    def reset(self) -> None:
        self.u = np.zeros((self.n, 3))
        self.s = np.zeros((self.n, 3))

    def switching(self, s: np.ndarray) -> np.ndarray:
        """``sat(s / phi)``, or ``sign(s)`` where ``phi`` is 0."""
        with np.errstate(divide="ignore", invalid="ignore"):
            layer = np.where(self.phi > 0, np.clip(s / self.phi, -1.0, 1.0), np.sign(s))
        return layer

    def command(self, position: np.ndarray, velocity: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Velocity command (m/s, ENU), shape ``(n, 3)``, from the measured state."""
        bad = corrupt_rows(position, velocity, target)
        with np.errstate(invalid="ignore", over="ignore"):
            e = position - target
            y = velocity
            s = braking_curve(e, self.lam, self.a_brake) + y
            slope = braking_slope(e, self.lam, self.a_brake)
            raw = (-self.k_s * self.switching(s) - self.q * s - self.a * y - slope * y) / self.b
        raw[bad] = 0.0
        s[bad] = 0.0
        raw = self.bounded(raw)
        step = self.a_max * self.dt
        u = self.bounded(np.clip(raw, self.u - step, self.u + step))
        u[bad | ~np.all(np.isfinite(u), axis=1)] = 0.0  # corrupt state or gains: hold at once
        self.s, self.u = s, u
        return u.copy()


def corrupt_rows(*arrays: np.ndarray) -> np.ndarray:
    """Vehicles (rows) with any non-finite value in any of ``arrays``."""
    bad = np.zeros(arrays[0].shape[0], dtype=bool)
    for a in arrays:
        bad |= ~np.all(np.isfinite(a), axis=1)
    return bad
