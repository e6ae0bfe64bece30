"""The autopilot's own acceleration limits, read back from it (PARAM_REQUEST_READ): what it
is configured to allow per axis, and how fast its command mode brakes a velocity command.

Which parameters, and in what units, is the autopilot's :class:`~.autopilot.Flavour`
(``accel_params``, ``accel_scale``, ``shapes_velocity``); the vehicle keeps what is read.
"""

from __future__ import annotations

import warnings

import numpy as np

from .autopilot import Flavour

#: Longest wait (s) for a parameter read back, retried each 0.5 s.
PARAM_READ_TIMEOUT_S = 2.0


def read_accel_limits(link: object, flavour: Flavour) -> tuple[float, float, float] | None:
    """The configured acceleration limits (m/s^2) per ENU axis (the least where several
    parameters apply); None where the flavour names none or one is not answered."""
    out = []
    for names in flavour.accel_params:
        values = [link.get_param(n, timeout=PARAM_READ_TIMEOUT_S) for n in names]  # type: ignore[attr-defined]
        if not values or any(v is None or not np.isfinite(v) for v in values):
            return None
        out.append(flavour.accel_scale * min(values))
    return out[0], out[1], out[2]


def read_brake(link: object, flavour: Flavour, where: str) -> float | None:
    """The acceleration (m/s^2) the command mode shapes every velocity change with (the
    horizontal limit, where :attr:`~.autopilot.Flavour.shapes_velocity`); where it is not
    answered or not positive, the flavour's default, with a warning naming ``where``. None
    where the command mode shapes nothing (PX4)."""
    if not flavour.shapes_velocity:
        return None
    name = flavour.accel_params[0][0]
    value = link.get_param(name, timeout=PARAM_READ_TIMEOUT_S)  # type: ignore[attr-defined]
    if value is not None and np.isfinite(value) and value > 0:
        return flavour.accel_scale * float(value)
    brake = flavour.default_brake_mps2
    warnings.warn(
        f"{where}: {name} not read back ({value!r}); its velocity commands are taken to brake "
        f"at {brake:g} m/s^2 (the autopilot's default)",
        stacklevel=3,
    )
    return brake
