"""MAVLink 2 backend: fly ArduPilot (GUIDED) and PX4 (OFFBOARD) multirotors with cotsuav.

``make_vehicle("mavlink:tcp:127.0.0.1:5760")`` builds a :class:`MavlinkVehicle`; options go
after a ``?`` (see :mod:`~cotsuav.vehicles.mavlink.options`). :mod:`.peer` is a simulated
autopilot on 127.0.0.1 flying the built-in vehicle model, for tests and dry runs.
"""

from __future__ import annotations

from .options import MavlinkOptions, key_from_text, parse_vehicle_name
from .vehicle import MavlinkVehicle

__all__ = ["MavlinkOptions", "MavlinkVehicle", "key_from_text", "parse_vehicle_name"]
