"""pymavlink in MAVLink 2 mode, and the protocol constants the backend uses.

Every module of the backend takes ``mavutil`` and ``mav`` from here: ``MAVLINK20`` must be set
before pymavlink is first imported, and a pymavlink imported earlier in MAVLink 1 mode is
switched over.
"""

from __future__ import annotations

import os

from ...errors import VehicleError

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set before the import)

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier in MAVLink 1 mode
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect(mavutil.current_dialect)

mav = mavutil.mavlink

#: Autopilots the backend flies.
AUTOPILOT_ARDUPILOT = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
AUTOPILOT_PX4 = mav.MAV_AUTOPILOT_PX4
#: COMMAND_ACK results.
RESULT_ACCEPTED = mav.MAV_RESULT_ACCEPTED
RESULT_IN_PROGRESS = mav.MAV_RESULT_IN_PROGRESS


def open_connection(url: str, source_system: int, source_component: int):
    """Open a pymavlink connection, turning its failures into one-line errors."""
    try:
        return mavutil.mavlink_connection(
            url,
            source_system=source_system,
            source_component=source_component,
            autoreconnect=False,
            retries=1,
            reconnect_delay=0.2,
        )
    except ModuleNotFoundError as exc:
        raise VehicleError(
            f"mavlink:{url}: needs the module {exc.name!r} (pip install pyserial)"
        ) from None
    except (OSError, ValueError) as exc:
        raise VehicleError(f"mavlink:{url}: cannot connect ({exc})") from None
