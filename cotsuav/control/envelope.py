"""The autopilot's speed limits as a bound on a position controller's velocity command.

An autopilot's configured speeds (ArduCopter ``WPNAV_SPEED``, ``_UP``, ``_DN``; PX4
``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP``, ``_DN``) are not all enforced on a velocity
command: ArduCopter flies a GUIDED climb past ``WPNAV_SPEED_UP``, and raises its vertical
acceleration and jerk limits where it does (by twice the overspeed ratio), so the vehicle
then responds faster than the identified model. A controller that knows them keeps inside:
the horizontal command's magnitude at most the horizontal speed, the vertical one within
the climb and descent speeds, and never beyond its own ``u_max``.
"""

from __future__ import annotations

import numpy as np


class SpeedEnvelope:
    """Mixin for a controller with ``n`` and ``u_max`` ((n, 3), m/s): :meth:`limit_speeds`
    sets an autopilot's speed limits, :meth:`bounded` applies them (and ``u_max``)."""

    n: int
    u_max: np.ndarray
    _speeds: tuple[float, float, float] | None = None

    def limit_speeds(self, speeds_mps: tuple[float, float, float] | None) -> None:
        """Keep commands within ``(horizontal, climb, descent)`` (m/s, each positive; NaN or
        None where unknown). Kept across a change of gains."""
        if speeds_mps is None:
            self._speeds = None
            return
        values = tuple(float(v) for v in speeds_mps)
        if len(values) != 3:
            raise ValueError(f"speeds: expected (horizontal, climb, descent), got {speeds_mps}")
        self._speeds = tuple(v if np.isfinite(v) and v > 0 else np.inf for v in values)  # type: ignore[assignment]

    def speed_caps(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis lower and upper command bounds ((n, 3) each, m/s): ``u_max`` within the
        autopilot's climb and descent speeds on z, and per axis within its horizontal speed."""
        lo, hi = -self.u_max.copy(), self.u_max.copy()
        if self._speeds is not None:
            horizontal, climb, descent = self._speeds
            hi[:, :2] = np.minimum(hi[:, :2], horizontal)
            lo[:, :2] = np.maximum(lo[:, :2], -horizontal)
            hi[:, 2] = np.minimum(hi[:, 2], climb)
            lo[:, 2] = np.maximum(lo[:, 2], -descent)
        return lo, hi

    def bounded(self, u: np.ndarray) -> np.ndarray:
        """``u`` (n, 3) within :meth:`speed_caps`, its horizontal part scaled down (direction
        kept) to the horizontal speed."""
        lo, hi = self.speed_caps()
        out = np.clip(u, lo, hi)
        if self._speeds is not None and np.isfinite(self._speeds[0]):
            norm = np.hypot(out[:, 0], out[:, 1])
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(norm > self._speeds[0], self._speeds[0] / norm, 1.0)
            out[:, :2] *= scale[:, None]
        return out
