"""Vehicle backends behind one small interface (:class:`~cotsuav.vehicles.base.Vehicle`).

``make_vehicle(name, n=...)`` builds a backend by name:

* ``builtin`` -- the reduced-order COTS multirotor (fast, vectorised over ``n``);
* ``model`` -- per-axis transfer functions simulated exactly (option ``models``: a dict of
  ``control.TransferFunction``), vectorised too;
* ``rotorpy`` -- a heavy-lift quadrotor on RotorPy's 6-DOF physics behind an opaque stabilizer
  (option ``params``: a :class:`~cotsuav.vehicles.rotorpy_params.RotorPyParams`); one vehicle
  per instance, so ``n`` must be 1. Needs the ``rotorpy`` extra; imported only when asked for;
* ``rotorpy-batch`` -- the same vehicle, ``n`` of them stepped together with numpy
  (:mod:`cotsuav.vehicles.rotorpy_batch`; option ``params``);
* ``mavlink:URL[?option=value&...]`` -- one ArduPilot or PX4 multirotor over MAVLink 2
  (:mod:`cotsuav.vehicles.mavlink`); a real-time backend that keeps one flight (one take-off)
  for a whole campaign;
* ``sitl[?option=value&...]`` and ``px4-sih[?...]`` -- ArduCopter SITL or PX4 SIH started by
  cotsuav itself (:mod:`cotsuav.vehicles.sitl`) and flown over MAVLink; one vehicle, one
  session, like ``mavlink:``.
"""

from __future__ import annotations

import os

from ..errors import ConfigError
from .base import State, Vehicle
from .builtin import DEFAULT_PARAMS, BuiltinParams, BuiltinVehicle
from .model import ModelVehicle
from .sitl_names import is_sitl_name, parse_sitl_name

#: Backends that can step many vehicles in one batch.
BATCHED = {"builtin", "model", "rotorpy-batch"}
#: Every backend name ``make_vehicle`` knows.
VEHICLES = ("builtin", "model", "rotorpy", "rotorpy-batch", "sitl", "px4-sih")


def check_vehicle_name(name: str) -> None:
    """Raise :class:`ConfigError` for a backend name no factory knows (a ``mavlink:URL``
    name has its options checked too, without connecting)."""
    if name.startswith("mavlink:"):
        from .mavlink.options import parse_vehicle_name

        parse_vehicle_name(name)
        return
    if is_sitl_name(name):
        parse_sitl_name(name)
        return
    if name not in VEHICLES:
        raise ConfigError(
            f"unknown vehicle {name!r} (available: {', '.join(VEHICLES)}, mavlink:URL)"
        )


def keeps_session(name: str) -> bool:
    """Whether backend ``name`` flies a whole campaign in one session (a real aircraft: one
    take-off, every run started from ``reset()``), instead of one vehicle per run."""
    return name.startswith("mavlink:") or is_sitl_name(name)


def log_options(name: str, folder: str | os.PathLike[str]) -> dict[str, str]:
    """Vehicle options that keep the onboard logs of a simulator cotsuav launches in
    ``folder`` (nothing for other vehicles)."""
    return {"keep_logs": str(folder)} if is_sitl_name(name) else {}


def make_vehicle(name: str, n: int = 1, seed: int | None = None, **options: object) -> Vehicle:
    """Build ``n`` vehicles of backend ``name`` (see module docstring)."""
    if name == "builtin":
        params = options.pop("params", DEFAULT_PARAMS)
        if options:
            raise ConfigError(f"builtin vehicle: unknown option(s) {', '.join(options)}")
        return BuiltinVehicle(n=n, params=params, seed=seed)  # type: ignore[arg-type]
    if name == "model":
        models = options.pop("models", None)
        # Transfer functions only: a model file is the identification stage's to read
        # (cotsuav.identification.load_model), and the vehicles sit below it.
        if not isinstance(models, dict):
            raise ConfigError(
                "model vehicle: needs models, a mapping axis -> transfer function "
                "(a model file: cotsuav.identification.load_model(path))"
            )
        return ModelVehicle(models, n=n, seed=seed, **options)  # type: ignore[arg-type]
    if name == "rotorpy":
        from .rotorpy_params import DEFAULT_ROTORPY_PARAMS
        from .rotorpy_vehicle import RotorPyVehicle

        params = options.pop("params", DEFAULT_ROTORPY_PARAMS)
        if options:
            raise ConfigError(f"rotorpy vehicle: unknown option(s) {', '.join(options)}")
        return RotorPyVehicle(params=params, seed=seed, n=n)  # type: ignore[arg-type]
    if name == "rotorpy-batch":
        from .rotorpy_batch import RotorPyBatchVehicle
        from .rotorpy_params import DEFAULT_ROTORPY_PARAMS

        params = options.pop("params", DEFAULT_ROTORPY_PARAMS)
        if options:
            raise ConfigError(f"rotorpy-batch vehicle: unknown option(s) {', '.join(options)}")
        return RotorPyBatchVehicle(params=params, seed=seed, n=n)  # type: ignore[arg-type]
    if name.startswith("mavlink:"):
        if n != 1:
            raise ConfigError(f"mavlink vehicle: flies one vehicle, not a batch of {n}")
        from .mavlink import MavlinkVehicle, parse_vehicle_name

        url, url_options = parse_vehicle_name(name)
        return MavlinkVehicle(url, seed=seed, **{**url_options, **options})
    if is_sitl_name(name):
        if n != 1:
            raise ConfigError(f"{name.partition('?')[0]} vehicle: flies one vehicle, not {n}")
        from .sitl import make_sitl_vehicle

        return make_sitl_vehicle(name, seed=seed, **options)
    check_vehicle_name(name)
    raise ConfigError(f"vehicle {name!r} cannot be built here")


__all__ = [
    "BATCHED",
    "DEFAULT_PARAMS",
    "BuiltinParams",
    "BuiltinVehicle",
    "ModelVehicle",
    "State",
    "VEHICLES",
    "Vehicle",
    "is_sitl_name",
    "keeps_session",
    "log_options",
    "make_vehicle",
]
