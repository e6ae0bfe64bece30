"""A dead time in front of any vehicle: the command it receives is the one sent ``d`` seconds ago.

For robustness campaigns on vehicles without a dead time of their own to set (RotorPy, an
autopilot simulator): the link and the stabilizer of another airframe can be that much slower.
Each vehicle of a batch has its own delay, rounded to whole steps of the vehicle's ``dt``;
until ``d`` has passed, it receives zero velocity (a hold).
"""

from __future__ import annotations

import numpy as np

from .base import State, Vehicle, as_batch


class DelayedVehicle(Vehicle):
    """``inner`` with a dead time of ``delay_s`` (s, scalar or shape ``(n,)``) on its command.

    Everything but :meth:`command` and :meth:`step` is the inner vehicle's (its attributes
    are read through), so the wrapper flies wherever the inner vehicle does.
    """

    def __init__(self, inner: Vehicle, delay_s: float | np.ndarray) -> None:
        delay = np.broadcast_to(np.asarray(delay_s, float), (inner.n,))
        if not np.all(np.isfinite(delay) & (delay >= 0)):
            raise ValueError("delayed vehicle: delay_s must be finite and >= 0 s")
        self.inner, self.n, self.dt = inner, inner.n, inner.dt
        self.delay_s = delay.copy()
        self._steps = np.round(delay / inner.dt).astype(int)
        self._queue = np.zeros((int(self._steps.max()) + 1, inner.n, 3))

    def __getattr__(self, name: str) -> object:
        if name == "inner":  # not set yet: no recursion while unpickling
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, position: np.ndarray | None = None) -> State:
        self._queue[:] = 0.0
        return self.inner.reset(position)

    def command(self, velocity: np.ndarray) -> None:
        self._queue[-1] = as_batch(velocity, self.n)
        # Each vehicle gets the command sent its own number of steps ago.
        self.inner.command(self._queue[len(self._queue) - 1 - self._steps, np.arange(self.n)])

    def step(self) -> State:
        state = self.inner.step()
        self._queue = np.roll(self._queue, -1, axis=0)
        return state

    def read(self) -> State:
        return self.inner.read()

    def set_wind(self, wind: np.ndarray) -> None:
        self.inner.set_wind(wind)

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        self.inner.set_payload(mass_kg)

    def hold(self) -> None:
        self.inner.hold()

    def close(self) -> None:
        self.inner.close()

    def __enter__(self) -> DelayedVehicle:
        self.inner.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.inner.__exit__(*exc)
