"""The model file: JSON with one continuous-time transfer function per axis.

See README, "Model file", for the schema. :func:`load_model` gives each axis as a
:class:`control.TransferFunction` (velocity out, m/s, over velocity command in, m/s).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import control as ct

from ..errors import ModelError
from ..fileio import read_json, write_json

REQUIRED_AXIS_KEYS = ("gain", "time_constant_s", "num", "den")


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
        delay = entry.get("delay_s", 0.0)
        if not isinstance(delay, int | float) or not math.isfinite(delay) or delay < 0:
            raise ModelError(f"{path}: axis {axis}: delay_s must be >= 0")
    return model


def transfer_functions(model: dict) -> dict[str, ct.TransferFunction]:
    """Each axis of a model dict as a python-control transfer function (delay not included)."""
    return {
        axis: ct.tf(entry["num"], entry["den"], name=f"G{axis}", inputs="cmd", outputs="vel")
        for axis, entry in model["axes"].items()
    }


def load_model(path: str | os.PathLike[str]) -> dict[str, ct.TransferFunction]:
    """Read a model file and return ``{"x": G_x, "y": G_y, "z": G_z}`` (python-control)."""
    return transfer_functions(read_model(path))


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
