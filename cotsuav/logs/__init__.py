"""Flight-log import: PX4 ULog, ArduPilot DataFlash, wide CSV -> the dataset schema.

``import_log(path)`` reads the commanded and measured velocity (NED logs converted to ENU),
cuts the armed, airborne part into sine, step and pulse runs detected from the command
(:mod:`.segmentation`), keeps the runs that pass the dataset checks, and returns them with
notes on what was read and skipped (times in notes: the log's, since boot). A truncated or
partly corrupt log is not an error: a note says so and the intact part is used.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ..dataset import runs_to_frame, validate_dataset
from ..errors import DataError, LogError
from .segmentation import segment
from .series import FlightSeries

FORMATS = {".ulg": "ulog", ".bin": "dataflash", ".csv": "csv"}
FRAMES = ("enu", "ned")
COMMANDS = ("desired", "target")


@dataclass
class LogImport:
    """The imported dataset table and notes for the user."""

    frame: pd.DataFrame
    notes: list[str] = field(default_factory=list)


def read_series(
    path: str | Path, frame: str = "enu", command: str = "desired"
) -> list[FlightSeries]:
    """The flight series in a log, by its suffix (``.ulg``, ``.bin``, ``.csv``)."""
    path = Path(path)
    check_options(path, frame, command)
    kind = FORMATS.get(path.suffix.lower())
    if kind is None:
        raise LogError(f"{path}: unknown log type '{path.suffix}' (use .ulg, .bin or .csv)")
    if not path.exists():
        raise LogError(f"{path}: file not found")
    if kind == "ulog":
        from .ulog import read_ulog

        out = [read_ulog(path)]
    elif kind == "dataflash":
        from .dataflash import read_dataflash

        out = read_dataflash(path, command=command)
    else:
        from .csvlog import read_wide_csv

        out = [read_wide_csv(path, frame=frame)]
    ignored = []
    if frame != "enu" and kind != "csv":
        ignored.append(f"--frame {frame} ignored: it is for CSV logs (ULog and DataFlash are NED)")
    if command != "desired" and kind != "dataflash":
        ignored.append(f"--command {command} ignored: it is for DataFlash logs")
    out[0].notes[:0] = ignored
    return out


def check_options(path: Path, frame: str, command: str) -> None:
    """Refuse an unknown ``frame`` or ``command`` whatever the log's format."""
    if frame not in FRAMES:
        raise LogError(f"{path}: --frame must be enu or ned, got {frame!r}")
    if command not in COMMANDS:
        raise LogError(f"{path}: --command must be desired or target, got {command!r}")


def import_log(path: str | Path, frame: str = "enu", command: str = "desired") -> LogImport:
    """Import a flight log as a dataset table (see module docstring).

    Parameters
    ----------
    path : str or Path
        ``.ulg`` (PX4), ``.bin`` (ArduPilot) or ``.csv`` (wide: ``t, cmd_vx, cmd_vy, cmd_vz,
        vx, vy, vz``).
    frame : {"enu", "ned"}
        Frame of a CSV log (ULog and DataFlash are NED by definition).
    command : {"desired", "target"}
        DataFlash only: ``desired``, the setpoints asked (GUIP; the shaped ``DV*`` when the
        log has none, with a warning), or ``target`` (``TV*``, after ArduPilot's shaping).

    Raises
    ------
    LogError
        An unknown ``frame`` / ``command``, a log that is unreadable, lacks the needed topics /
        fields (named), or holds no run.
    """
    notes: list[str] = []
    runs = []
    for series in read_series(path, frame=frame, command=command):
        notes += series.notes
        found, why = segment(series, first=len(runs))
        notes += why
        if not found:
            notes.append(f"{series.source}: no sine or step run found")
        runs += _checked(found, str(path), notes)
    # a shared amplitude / frequency may move a run across a check's edge: checked again
    runs = _checked(harmonise(runs), str(path), notes)
    if not runs:
        raise LogError(
            f"{path}: no sine or step runs found in the commanded velocity "
            f"({'; '.join(notes[-2:]) or 'no command above 0.05 m/s'})"
        )
    return LogImport(validate_dataset(runs_to_frame(runs), str(path)), notes)


def _checked(runs: list, name: str, notes: list[str]) -> list:
    """The runs that pass the dataset checks; a note for each one that does not."""
    kept = []
    for r in runs:
        try:
            validate_dataset(runs_to_frame([r]), name)
        except DataError as exc:
            notes.append(f"skipped {exc}")
            continue
        kept.append(r)
    return kept


#: Sine amplitudes within 2 % and frequencies within 1 % of each other are one value: the
#: identification groups runs by amplitude and compares them by frequency.
AMPLITUDE_TOL, OMEGA_TOL = 0.02, 0.01


def harmonise(runs: list) -> list:
    """Give runs of one kind and nearly equal amplitude (and sines of nearly equal frequency)
    on one axis one shared value: the cluster's median, to 4 significant digits.

    Sines and steps are clustered apart: a step's height is the command's own change, a
    sine's amplitude a fit, and a 0.8 m/s sine fitted at 0.8007 moved a 0.8 m/s step beside
    it to 0.8004 when they were one cluster."""
    out = list(runs)
    for axis in "xyz":
        for key, tol, kinds in (
            ("amplitude", AMPLITUDE_TOL, ("sine",)),
            ("amplitude", AMPLITUDE_TOL, ("step",)),
            ("omega", OMEGA_TOL, ("sine",)),
        ):
            idx = [i for i, r in enumerate(out) if r.axis == axis and r.kind in kinds]
            for cluster in _clusters([getattr(out[i], key) for i in idx], tol):
                value = float(f"{np.median([getattr(out[idx[j]], key) for j in cluster]):.4g}")
                for j in cluster:
                    out[idx[j]] = replace(out[idx[j]], **{key: value})
    return out


def _clusters(values: list[float], tol: float) -> list[list[int]]:
    order = np.argsort(values)
    groups: list[list[int]] = []
    for i in order:
        if groups and values[i] <= values[groups[-1][0]] * (1 + tol):
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
    return groups


__all__ = [
    "harmonise",
    "FORMATS",
    "FlightSeries",
    "LogImport",
    "import_log",
    "read_series",
    "segment",
]
