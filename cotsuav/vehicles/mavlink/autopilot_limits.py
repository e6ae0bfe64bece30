"""The autopilot's own limits, read back from it (PARAM_REQUEST_READ): the accelerations it
is configured to allow per axis, how fast its command mode brakes a velocity command, and
its speed limits.

Which parameters, and in what units, is the autopilot's :class:`~.autopilot.Flavour`
(``accel_params``, ``accel_scale``, ``shapes_velocity``, ``speed_params``); a vehicle with
:class:`AutopilotLimits` keeps what is read.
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


def read_speed_limits(link: object, flavour: Flavour) -> tuple[float, float, float] | None:
    """The configured speed limits (m/s): horizontal, climb, descent (each positive); None
    where the flavour names none or one is not answered."""
    if flavour.speed_params is None:
        return None
    values = []
    for name in flavour.speed_params:  # one unanswered is enough: no more waits
        v = link.get_param(name, timeout=PARAM_READ_TIMEOUT_S)  # type: ignore[attr-defined]
        if v is None or not np.isfinite(v) or v <= 0:
            return None
        values.append(flavour.speed_scale * float(v))
    return values[0], values[1], values[2]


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


class AutopilotLimits:
    """What a MAVLink vehicle (its ``link``, ``flavour`` and ``url``) reads back of its
    autopilot's limits, each read once it is answered."""

    link: object
    flavour: Flavour | None
    url: str
    _accel_limits: tuple[float, float, float] | None = None
    _speed_limits: tuple[float, float, float] | None = None
    _autopilot_brake: tuple[float | None] | None = None  # (value,): read once

    @property
    def accel_limits_mps2(self) -> tuple[float, float, float] | None:
        """The autopilot's configured acceleration limits (m/s^2) per ENU axis, read back from
        it (:func:`read_accel_limits`); None where it has none or one is not answered (asked
        again next time). The flight's braking surface and time-optimal bound follow them:
        the autopilot as configured now, not as the model found it."""
        if self._accel_limits is None and self.flavour is not None:
            self._accel_limits = read_accel_limits(self.link, self.flavour)
        return self._accel_limits

    @property
    def autopilot_speeds_mps(self) -> tuple[float, float, float] | None:
        """The autopilot's configured speed limits (m/s): horizontal, climb, descent
        (:func:`read_speed_limits`); None where it has none or one is not answered. An
        autopilot campaign keeps its commands within them
        (:meth:`~cotsuav.experiments.Campaign.within_speeds`)."""
        if self._speed_limits is None and self.flavour is not None:
            self._speed_limits = read_speed_limits(self.link, self.flavour)
        return self._speed_limits

    @property
    def autopilot_brake_mps2(self) -> float | None:
        """The acceleration (m/s^2) the autopilot's command mode shapes every velocity change
        with (ArduCopter's ``WPNAV_ACCEL``; :func:`read_brake`), read back at the first reset,
        before the run clock starts; None where the command mode shapes nothing (PX4)."""
        return self._read_autopilot_brake()

    def _read_autopilot_brake(self) -> float | None:
        if self._autopilot_brake is None and self.flavour is not None:
            self._autopilot_brake = (read_brake(self.link, self.flavour, f"mavlink:{self.url}"),)
        return None if self._autopilot_brake is None else self._autopilot_brake[0]
