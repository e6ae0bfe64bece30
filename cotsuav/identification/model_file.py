"""The model file: JSON with one continuous-time transfer function per axis.

See README, "Model file", for the schema. :func:`load_model` gives each axis as a
:class:`control.TransferFunction` (velocity out, m/s, over velocity command in, m/s).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import control as ct

from ..errors import ModelError
from ..fileio import read_json, write_json
from .hammerstein import AUTHORITY, AUTHORITY_KEYS, LIMIT_FROM_KEY, SHAPER

REQUIRED_AXIS_KEYS = ("gain", "time_constant_s", "num", "den")
#: The keys of an entry that bound the vehicle's acceleration (m/s^2): the command shaping's
#: limit and the vehicle's own authority up and down.
ACCEL_BOUND_KEYS = ("accel_limit_mps2", "authority_up_mps2", "authority_down_mps2")


def accel_bound(entry: dict) -> float | None:
    """The least acceleration (m/s^2) an axis entry allows either way: the smallest of its
    command shaping's limit and its authority up and down; None where it has none.

    The authority is taken at rest: where it has a drag (``authority_drag_per_s``) that is
    the least it has when braking, which the drag helps either way (``down + c v`` slowing
    from ``v > 0``, ``up + c |v|`` from ``v < 0``).
    """
    values = [float(entry[k]) for k in ACCEL_BOUND_KEYS if entry.get(k) is not None]
    return min(values) if values else None


def bound_fields(entry: dict) -> dict:
    """The entry's acceleration limit fields, filled in from whichever part holds the limit.

    ``accel_limit_mps2`` is the axis's acceleration limit (m/s^2), the number to hold against
    an autopilot's acceleration setting (``WPNAV_ACCEL``, ``MPC_ACC_HOR``), and
    ``accel_limit_from`` (:data:`~.hammerstein.LIMIT_FROM_KEY`) names the part of the model
    it is in: ``"shaper"``, the command shaping's limit, or, where no shaper is found,
    ``"authority"``, the least of the vehicle's own authority at rest (its interval with it).
    Behind ArduCopter's GUIDED shaping the steps can prefer a first order whose own rate is
    bounded to one behind a shaper, for the same bound (``WPNAV_ACCEL=150``, 4 kg in 4 m/s
    of wind: +-1.52 m/s^2, the shaper found 1.50): the limit is then the authority's, and the
    simulation applies it there only. ``accel_bound_mps2`` is the least acceleration either
    way (:func:`accel_bound`) and ``accel_bound_from`` the part that sets it (the authority
    where it is below a shaper's limit).
    """
    from_authority = entry.get(LIMIT_FROM_KEY) == AUTHORITY
    shaper = None if from_authority else entry.get("accel_limit_mps2")
    bound = accel_bound({**entry, "accel_limit_mps2": shaper})
    if bound is None:
        return {LIMIT_FROM_KEY: None, "accel_bound_mps2": None, "accel_bound_from": None}
    by_shaper = shaper is not None and float(shaper) == bound
    out = {
        LIMIT_FROM_KEY: SHAPER if shaper is not None else AUTHORITY,
        "accel_bound_mps2": bound,
        "accel_bound_from": SHAPER if by_shaper else AUTHORITY,
    }
    if shaper is None:  # the authority's least side is the axis's limit, interval with it
        side = min(
            (k for k in AUTHORITY_KEYS if entry.get(k) is not None),
            key=lambda k: float(entry[k]),
        )
        ci = (entry.get("ci95") or {}).get(side)
        out["accel_limit_mps2"] = bound
        out["accel_limit_ci95"] = None if ci is None else [float(c) for c in ci]
    return out


def top_speed(entry: dict) -> float | None:
    """The least speed (m/s) at which an axis entry's authority is all spent on its drag,
    either way (``up / c`` rising, ``down / c`` falling); None without a drag."""
    drag = entry.get("authority_drag_per_s")
    bounds = [entry.get(k) for k in ("authority_up_mps2", "authority_down_mps2")]
    bounds = [float(b) for b in bounds if b is not None]
    if not drag or not bounds:
        return None
    return min(bounds) / float(drag)


def write_model(model: dict, path: str | os.PathLike[str]) -> Path:
    """Write a model dict atomically as JSON."""
    return write_json(path, model)


def read_model(path: str | os.PathLike[str]) -> dict:
    """Read and check a model file; raise :class:`ModelError` with a one-line message."""
    path = Path(path)
    model = read_json(path, ModelError)
    if not isinstance(model, dict) or not isinstance(model.get("axes"), dict):
        raise ModelError(f"{path}: no 'axes' object")
    if not model["axes"]:
        raise ModelError(f"{path}: 'axes' is empty")
    for axis, entry in model["axes"].items():
        if axis not in ("x", "y", "z"):
            raise ModelError(f"{path}: unknown axis {axis!r}")
        if not isinstance(entry, dict):
            raise ModelError(f"{path}: axis {axis} is not an object")
        missing = [k for k in REQUIRED_AXIS_KEYS if k not in entry]
        if missing:
            raise ModelError(f"{path}: axis {axis} lacks {', '.join(missing)}")
        for key in ("gain", "time_constant_s"):
            value = entry[key]
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ModelError(f"{path}: axis {axis}: {key} must be a positive number")
        for key in ("num", "den"):
            coeffs = entry[key]
            if (
                not isinstance(coeffs, list)
                or not coeffs
                or not all(isinstance(c, int | float) and math.isfinite(c) for c in coeffs)
            ):
                raise ModelError(f"{path}: axis {axis}: {key} must be a list of numbers")
        if not any(c != 0 for c in entry["den"]):
            raise ModelError(f"{path}: axis {axis}: den is all zeros")
        for key in ("delay_s", "phase_delay_estimate_s"):
            value = entry.get(key, 0.0)
            if value is None and key == "phase_delay_estimate_s":
                continue
            if (
                not isinstance(value, int | float)
                or isinstance(value, bool)
                or not math.isfinite(value)
                or value < 0
            ):
                raise ModelError(f"{path}: axis {axis}: {key} must be a number >= 0")
        order = entry.get("relative_order", 1)
        if not isinstance(order, int) or isinstance(order, bool) or order < 1:
            raise ModelError(f"{path}: axis {axis}: relative_order must be an integer >= 1")
        taus = entry.get("time_constants_s", [entry["time_constant_s"]])
        if (
            not isinstance(taus, list)
            or not taus
            or not all(isinstance(t, int | float) and math.isfinite(t) and t > 0 for t in taus)
        ):
            raise ModelError(f"{path}: axis {axis}: time_constants_s must be positive numbers")
    model.setdefault("source", str(path))
    return model


def require_all_axes(model: dict, path: str | os.PathLike[str]) -> None:
    """Raise :class:`ModelError` unless the model has x, y and z (what a flight needs)."""
    missing = [a for a in ("x", "y", "z") if a not in model["axes"]]
    if missing:
        raise ModelError(
            f"{path}: no model for axis {', '.join(missing)}; flying needs "
            "x, y and z (identify a dataset with all three axes)"
        )


def transfer_functions(model: dict) -> dict[str, ct.TransferFunction]:
    """Each axis of a model dict as a python-control transfer function (delay not included)."""
    return {
        axis: ct.tf(entry["num"], entry["den"], name=f"G{axis}", inputs="cmd", outputs="vel")
        for axis, entry in model["axes"].items()
    }


def load_model(path: str | os.PathLike[str]) -> dict[str, ct.TransferFunction]:
    """Read a model file and return ``{"x": G_x, "y": G_y, "z": G_z}`` (python-control)."""
    return transfer_functions(read_model(path))


@dataclass(frozen=True)
class AxisModel:
    """One axis of a model file: the linear part and what stands beside it.

    Attributes
    ----------
    tf : control.TransferFunction
        Velocity over command (m/s per m/s), delay not included.
    delay_s : float
        Dead time on the command (s).
    accel_limit_mps2 : float or None
        The axis's acceleration limit (m/s^2; None: none identified): the command
        shaping's, or with no shaper the least of the authority at rest (``accel_limit_from``).
    jerk_limit_mps3 : float or None
        The command shaping's jerk limit (m/s^3; None: none identified).
    accel_limit_from : str or None
        ``"shaper"`` or ``"authority"``: the part of the model that holds the limit.
    authority_up_mps2, authority_down_mps2 : float or None
        The vehicle's own acceleration authority at rest, velocity rising and falling (m/s^2;
        None: none identified).
    authority_drag_per_s : float or None
        The drag that spends the authority at speed ``v`` (1/s): rising at most
        ``up - c v``, falling at most ``down + c v`` (None: none identified).
    """

    tf: ct.TransferFunction
    delay_s: float
    accel_limit_mps2: float | None
    jerk_limit_mps3: float | None
    authority_up_mps2: float | None = None
    authority_down_mps2: float | None = None
    authority_drag_per_s: float | None = None
    accel_limit_from: str | None = None


def load_axes(path: str | os.PathLike[str]) -> dict[str, AxisModel]:
    """Read a model file: per axis the transfer function, its dead time and its limits."""
    model = read_model(path)
    tfs = transfer_functions(model)
    return {
        axis: AxisModel(
            tf=tfs[axis],
            delay_s=float(entry.get("delay_s", 0.0)),
            accel_limit_mps2=entry.get("accel_limit_mps2"),
            jerk_limit_mps3=entry.get("jerk_limit_mps3"),
            authority_up_mps2=entry.get("authority_up_mps2"),
            authority_down_mps2=entry.get("authority_down_mps2"),
            authority_drag_per_s=entry.get("authority_drag_per_s"),
            accel_limit_from=entry.get(LIMIT_FROM_KEY)
            or (SHAPER if entry.get("accel_limit_mps2") is not None else None),
        )
        for axis, entry in model["axes"].items()
    }


def first_order_model(gain: float, tau: float, axis: str = "x") -> dict:
    """A model-file axis entry for ``K / (1 + tau s)`` (for tests and hand-made models)."""
    return {
        "structure": "first_order",
        "relative_order": 1,
        "gain": float(gain),
        "time_constant_s": float(tau),
        "time_constants_s": [float(tau)],
        "delay_s": 0.0,
        "num": [float(gain)],
        "den": [float(tau), 1.0],
    }


def paper_model() -> dict:
    """The paper's identified models: Gx = Gy = 1.16/(1+0.75 s), Gz = 0.98/(1+0.30 s)."""
    return {
        "schema": "cotsuav.model/1",
        "axes": {
            "x": first_order_model(1.16, 0.75),
            "y": first_order_model(1.16, 0.75),
            "z": first_order_model(0.98, 0.30),
        },
        "xy_shared": True,
        "source": "paper (Sridhar et al.), equations for Gx, Gy, Gz",
    }
