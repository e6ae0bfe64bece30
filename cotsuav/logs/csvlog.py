"""Wide CSV flight log: ``t, cmd_vx, cmd_vy, cmd_vz, vx, vy, vz`` (s, m/s), one row a sample.

The frame is ENU (cotsuav's) unless told ``ned`` (then x North, y East, z Down).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import LogError
from .series import FlightSeries, make_series, ned_to_enu

COLUMNS = ("t", "cmd_vx", "cmd_vy", "cmd_vz", "vx", "vy", "vz")


def read_wide_csv(path: str | Path, frame: str = "enu") -> FlightSeries:
    """Read a wide CSV log into a :class:`FlightSeries` (ENU)."""
    name = str(path)
    if frame not in ("enu", "ned"):
        raise LogError(f"{name}: frame must be enu or ned, got {frame!r}")
    try:
        df = pd.read_csv(path)
    except FileNotFoundError:
        raise LogError(f"{name}: file not found") from None
    except pd.errors.EmptyDataError:
        raise LogError(f"{name}: file is empty") from None
    except Exception as exc:  # pandas parse errors vary by version
        raise LogError(f"{name}: cannot be read ({type(exc).__name__}: {exc})") from None
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise LogError(
            f"{name}: missing column(s) {', '.join(missing)} (wide CSV needs {', '.join(COLUMNS)})"
        )
    try:
        arr = df.loc[:, list(COLUMNS)].apply(pd.to_numeric, errors="raise").to_numpy(float)
    except (ValueError, TypeError):
        raise LogError(f"{name}: non-numeric values in {', '.join(COLUMNS)}") from None
    cmd, vel = arr[:, 1:4], arr[:, 4:7]
    if frame == "ned":
        cmd, vel = ned_to_enu(cmd), ned_to_enu(vel)
    if not np.all(np.isfinite(arr[:, 0])):
        raise LogError(f"{name}: non-finite t")
    return make_series(name, arr[:, 0], cmd, vel, name, [f"wide CSV ({frame.upper()})"])
