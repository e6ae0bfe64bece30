"""The heuristic baseline: a PD position controller, ``u = -k_p e - k_d e'``.

The paper's linear controller, tuned by iterated experiments rather than from a model
(:func:`cotsuav.simulation.tuning.tune_pd`). Same saturation and NaN guard as the SMC.
"""

from __future__ import annotations

import numpy as np

from .envelope import SpeedEnvelope
from .smc import corrupt_rows


class PDController(SpeedEnvelope):
    """PD position controller for a batch of ``n`` vehicles, three axes each.

    Parameters
    ----------
    kp : array_like, broadcastable to (n, 3)
        Proportional gain (m/s per m).
    kd : array_like, broadcastable to (n, 3)
        Derivative gain (m/s per m/s); ``e' = y`` for a resting target.
    u_max : array_like
        Command saturation (m/s).
    """

    kind = "pd"

    def __init__(self, kp: object, kd: object, u_max: object, n: int = 1, dt: float = 0.02) -> None:
        self.n, self.dt = n, dt
        self.kp = np.broadcast_to(np.asarray(kp, float), (n, 3)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), (n, 3)).copy()
        self.u_max = np.broadcast_to(np.asarray(u_max, float), (n, 3)).copy()
        self.reset()

    def reset(self) -> None:
        self.u = np.zeros((self.n, 3))

    def command(self, position: np.ndarray, velocity: np.ndarray, target: np.ndarray) -> np.ndarray:
        bad = corrupt_rows(position, velocity, target)
        with np.errstate(invalid="ignore", over="ignore"):
            u = self.bounded(-self.kp * (position - target) - self.kd * velocity)
        u[bad] = 0.0  # lost or corrupt state: hold
        self.u = u
        return u.copy()
