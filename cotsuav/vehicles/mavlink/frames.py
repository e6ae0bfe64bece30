"""NED <-> ENU and the MAVLink constants cotsuav uses (no pymavlink import needed here).

MAVLink's local frame is NED (x North, y East, z Down); cotsuav works in ENU (x East,
y North, z Up). The conversion is its own inverse: swap the first two components and
negate the third. This module is the only place the MAVLink backend converts frames.
"""

from __future__ import annotations

import numpy as np

#: SET_POSITION_TARGET_LOCAL_NED type_mask bits (1 = ignore that field).
IGNORE_PX, IGNORE_PY, IGNORE_PZ = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
_IGNORE_POS = IGNORE_PX | IGNORE_PY | IGNORE_PZ
_IGNORE_VEL = IGNORE_VX | IGNORE_VY | IGNORE_VZ
_IGNORE_ACC = IGNORE_AX | IGNORE_AY | IGNORE_AZ

#: Velocity plus a fixed yaw (2503): the vehicle keeps its heading while it moves.
TYPE_MASK_VELOCITY_YAW = _IGNORE_POS | _IGNORE_ACC | IGNORE_YAW_RATE
#: Velocity only (3527): ArduCopter then turns to face its direction of travel above 0.5 m/s.
TYPE_MASK_VELOCITY = TYPE_MASK_VELOCITY_YAW | IGNORE_YAW
#: Position plus a fixed yaw (2552): used to take off, to hold and to go to a start point.
TYPE_MASK_POSITION_YAW = _IGNORE_VEL | _IGNORE_ACC | IGNORE_YAW_RATE

assert TYPE_MASK_VELOCITY_YAW == 2503 and TYPE_MASK_VELOCITY == 3527

#: MAV_FRAME_LOCAL_NED.
FRAME_LOCAL_NED = 1


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """Convert vectors (..., 3) from ENU (East, North, Up) to NED (North, East, Down)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(v: np.ndarray) -> np.ndarray:
    """Convert vectors (..., 3) from NED (North, East, Down) to ENU (East, North, Up)."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def wrap_pi(angle: float) -> float:
    """Wrap an angle (rad) to (-pi, pi]."""
    return float(-((-angle + np.pi) % (2 * np.pi) - np.pi))
