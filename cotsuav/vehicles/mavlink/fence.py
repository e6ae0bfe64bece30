"""The geofence: a box around the start point, ENU (m), from
:attr:`MavlinkOptions.fence_box_m <cotsuav.vehicles.mavlink.options.MavlinkOptions.fence_box_m>`.

The link flags the first telemetry sample outside it (NED on the wire); the vehicle turns the
flag into a safety stop (hold, land) and names the point here, in the ENU frame it was
asked in.
"""

from __future__ import annotations

import numpy as np

from ...errors import ConfigError
from .frames import enu_to_ned, ned_to_enu
from .options import MavlinkOptions
from .wire import mav

#: Downward range readings in a row under the fence floor that breach it (a glitch is one).
LOW_RANGES = 3


class Fence:
    """The geofence box of one vehicle (module docstring).

    Parameters
    ----------
    opts : MavlinkOptions
        ``fence_xy_m``, ``min_height_m`` and ``fence_height_m`` are read.
    """

    def __init__(self, opts: MavlinkOptions) -> None:
        lo, hi = opts.fence_box_m
        self.lo, self.hi = np.array(lo), np.array(hi)
        self.xy_m = opts.fence_xy_m

    def check_start(self, p: np.ndarray) -> None:
        """Refuse a start point ``p`` (ENU from the start point, m) outside the box."""
        if np.any(p < self.lo) or np.any(p > self.hi):
            raise ConfigError(
                f"mavlink: start point {tuple(np.round(p, 2).tolist())} m is outside the "
                f"geofence (+-{self.xy_m:g} m, heights {self.lo[2]:g}-{self.hi[2]:g} m)"
            )

    def ned_box(self, origin_ned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box in NED (m) about ``origin_ned`` (the start point): low and high corners."""
        a, b = origin_ned + enu_to_ned(self.lo), origin_ned + enu_to_ned(self.hi)
        return np.minimum(a, b), np.maximum(a, b)

    def breach(
        self, where_ned: np.ndarray, origin_ned: np.ndarray, range_m: float | None = None
    ) -> str:
        """The safety stop's reason for a breach at ``where_ned`` (NED, m), or for a downward
        range of ``range_m`` (m) under the floor."""
        x, y, z = ned_to_enu(where_ned - origin_ned)
        if range_m is not None:
            return (
                f"geofence floor breach: the range finder reads {range_m:.2f} m to the ground, "
                f"under the {self.lo[2]:g} m floor, where the position estimate says {z:.2f} m "
                "above the start point"
            )
        return (
            f"geofence breach at ENU ({x:.2f}, {y:.2f}, {z:.2f}) m (box +-{self.xy_m:g} m, "
            f"heights {self.lo[2]:g}-{self.hi[2]:g} m)"
        )


class RangeFloor:
    """The fence floor held on a downward range finder (DISTANCE_SENSOR, PITCH_270): a reading
    under ``floor_m`` on :data:`LOW_RANGES` readings in a row breaches it, whatever the
    position estimate says (PX4 SIH's height estimate wandered 2.2 m above its truth, and a z
    run ended on the ground with the estimate at 2.1 m). Readings outside the sensor's own
    range are none; a tilted vehicle reads its slant range, a little more than its height."""

    def __init__(self) -> None:
        #: The floor (m above the ground); None until the fence is set (after the take-off).
        self.floor_m: float | None = None
        #: The newest range (m).
        self.range_m: float | None = None
        self._low = 0

    def read(self, msg) -> float | None:
        """Take one DISTANCE_SENSOR; its range (m) when it breaches the floor, else None."""
        if int(msg.orientation) != mav.MAV_SENSOR_ROTATION_PITCH_270:
            return None
        cm = int(msg.current_distance)
        if not int(msg.min_distance) <= cm <= int(msg.max_distance):
            return None
        self.range_m = cm / 100.0
        low = self.floor_m is not None and self.range_m < self.floor_m
        self._low = self._low + 1 if low else 0
        return self.range_m if self._low >= LOW_RANGES else None
