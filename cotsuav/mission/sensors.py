"""Simulated mission sensors: the downward camera (vision feedback) and the magnetic gripper.

Camera defaults: 10 Hz (below the 50 Hz control rate), 2 cm noise per horizontal axis on the
relative position, 0.1 s latency, 10 % of frames lost. A frame measures the target relative
to the vehicle; adding the vehicle's own measured position at the capture time gives the
target's position in the world frame, which is what the controller is given.

Gripper default: the magnet holds while the load's acceleration (the vehicle's, gravity
excluded) stays below 2.5 m/s^2 (with the vehicle's weight the magnet then pulls about
1.25 g). Beyond it the brick drops.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraSpec:
    rate_hz: float = 10.0
    noise_m: float = 0.02
    latency_s: float = 0.1
    dropout: float = 0.1


class Camera:
    """Vision feedback of one target: noisy, late, and sometimes missing."""

    def __init__(self, spec: CameraSpec | None = None, seed: int | None = None) -> None:
        self.spec = spec or CameraSpec()
        self._rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self._next = 0.0
        self._queue: deque[tuple[float, np.ndarray]] = deque()
        self.estimate: np.ndarray | None = None
        self.frames = 0
        self.lost = 0

    def update(
        self,
        t: float,
        true_vehicle: np.ndarray,
        measured_vehicle: np.ndarray,
        true_target: np.ndarray,
    ) -> np.ndarray | None:
        """Advance to time ``t``; return the latest available target estimate (x, y) or None."""
        if t + 1e-9 >= self._next:
            self._next = t + 1.0 / self.spec.rate_hz
            if self._rng.random() < self.spec.dropout:
                self.lost += 1
            else:
                rel = true_target[:2] - true_vehicle[:2]
                rel = rel + self.spec.noise_m * self._rng.standard_normal(2)
                self._queue.append((t + self.spec.latency_s, measured_vehicle[:2] + rel))
                self.frames += 1
        while self._queue and self._queue[0][0] <= t + 1e-9:
            self.estimate = self._queue.popleft()[1]
        return self.estimate


@dataclass(frozen=True)
class Gripper:
    """Magnetic gripper: holds while the load's acceleration stays below ``limit_mps2``."""

    limit_mps2: float = 2.5

    def holds(self, acceleration: np.ndarray) -> bool:
        return bool(np.linalg.norm(acceleration) <= self.limit_mps2)
