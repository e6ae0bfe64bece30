"""PX4 ULog (``.ulg``) via pyulog: commanded and measured velocity, armed and airborne.

* commanded: the raw setpoint topic ``trajectory_setpoint``, ``velocity[0..2]`` (PX4 1.14
  and later) or ``vx vy vz`` (PX4 1.13 and earlier) (NED, m/s; NaN where PX4 was given no
  velocity setpoint, read as no command: a position hold's setpoint has none, and no step
  ends in one, ``FlightSeries.commanded``), held between rows (zero-order hold), each from
  the midpoint before it (:func:`~.series.sampled_from`: PX4's logger samples it). PX4 logs it
  at 5 Hz, where a sine of 8 rad/s has four samples a period and reads as no sine. So in
  OFFBOARD, on an axis given a velocity and no position, the command is read from
  ``vehicle_local_position_setpoint`` instead (``vx vy vz``, logged at 10 Hz): the position
  controller's setpoint, which there is the offboard velocity as PX4 took it (clipped at its
  ``MPC_*_VEL_MAX``, nothing shaped; on PX4 SIH a 1.25 m/s step is in it as one jump). In any
  other mode, or with a position, that topic is PX4's own (its smoothed trajectory, its
  position loop's output) and is not read;
* measured: ``vehicle_local_position.vx/vy/vz`` (NED, m/s), whose time stamps are the time
  base;
* the setpoint counts as a command in the modes that take it from outside the autopilot
  (``vehicle_status.nav_state`` OFFBOARD, POSCTL, ALTCTL); in an automatic mode (take-off,
  land, hold, mission) it is PX4's own and reads as no command;
* armed and airborne: ``vehicle_status.arming_state`` 2 (armed) and
  ``vehicle_land_detected.landed`` false; only those samples may form runs.

Time stamps are the log's ``timestamp`` (time since boot). A log pyulog reads as corrupt
(``file_corruption``), or that stops while the vehicle is armed and airborne, is reported as
truncated; its intact part is used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LogError
from .series import (
    FlightSeries,
    end_note,
    hold_onto,
    make_series,
    ned_to_enu,
    sampled_from,
    state_at,
)

MEASURED = ("vehicle_local_position", ("vx", "vy", "vz"))
SETPOINT = "trajectory_setpoint"
SETPOINT_FIELDS = (("velocity[0]", "velocity[1]", "velocity[2]"), ("vx", "vy", "vz"))
POSITION_FIELDS = (("position[0]", "position[1]", "position[2]"), ("x", "y", "z"))
#: The position controller's setpoint: the offboard velocity as taken, where no position is
#: given (module docstring); elsewhere PX4's own.
CONTROLLER = ("vehicle_local_position_setpoint", ("vx", "vy", "vz"))
OFFBOARD = 14
ARMED_STATE = 2
#: ``vehicle_status.nav_state`` values whose setpoints come from a pilot or an offboard
#: computer: ALTCTL 1, POSCTL 2, OFFBOARD 14.
COMMAND_NAV_STATES = (1, 2, 14)


def read_ulog(path: str | Path) -> FlightSeries:
    """Read a ULog file into a :class:`FlightSeries` (ENU)."""
    from pyulog import ULog

    name = str(path)
    topics = [MEASURED[0], SETPOINT, CONTROLLER[0], "vehicle_status", "vehicle_land_detected"]
    try:
        log = ULog(name, message_name_filter_list=topics)
    except Exception as exc:  # pyulog raises several types on a bad file
        raise LogError(f"{name}: not a readable ULog file ({type(exc).__name__}: {exc})") from None
    data = {d.name: d for d in log.data_list if d.multi_id == 0}
    measured = _fields(data, *MEASURED)
    if measured is None:
        raise LogError(
            f"{name}: no measured velocity: needs topic {MEASURED[0]} with fields "
            f"{', '.join(MEASURED[1])}"
        )
    commanded = next(
        (c for f in SETPOINT_FIELDS if (c := _fields(data, SETPOINT, f)) is not None), None
    )
    if commanded is None:
        raise LogError(
            f"{name}: no commanded velocity: needs topic {SETPOINT} with velocity[0..2] "
            f"(or vx, vy, vz before PX4 1.14); {CONTROLLER[0]} alone is not enough: it says "
            "neither which setpoints were velocities nor from whom"
        )
    t_meas, vel_ned = measured
    t_cmd, cmd_ned = commanded
    since = sampled_from(t_cmd)
    cmd = hold_onto(since, ned_to_enu(cmd_ned), t_meas)
    # a setpoint without a velocity (a position hold's: all NaN) is no velocity command
    commanded = state_at(since, np.isfinite(cmd_ned).any(axis=1), t_meas, before=False)
    nav = _fields(data, "vehicle_status", ("nav_state",))
    notes = [
        f"PX4 ULog: command from {SETPOINT} (logged at {_rate(t_cmd):.0f} Hz, held between "
        f"rows), velocity from {MEASURED[0]} at {_rate(t_meas):.0f} Hz"
    ]
    if nav is not None:
        offboard = state_at(nav[0], nav[1][:, 0] == OFFBOARD, t_meas, False)
        taken = _offboard_velocity(data, t_cmd, cmd_ned, t_meas, offboard)
        if taken is not None and taken[0].any():
            where, values, rate = taken
            cmd[where] = values[where]
            notes.append(
                f"PX4 ULog: in OFFBOARD velocity setpoints, command from {CONTROLLER[0]} "
                f"(logged at {rate:.0f} Hz): {SETPOINT} as the position controller took it"
            )
        in_mode = state_at(nav[0], np.isin(nav[1][:, 0], COMMAND_NAV_STATES), t_meas, True)
        cmd[~in_mode] = 0.0
        commanded &= in_mode
    flying = _flying(data, t_meas, name, notes)
    if log.file_corruption:
        notes.append(
            f"{name}: pyulog reports the file corrupt (file_corruption: damaged or cut short); "
            f"the part it read, up to t={t_meas[-1]:.1f} s (time since boot), is used"
        )
    cut = end_note(name, float(t_meas[-1]), flying is not None and bool(flying[-1]))
    if cut:
        notes.append(cut)
    return make_series(
        name, t_meas, cmd, ned_to_enu(vel_ned), f"{name} ({SETPOINT})", notes, flying, commanded
    )


def _offboard_velocity(
    data: dict, t_cmd: np.ndarray, cmd_ned: np.ndarray, t: np.ndarray, offboard: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Where (``(N, 3)`` bool, ENU) the command is the position controller's setpoint at times
    ``t``, those values (ENU, m/s) and its log rate (Hz): in OFFBOARD, on each axis the raw
    setpoint gives a velocity and no position (module docstring). None where either topic is
    missing, or the controller's setpoint is logged no faster than the raw one."""
    position = next(
        (c for f in POSITION_FIELDS if (c := _fields(data, SETPOINT, f)) is not None), None
    )
    controller = _fields(data, *CONTROLLER)
    if position is None or controller is None or _rate(controller[0]) <= 1.2 * _rate(t_cmd):
        return None
    velocity_only = np.isfinite(cmd_ned) & ~np.isfinite(position[1])  # per NED axis
    since = sampled_from(t_cmd)
    ned = np.column_stack([state_at(since, velocity_only[:, i], t, before=False) for i in range(3)])
    where = ned[:, [1, 0, 2]] & offboard[:, None]  # ENU: x East, y North, z Up
    values = hold_onto(sampled_from(controller[0]), ned_to_enu(controller[1]), t)
    return where, values, _rate(controller[0])


