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

    def breach(self, where_ned: np.ndarray, origin_ned: np.ndarray) -> str:
        """The safety stop's reason for a breach at ``where_ned`` (NED, m)."""
        x, y, z = ned_to_enu(where_ned - origin_ned)
        return (
            f"geofence breach at ENU ({x:.2f}, {y:.2f}, {z:.2f}) m (box +-{self.xy_m:g} m, "
            f"heights {self.lo[2]:g}-{self.hi[2]:g} m)"
        )
