"""A vehicle that *is* a model: per-axis transfer functions, simulated exactly.

Useful to fly a controller on an identified model, and as an exact test vehicle for the
identification (a known ``K / (1 + tau s)`` with noise). Commands saturate at
``max_cmd_mps``; an optional rate limit (m/s^2) acts on the command, as a COTS SDK's
command shaping does, and an optional dead time ``delay_s`` (a whole number of steps) delays it.
"""

from __future__ import annotations

from collections.abc import Mapping

import control as ct
import numpy as np

from .base import State, Vehicle, as_batch


class ModelVehicle(Vehicle):
    """``n`` vehicles whose command-to-velocity dynamics are given transfer functions.

    Parameters
    ----------
    models : mapping of axis -> control.TransferFunction
        Continuous-time model per axis ``x``, ``y``, ``z`` (velocity over command, m/s / m/s).
    n : int
        Number of vehicles in the batch.
    dt : float
        Step (s).
    vel_noise_mps, pos_noise_m : float
        Standard deviation of the white measurement noise.
    max_cmd_mps : float or 3-tuple
        Command saturation (m/s).
    rate_limit_mps2 : float or 3-tuple, optional
        Maximum rate of change of the applied command (m/s^2).
    delay_s : float
        Dead time on the command (s), rounded to whole steps.
    seed : int, optional
        Noise seed.
    """

    def __init__(
        self,
        models: Mapping[str, ct.TransferFunction],
        n: int = 1,
        dt: float = 0.02,
        vel_noise_mps: float = 0.0,
        pos_noise_m: float = 0.0,
        max_cmd_mps: float | tuple[float, float, float] = 50.0,
        rate_limit_mps2: float | tuple[float, float, float] | None = None,
        delay_s: float = 0.0,
        seed: int | None = None,
    ) -> None:
        self.n, self.dt = n, dt
        self._lag = int(round(delay_s / dt))
        self.vel_noise_mps, self.pos_noise_m = vel_noise_mps, pos_noise_m
        self._max = np.broadcast_to(np.asarray(max_cmd_mps, float), (3,))
        self._rate = (
            None
            if rate_limit_mps2 is None
            else np.broadcast_to(np.asarray(rate_limit_mps2, float), (3,))
        )
        self._rng = np.random.default_rng(seed)
        self._sys = []
        for axis in "xyz":
            d = ct.c2d(ct.ss(models[axis]), dt, method="zoh")
            self._sys.append(
                (
                    np.asarray(d.A),
                    np.asarray(d.B)[:, 0],
                    np.asarray(d.C)[0],
                    float(np.asarray(d.D)[0, 0]),
                )
            )
        self.reset()

    def reset(self, position: np.ndarray | None = None) -> State:
        self.t = 0.0
        self._x = [np.zeros((self.n, a.shape[0])) for a, *_ in self._sys]
        self._pos = np.zeros((self.n, 3)) if position is None else as_batch(position, self.n)
        self._vel = np.zeros((self.n, 3))
        self._cmd = np.zeros((self.n, 3))
        self._applied = np.zeros((self.n, 3))
        self._queue = [np.zeros((self.n, 3)) for _ in range(self._lag)]
        self._state = self._measure()
        return self._state

    def command(self, velocity: np.ndarray) -> None:
        cmd = as_batch(velocity, self.n)
        self._cmd = np.where(np.isfinite(cmd), cmd, 0.0)

    def step(self) -> State:
        cmd = self._cmd
        if self._lag:  # the command in force is the one sent ``lag`` steps ago
            self._queue.append(cmd)
            cmd = self._queue.pop(0)
        target = np.clip(cmd, -self._max, self._max)
        if self._rate is None:
            self._applied = target
        else:
            lim = self._rate * self.dt
            self._applied = self._applied + np.clip(target - self._applied, -lim, lim)
        new_vel = np.empty_like(self._vel)
        for i, (a, b, c, d) in enumerate(self._sys):
            u = self._applied[:, i]
            self._x[i] = self._x[i] @ a.T + np.outer(u, b)
            new_vel[:, i] = self._x[i] @ c + d * u
        # Trapezoidal position update from the velocity at both ends of the step.
        self._pos = self._pos + 0.5 * self.dt * (self._vel + new_vel)
        self._vel = new_vel
        self.t += self.dt
        self._state = self._measure()
        return self._state

    def read(self) -> State:
        return self._state

    def _measure(self) -> State:
        pos = self._pos + self.pos_noise_m * self._rng.standard_normal((self.n, 3))
        vel = self._vel + self.vel_noise_mps * self._rng.standard_normal((self.n, 3))
        return State(self.t, pos, vel)