def _flying(data: dict, t: np.ndarray, name: str, notes: list[str]) -> np.ndarray | None:
    """Armed and not landed at times ``t``; None (every sample) without the topics."""
    mask, missing = np.ones(len(t), dtype=bool), []
    status = _fields(data, "vehicle_status", ("arming_state",))
    if status is None:
        missing.append("vehicle_status")
    else:
        armed = status[1][:, 0] == ARMED_STATE
        mask &= state_at(status[0], armed, t, before=False)
    land = _fields(data, "vehicle_land_detected", ("landed",))
    if land is None:
        missing.append("vehicle_land_detected")
    else:
        mask &= ~state_at(land[0], land[1][:, 0] != 0, t, before=True)
    if len(missing) == 2:
        notes.append(f"{name}: no vehicle_status, vehicle_land_detected: every sample used")
        return None
    if missing:
        notes.append(f"{name}: no {missing[0]}: armed / airborne from the other topic only")
    return mask


def _rate(t: np.ndarray) -> float:
    return float(1.0 / np.median(np.diff(t))) if len(t) > 1 else float("nan")


def _fields(
    data: dict, topic: str, fields: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray] | None:
    d = data.get(topic)
    if d is None or not all(f in d.data for f in fields) or len(d.data["timestamp"]) == 0:
        return None
    t = np.asarray(d.data["timestamp"], float) / 1e6
    values = np.column_stack([np.asarray(d.data[f], float) for f in fields])
    return t, values
