"""PX4 ULog (``.ulg``) via pyulog: commanded and measured velocity.

* commanded: ``trajectory_setpoint.velocity[0..2]``, or in older logs
  ``vehicle_local_position_setpoint.vx/vy/vz`` (NED, m/s; NaN where PX4 did not use a
  velocity setpoint, read as no command);
* measured: ``vehicle_local_position.vx/vy/vz`` (NED, m/s), whose time stamps are the time
  base; the command is held from its last update (zero-order hold).

Time stamps are the log's ``timestamp`` (us since boot).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LogError
from .series import FlightSeries, hold_onto, make_series, ned_to_enu

MEASURED = ("vehicle_local_position", ("vx", "vy", "vz"))
COMMANDED = (
    ("trajectory_setpoint", ("velocity[0]", "velocity[1]", "velocity[2]")),
    ("vehicle_local_position_setpoint", ("vx", "vy", "vz")),
)


def read_ulog(path: str | Path) -> FlightSeries:
    """Read a ULog file into a :class:`FlightSeries` (ENU)."""
    from pyulog import ULog

    name = str(path)
    topics = [MEASURED[0]] + [c[0] for c in COMMANDED]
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
    commanded, used = None, None
    for topic, fields in COMMANDED:
        commanded = _fields(data, topic, fields)
        if commanded is not None:
            used = topic
            break
    if commanded is None:
        wanted = " or ".join(f"{t} ({', '.join(f)})" for t, f in COMMANDED)
        raise LogError(f"{name}: no commanded velocity: needs topic {wanted}")
    t_meas, vel_ned = measured
    t_cmd, cmd_ned = commanded
    cmd = hold_onto(t_cmd, ned_to_enu(cmd_ned), t_meas)
    rate = 1.0 / np.median(np.diff(t_meas)) if len(t_meas) > 1 else float("nan")
    notes = [f"PX4 ULog: command from {used}, velocity from {MEASURED[0]} at {rate:.0f} Hz"]
    return make_series(name, t_meas, cmd, ned_to_enu(vel_ned), f"{name} ({used})", notes)


def _fields(
    data: dict, topic: str, fields: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray] | None:
    d = data.get(topic)
    if d is None or not all(f in d.data for f in fields) or len(d.data["timestamp"]) == 0:
        return None
    t = np.asarray(d.data["timestamp"], float) / 1e6
    values = np.column_stack([np.asarray(d.data[f], float) for f in fields])
    return t, values
