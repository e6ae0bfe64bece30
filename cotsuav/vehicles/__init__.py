"""Vehicle backends behind one small interface (:class:`~cotsuav.vehicles.base.Vehicle`).

``make_vehicle(name, n=...)`` builds a backend by name:

* ``builtin`` -- the reduced-order COTS multirotor (fast, vectorised over ``n``).
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import State, Vehicle
from .builtin import DEFAULT_PARAMS, BuiltinParams, BuiltinVehicle

#: Backends that can step many vehicles in one batch.
BATCHED = {"builtin"}


def make_vehicle(name: str, n: int = 1, seed: int | None = None, **options: object) -> Vehicle:
    """Build ``n`` vehicles of backend ``name`` (see module docstring)."""
    if name == "builtin":
        params = options.pop("params", DEFAULT_PARAMS)
        if options:
            raise ConfigError(f"builtin vehicle: unknown option(s) {', '.join(options)}")
        return BuiltinVehicle(n=n, params=params, seed=seed)  # type: ignore[arg-type]
    raise ConfigError(f"unknown vehicle {name!r} (available: builtin)")


__all__ = [
    "BATCHED",
    "DEFAULT_PARAMS",
    "BuiltinParams",
    "BuiltinVehicle",
    "State",
    "Vehicle",
    "make_vehicle",
]
