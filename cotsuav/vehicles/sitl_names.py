"""Names of the vehicles that launch their autopilot: ``sitl`` (ArduCopter SITL) and
``px4-sih`` (PX4 SIH), with their options after a ``?`` (``sitl?speedup=5&WPNAV_ACCEL=150``):
the launcher's own (:data:`LAUNCHER_OPTIONS`), autopilot parameters (named in capitals), and
every field of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`. Telling a name
(:func:`is_sitl_name`) imports nothing; checking its options imports the MAVLink options (and
with them pymavlink) when called. What the simulators do is :mod:`.sitl`.
"""

from __future__ import annotations

import re
from urllib.parse import parse_qsl

import numpy as np

from ..errors import ConfigError

#: Vehicle names of this module.
SITL_VEHICLES = ("sitl", "px4-sih")

LAUNCHER_OPTIONS = {
    "sitl": {
        "binary": str,
        "defaults": str,
        "speedup": float,
        "instance": int,
        "mass_kg": float,
        "keep_logs": str,
    },
    "px4-sih": {"binary": str, "instance": int, "mass_kg": float, "keep_logs": str},
}


def is_sitl_name(name: str) -> bool:
    """Whether ``name`` is a ``sitl`` or ``px4-sih`` vehicle name (options allowed)."""
    return name.partition("?")[0] in SITL_VEHICLES


def parse_sitl_name(name: str) -> tuple[str, dict[str, object]]:
    """Split ``sitl?key=value&...`` into the kind (``sitl`` or ``px4-sih``) and typed options.

    Raises
    ------
    ConfigError
        For an unknown kind or option, or a value of the wrong type.
    """
    kind, _, query = name.partition("?")
    if kind not in SITL_VEHICLES:
        raise ConfigError(f"not a SITL vehicle name: {name!r} (expected sitl or px4-sih)")
    raw = dict(parse_qsl(query, keep_blank_values=True)) if query else {}
    return kind, coerce_sitl_options(kind, raw)


#: An autopilot parameter's name (ArduPilot and PX4 both name them in capitals).
_PARAM_NAME = re.compile(r"[A-Z][A-Z0-9_]{1,15}")


def coerce_sitl_options(kind: str, raw: dict[str, object]) -> dict[str, object]:
    """Check the option names of a ``kind`` vehicle and type string values; options named in
    capitals are autopilot parameters, gathered under ``params``."""
    own = LAUNCHER_OPTIONS[kind]
    launcher, rest = {}, {}
    params: dict[str, float] = dict(raw.pop("params", None) or {})  # type: ignore[arg-type]
    for key, value in raw.items():
        if key in own:
            launcher[key] = _typed(kind, key, value, own[key])
        elif _PARAM_NAME.fullmatch(key):
            number = _typed(kind, key, value, float)
            if not np.isfinite(number):  # type: ignore[arg-type]
                raise ConfigError(f"{kind}: parameter {key}={value!r} is not a finite number")
            params[key] = float(number)  # type: ignore[arg-type]
        else:
            rest[key] = value
    if params:
        launcher["params"] = params
    from .mavlink.options import MavlinkOptions, coerce_options  # imports pymavlink

    try:
        mavlink = coerce_options(rest)
    except ConfigError as exc:
        if "unknown option" not in str(exc):
            raise ConfigError(str(exc).replace("mavlink:", f"{kind}:", 1)) from None
        bad = next(k for k in rest if k not in MavlinkOptions.__dataclass_fields__)
        known = ", ".join(sorted([*own, *MavlinkOptions.__dataclass_fields__]))
        raise ConfigError(f"{kind}: unknown option {bad!r} (known: {known})") from None
    return {**launcher, **mavlink}


def _typed(kind: str, key: str, value: object, kind_of: type) -> object:
    if not isinstance(value, str):
        return value
    if kind_of is str:
        return value or None
    try:
        return kind_of(value)
    except ValueError:
        raise ConfigError(f"{kind}: option {key}={value!r} is not a valid value") from None
