"""The vehicle interface every backend implements.

A vehicle here is a batch of ``n`` identical-by-design multirotors stepped together
on one clock. Everything is in the ENU world frame (x East, y North, z Up), SI units:
commands and velocities in m/s, positions in m, masses in kg, time in s.

The interface is deliberately small (the user's COTS SDK is no richer):

* :meth:`Vehicle.command` -- set the velocity command, shape ``(n, 3)``;
* :meth:`Vehicle.step` -- advance one fixed time step ``dt`` and return the state;
* :meth:`Vehicle.read` -- the latest measured :class:`State` without stepping;
* :meth:`Vehicle.set_wind` and :meth:`Vehicle.set_payload` -- the environment,
  which the vehicle's own stabilizer does not see;
* :meth:`Vehicle.hold` -- keep still between two runs (a real-time vehicle flies on while
  nobody steps it).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class State:
    """Measured state of a batch of vehicles at time ``t``.

    Attributes
    ----------
    t : float
        Time since reset (s).
    position : ndarray, shape (n, 3)
        Measured position, ENU (m).
    velocity : ndarray, shape (n, 3)
        Measured velocity, ENU (m/s).
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray


class Vehicle(ABC):
    """A batch of ``n`` vehicles with a velocity-command interface."""

    #: Fixed step (s).
    dt: float
    #: Number of vehicles stepped together.
    n: int

    @abstractmethod
    def reset(self, position: np.ndarray | None = None) -> State:
        """Put every vehicle at rest at ``position`` (default: the origin) and return the state."""

    @abstractmethod
    def command(self, velocity: np.ndarray) -> None:
        """Set the velocity command (m/s, ENU), shape ``(n, 3)`` or ``(3,)``; held until changed."""

    @abstractmethod
    def step(self) -> State:
        """Advance one step of ``dt`` seconds and return the new measured state."""

    @abstractmethod
    def read(self) -> State:
        """Return the latest measured state without advancing the clock."""

    def set_wind(self, wind: np.ndarray) -> None:
        """Set the air velocity (m/s, ENU) acting on each vehicle, shape ``(n, 3)`` or ``(3,)``."""
        raise NotImplementedError(f"{type(self).__name__} does not simulate wind")

    def set_payload(self, mass_kg: np.ndarray | float) -> None:
        """Set the carried payload mass (kg) per vehicle; the stabilizer is not told."""
        raise NotImplementedError(f"{type(self).__name__} does not simulate payload")

    def hold(self) -> None:
        """Hold where the vehicle is until the next command or reset: a run has ended and the
        program turns to other work. A simulated vehicle's clock stands still between steps,
        so by default nothing is done."""
        return None

    def close(self) -> None:
        """Release any resources (links, processes). Safe to call twice."""
        return None

    def __enter__(self) -> Vehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def as_batch(value: np.ndarray | float, n: int, width: int = 3) -> np.ndarray:
    """Broadcast a command-like value to shape ``(n, width)`` as float."""
    arr = np.asarray(value, dtype=float)
    if width == 1:
        return np.broadcast_to(arr, (n,)).astype(float)
    return np.broadcast_to(arr, (n, width)).astype(float)
