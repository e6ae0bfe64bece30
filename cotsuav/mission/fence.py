"""Does a mission fit a vehicle's geofence box? Checked before anything flies.

Vehicles that fly an autopilot (``mavlink:URL``, ``sitl``, ``px4-sih``) keep a geofence box
around the start point (:class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`): a
half-size ``fence_xy_m`` East and North, a floor ``min_height_m`` and a ceiling
``fence_height_m``. The mission's coordinates are the vehicle's ENU from the start point, so
every point the mission flies to (home, the bricks it fetches, the slots it fills) must lie
:data:`FENCE_MARGIN_M` inside the box, the floor must lie :data:`FLOOR_CLEARANCE_M` below the
lowest grip or placement height, and the ceiling :data:`CEILING_MARGIN_M` above the cruise
height. A scene that does not fit is refused with a one-line :class:`ConfigError` naming the
option to change and the value that fits.

``sitl`` and ``px4-sih`` start their own simulator: a fence option the user did not set is
chosen to fit the scene (:func:`fence_options`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from .runner import LAND_HANDOVER_M, MissionConfig, plan_jobs
from .scene import BRICK_HEIGHT_M, Scene

#: Distance (m) every mission point keeps from the box's sides (transit overshoot, wind).
FENCE_MARGIN_M = 3.0
#: Height (m) the floor keeps below the lowest grip / placement height.
FLOOR_CLEARANCE_M = 0.1
#: Floor (m above the start point) chosen for a launched simulator when none is set.
AUTO_FLOOR_M = 0.05
#: Height (m) the ceiling keeps above the highest height flown.
CEILING_MARGIN_M = 1.0


@dataclass(frozen=True)
class MissionExtent:
    """How far a mission goes from the start point (m, ENU from the start point).

    Attributes
    ----------
    xy_m : float
        Largest ``|x|`` or ``|y|`` of every point flown to (m).
    where : str
        Which point that is (for messages).
    low_m : float
        Lowest height the vehicle is sent to (m): the top of a brick or of a first-layer slot.
    high_m : float
        Highest height flown (m): the cruise height, or a hover over a higher slot.
    """

    xy_m: float
    where: str
    low_m: float
    high_m: float

    @property
    def fence_xy_m(self) -> float:
        """The smallest whole-metre ``fence_xy_m`` that fits (m)."""
        return float(math.ceil(self.xy_m + FENCE_MARGIN_M))

    @property
    def max_floor_m(self) -> float:
        """The highest ``min_height_m`` that fits (m)."""
        return self.low_m - FLOOR_CLEARANCE_M

    @property
    def min_ceiling_m(self) -> float:
        """The lowest ``fence_height_m`` that fits (m)."""
        return self.high_m + CEILING_MARGIN_M


def mission_extent(scene: Scene, pattern: tuple[str, ...], cfg: MissionConfig) -> MissionExtent:
    """The extent of the mission as planned (only the bricks it fetches and slots it fills).

    Parameters
    ----------
    scene, pattern, cfg
        The mission's scene, wall pattern and configuration.

    Returns
    -------
    MissionExtent
        The farthest point (m), the lowest and the highest height flown (m).
    """
    points = [("home", scene.home)]
    lows = [LAND_HANDOVER_M]
    highs = [cfg.cruise_height_m]
    for job in plan_jobs(scene, pattern, cfg):
        if job.outcome != "pending":
            continue
        b, s = job.brick, job.slot
        points.append((f"{b.colour} brick {b.id} of the pile", (b.x, b.y)))
        points.append((f"layer {s.layer + 1} slot {s.segment}.{s.index + 1}", (s.x, s.y)))
        lows += [BRICK_HEIGHT_M, s.z_top]
        highs.append(s.z_top + cfg.hover_above_m)
    where, (x, y) = max(points, key=lambda p: max(abs(p[1][0]), abs(p[1][1])))
    return MissionExtent(max(abs(x), abs(y)), f"{where} at ({x:g}, {y:g}) m", min(lows), max(highs))


def check_fence(
    extent: MissionExtent,
    fence_xy_m: float,
    min_height_m: float,
    fence_height_m: float,
    vehicle: str,
) -> None:
    """Refuse a mission that leaves the fence box, in one line naming the option to change.

    Parameters
    ----------
    extent : MissionExtent
        The mission's extent (:func:`mission_extent`).
    fence_xy_m, min_height_m, fence_height_m : float
        The vehicle's box: half-size (m), floor and ceiling (m above the start point).
    vehicle : str
        The vehicle kind shown in the message (``mavlink``, ``sitl``, ``px4-sih``).

    Raises
    ------
    ConfigError
        When the box is too small, its floor too high or its ceiling too low.
    """
    if extent.xy_m + FENCE_MARGIN_M > fence_xy_m:
        raise ConfigError(
            f"{vehicle}: the mission flies to the {extent.where}, outside the geofence box "
            f"+-{fence_xy_m:g} m less its {FENCE_MARGIN_M:g} m margin: set the vehicle option "
            f"fence_xy_m={extent.fence_xy_m:g} (or more)"
        )
    if min_height_m > extent.max_floor_m + 1e-9:
        raise ConfigError(
            f"{vehicle}: the mission descends to {extent.low_m:g} m (grip and placement "
            f"heights) but the geofence floor is min_height_m={min_height_m:g} m: set the "
            f"vehicle option min_height_m={min(AUTO_FLOOR_M, extent.max_floor_m):g}"
        )
    if fence_height_m < extent.min_ceiling_m - 1e-9:
        raise ConfigError(
            f"{vehicle}: the mission flies at {extent.high_m:g} m but the geofence ceiling is "
            f"fence_height_m={fence_height_m:g} m: set the vehicle option "
            f"fence_height_m={math.ceil(extent.min_ceiling_m):g} (or more)"
        )


def fence_options(
    vehicle: str, scene: Scene, pattern: tuple[str, ...], cfg: MissionConfig
) -> dict[str, float | bool]:
    """Fence options to add to a vehicle, after checking that the box fits the mission.

    Parameters
    ----------
    vehicle : str
        The vehicle name (``mavlink:URL?...``, ``sitl?...``, ``px4-sih?...``, or one without
        a fence: ``builtin``, ``model``, ``rotorpy``).
    scene, pattern, cfg
        The mission.

    Returns
    -------
    dict
        For ``sitl`` and ``px4-sih``: ``fence_xy_m`` (m) and ``min_height_m`` (m) chosen to fit
        the mission where the name does not set them (``fence_height_m`` is raised only if
        its default is too low). For ``mavlink:`` (a real vehicle, over real bricks):
        ``range_floor`` False where the name does not set it, since its range finder reads
        to the top of the brick it grips, under any floor; a launched simulator's flies over
        bare ground and keeps it. Empty for the other vehicles.

    Raises
    ------
    ConfigError
        When the box the vehicle would fly (the name's options over the defaults) does not fit
        the mission (:func:`check_fence`).
    """
    from ..vehicles.mavlink.options import MavlinkOptions, parse_vehicle_name
    from ..vehicles.sitl_names import is_sitl_name, parse_sitl_name

    if vehicle.startswith("mavlink:"):
        kind, named = "mavlink", parse_vehicle_name(vehicle)[1]
        launched = False
    elif is_sitl_name(vehicle):
        kind, named = parse_sitl_name(vehicle)
        launched = True
    else:
        return {}
    extent = mission_extent(scene, pattern, cfg)
    defaults = MavlinkOptions()
    chosen: dict[str, float | bool] = {}
    if not launched and "range_floor" not in named:
        chosen["range_floor"] = False
    if launched:
        if "fence_xy_m" not in named:
            chosen["fence_xy_m"] = max(extent.fence_xy_m, defaults.fence_xy_m)
        if "min_height_m" not in named:
            chosen["min_height_m"] = min(AUTO_FLOOR_M, extent.max_floor_m)
        if "fence_height_m" not in named and defaults.fence_height_m < extent.min_ceiling_m:
            chosen["fence_height_m"] = float(math.ceil(extent.min_ceiling_m))
    box = {
        k: float(chosen.get(k, named.get(k, getattr(defaults, k))))
        for k in ("fence_xy_m", "min_height_m", "fence_height_m")
    }
    check_fence(extent, box["fence_xy_m"], box["min_height_m"], box["fence_height_m"], kind)
    return chosen
