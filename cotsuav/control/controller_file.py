"""The controller file (JSON): what the SMC was designed on, its profiles, the PD baseline.

::

    {"schema": "cotsuav.controller/1",
     "model": {"x": {"gain": K, "time_constant_s": tau}, "y": ..., "z": ...},
     "smc": {"default_profile": "unladen",
             "profiles": {"unladen": {"x": {"lambda": .., "k_s": .., "q": .., "phi": ..,
                                            "u_max": .., "a_max": null,
                                            "a_brake": ..}, ...},
                          "laden": {...}}},
     "pd": {"axes": {"x": {"kp": .., "kd": .., "u_max": ..}, ...}, "tuning": {...}}}

``a_max`` null means no bound on the command's rate of change; ``a_brake`` (m/s^2) is the
deceleration of the braking surface far from the target, null (or absent, as in files
written before it existed) for the paper's straight surface. Every gain must be a finite
number >= 0 (``lambda``, ``k_s``, ``u_max``, ``kp`` > 0).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..fileio import read_json, write_json
from .design import AXES, finite_or_inf
from .pd import PDController
from .smc import SlidingModeController, SMCGains

SMC_KEYS = ("lambda", "k_s", "q", "phi", "u_max")
SMC_POSITIVE = ("lambda", "k_s", "u_max")
PD_KEYS = ("kp", "kd", "u_max")
PD_POSITIVE = ("kp", "u_max")


def write_controller(ctrl: dict, path: str | os.PathLike[str]) -> Path:
    return write_json(path, ctrl)


def read_controller(path: str | os.PathLike[str]) -> dict:
    """Read and check a controller file; one-line :class:`ConfigError` on any problem."""
    ctrl = read_json(path, ConfigError)
    check_controller(ctrl, str(path))
    return ctrl


def _check_gains(
    entry: object, keys: tuple[str, ...], positive: tuple[str, ...], where: str
) -> None:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: not an object")
    for key in keys:
        if key not in entry:
            raise ConfigError(f"{where}: missing gain '{key}'")
        v = entry[key]
        if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
            raise ConfigError(f"{where}: gain '{key}' must be a finite number, got {v!r}")
        if v < 0 or (key in positive and v == 0):
            raise ConfigError(
                f"{where}: gain '{key}' must be {'> 0' if key in positive else '>= 0'}, got {v}"
            )
    for key in ("a_max", "a_brake"):
        value = entry.get(key)
        if value is not None and (
            not isinstance(value, int | float)
            or isinstance(value, bool)
            or not math.isfinite(value)
            or value <= 0
        ):
            raise ConfigError(f"{where}: {key} must be null or a finite number > 0, got {value!r}")


def check_controller(ctrl: object, name: str = "<controller>") -> None:
    if not isinstance(ctrl, dict):
        raise ConfigError(f"{name}: not a JSON object")
    if "smc" not in ctrl and "pd" not in ctrl:
        raise ConfigError(f"{name}: neither an 'smc' nor a 'pd' section")
    if "smc" in ctrl:
        if "model" not in ctrl:
            raise ConfigError(f"{name}: an 'smc' section needs the 'model' it was designed on")
        for axis in AXES:
            m = ctrl["model"].get(axis) if isinstance(ctrl["model"], dict) else None
            _check_gains(
                m,
                ("gain", "time_constant_s"),
                ("gain", "time_constant_s"),
                f"{name}: model axis {axis}",
            )
        profiles = ctrl["smc"].get("profiles") if isinstance(ctrl["smc"], dict) else None
        if not isinstance(profiles, dict) or not profiles:
            raise ConfigError(f"{name}: smc has no profiles")
        default = ctrl["smc"].get("default_profile", "unladen")
        if not isinstance(default, str) or default not in profiles:
            raise ConfigError(
                f"{name}: smc default_profile {default!r} is not one of the "
                f"profiles ({', '.join(profiles)})"
            )
        for prof, axes in profiles.items():
            for axis in AXES:
                entry = axes.get(axis) if isinstance(axes, dict) else None
                if entry is None:
                    raise ConfigError(f"{name}: smc profile '{prof}' lacks axis {axis}")
                _check_gains(
                    entry, SMC_KEYS, SMC_POSITIVE, f"{name}: smc profile '{prof}' axis {axis}"
                )
    if "pd" in ctrl:
        axes = ctrl["pd"].get("axes") if isinstance(ctrl["pd"], dict) else None
        for axis in AXES:
            entry = axes.get(axis) if isinstance(axes, dict) else None
            if entry is None:
                raise ConfigError(f"{name}: pd lacks axis {axis}")
            _check_gains(entry, PD_KEYS, PD_POSITIVE, f"{name}: pd axis {axis}")


def _per_axis(section: dict, key: str, fill_none: float = math.inf) -> np.ndarray:
    return np.array(
        [fill_none if section[a].get(key) is None else float(section[a][key]) for a in AXES]
    )


def section(ctrl: dict, kind: str, profile: str | None = None) -> dict:
    """The per-axis gains a controller ``kind`` flies with: the SMC's ``profile`` (default: the
    file's default profile) or the PD's axes."""
    if kind != "smc":
        return ctrl["pd"]["axes"]
    smc = ctrl["smc"]
    name = profile or smc.get("default_profile", "unladen")
    if name not in smc["profiles"]:
        raise ConfigError(f"unknown profile {name!r} (have: {', '.join(smc['profiles'])})")
    return smc["profiles"][name]


def smc_gains(ctrl: dict, profile: str | None = None) -> SMCGains:
    """The :class:`SMCGains` of one profile (default: the file's default profile)."""
    p = section(ctrl, "smc", profile)
    return SMCGains(
        lam=_per_axis(p, "lambda"),
        k_s=_per_axis(p, "k_s"),
        q=_per_axis(p, "q"),
        phi=_per_axis(p, "phi"),
        u_max=_per_axis(p, "u_max"),
        a_max=np.array([finite_or_inf(p[a].get("a_max")) for a in AXES]),
        a_brake=np.array([finite_or_inf(p[a].get("a_brake")) for a in AXES]),
    )


def build_controller(
    ctrl: dict,
    kind: str,
    profile: str | None = None,
    n: int = 1,
    dt: float = 0.02,
    model_scale: np.ndarray | None = None,
) -> SlidingModeController | PDController:
    """A controller object from a controller file's section ``kind`` ("smc" or "pd").

    ``model_scale`` (shape ``(n, 2, 3)``: factors on K and tau) perturbs the model the SMC
    uses, for robustness campaigns.
    """
    if kind not in ("smc", "pd"):
        raise ConfigError(f"unknown controller {kind!r} (smc or pd)")
    if kind not in ctrl:
        raise ConfigError(f"the controller file has no '{kind}' section")
    if kind == "pd":
        axes = ctrl["pd"]["axes"]
        return PDController(
            _per_axis(axes, "kp"), _per_axis(axes, "kd"), _per_axis(axes, "u_max"), n=n, dt=dt
        )
    gain = _per_axis(ctrl["model"], "gain")
    tau = _per_axis(ctrl["model"], "time_constant_s")
    if model_scale is not None:
        gain, tau = gain * model_scale[:, 0, :], tau * model_scale[:, 1, :]
    return SlidingModeController(gain, tau, smc_gains(ctrl, profile), n=n, dt=dt)
