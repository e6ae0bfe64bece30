"""The dataset contract: a tidy table of experiment runs, CSV or Parquet.

One row per sample. Columns (SI units):

========== ======== ==========================================================
column     unit     meaning
========== ======== ==========================================================
run        --       run id (string or integer), unique per experiment run
kind       --       ``sine`` or ``step``
axis       --       ``x`` (East), ``y`` (North) or ``z`` (Up), ENU world frame
amplitude  m/s      sine amplitude or step height of the command
omega      rad/s    sine frequency; empty (NaN) for steps
t          s        time from the start of the run, strictly increasing
cmd        m/s      commanded velocity on ``axis``
vel        m/s      measured velocity on ``axis``
========== ======== ==========================================================

Any program can write such a file; :func:`read_dataset` checks it at the
boundary and raises :class:`~cotsuav.errors.DataError` with a one-line message
naming the file, the run and the problem. ``read_dataset(path, strict=False)`` sets the bad
runs aside instead: it returns the good ones, with ``df.attrs["skipped_runs"]`` the list of
``(run id, reason)`` of those left out, and raises only on a problem of the whole file (no
rows, missing or non-numeric columns, an unknown kind or axis) or when no run is left.

A step run starts at its first command sample (its start level) and steps where the command
first moves half its ``amplitude`` away from it, so a step may start from a non-zero velocity
(``amplitude`` is then the size of the change); a run whose command never moves that far from
its first sample stepped at ``t = 0`` from zero. It may change again later (out and back, or
a pulse back to its start): the velocity must have settled on the last command level.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DataError
from .fileio import write_atomic

COLUMNS = ("run", "kind", "axis", "amplitude", "omega", "t", "cmd", "vel")
KINDS = ("sine", "step")
AXES = ("x", "y", "z")

#: A gap between samples larger than this many median sample periods is refused.
MAX_GAP_PERIODS = 5.0
#: Plausible sample periods (s): outside this range ``t`` is probably not in seconds.
SAMPLE_PERIOD_RANGE_S = (1e-4, 1.0)
#: Larger commands (m/s) are taken as a unit mistake (km/h, cm/s, ...).
MAX_PLAUSIBLE_SPEED_MPS = 50.0
#: A sine run must span at least this many periods of its frequency.
MIN_SINE_PERIODS = 2.0
#: A step run is settled when the std of ``vel`` over the last quarter of its last command
#: level (out and back: or of the level before the reversal) is below this fraction of the
#: step height.
STEP_SETTLED_FRACTION = 0.1
MIN_STEP_SAMPLES = 20


@dataclass(frozen=True)
class Run:
    """One experiment run: its metadata and its samples as numpy arrays."""

    run: str
    kind: str
    axis: str
    amplitude: float
    omega: float
    t: np.ndarray
    cmd: np.ndarray
    vel: np.ndarray

    @property
    def dt(self) -> float:
        """Median sample period (s)."""
        return float(np.median(np.diff(self.t)))


def read_dataset(path: str | os.PathLike[str], strict: bool = True) -> pd.DataFrame:
    """Read and validate a dataset file (``.csv`` or ``.parquet``).

    Parameters
    ----------
    path : path-like
        The file.
    strict : bool
        True: any bad run stops the read. False: bad runs are left out and listed in the
        result's ``attrs["skipped_runs"]`` as ``(run id, reason)`` (see
        :func:`validate_dataset`).

    Raises
    ------
    DataError
        If the file is missing, empty, unreadable or breaks the schema (``strict=False``:
        only a problem of the whole file, or no good run left).
    """
    path = Path(path)
    name = str(path)
    if not path.exists():
        raise DataError(f"{name}: file not found")
    if path.stat().st_size == 0:
        raise DataError(f"{name}: file is empty")
    suffix = path.suffix.lower()
    try:
        if suffix == ".csv":
            df = pd.read_csv(path, dtype={"run": str, "kind": str, "axis": str})
        elif suffix in (".parquet", ".pq"):
            df = pd.read_parquet(path)
        else:
            raise DataError(f"{name}: unknown file type '{suffix}' (use .csv or .parquet)")
    except DataError:
        raise
    except pd.errors.EmptyDataError:
        raise DataError(f"{name}: file is empty") from None
    except Exception as exc:  # pandas/pyarrow parse errors vary by version
        first = (str(exc).strip().splitlines() or [""])[0]
        raise DataError(f"{name}: cannot be read ({type(exc).__name__}: {first})") from None
    return validate_dataset(df, name, strict=strict)


def validate_dataset(df: pd.DataFrame, name: str = "<data>", strict: bool = True) -> pd.DataFrame:
    """Check ``df`` against the schema and return a normalised copy.

    ``run``, ``kind`` and ``axis`` become strings; numeric columns become float. The result's
    ``attrs["skipped_runs"]`` lists ``(run id, reason)`` for each run left out: none when
    ``strict`` (the first bad run raises :class:`DataError`), every bad run otherwise; then
    only a file-level problem, or no good run left, raises.
    """
    if len(df) == 0:
        raise DataError(f"{name}: file has no rows")
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise DataError(f"{name}: missing column(s) {', '.join(missing)}")
    df = df.loc[:, list(COLUMNS)].copy()
    for col in ("run", "kind", "axis"):
        if df[col].isna().any():
            row = int(np.flatnonzero(df[col].isna().to_numpy())[0])
            raise DataError(f"{name}: empty '{col}' at row {row}")
        df[col] = df[col].astype(str).str.strip()
    df["kind"] = df["kind"].str.lower()
    df["axis"] = df["axis"].str.lower()
    for col in ("amplitude", "omega", "t", "cmd", "vel"):
        try:
            df[col] = pd.to_numeric(df[col], errors="raise").astype(float)
        except (ValueError, TypeError):
            raise DataError(f"{name}: column '{col}' is not numeric") from None
    bad_kind = sorted(set(df["kind"]) - set(KINDS))
    if bad_kind:
        raise DataError(f"{name}: unknown kind {bad_kind[0]!r} (expected sine or step)")
    bad_axis = sorted(set(df["axis"]) - set(AXES))
    if bad_axis:
        raise DataError(f"{name}: unknown axis {bad_axis[0]!r} (expected x, y or z)")
    skipped: list[tuple[str, str]] = []
    for run_id, g in df.groupby("run", sort=False):
        try:
            check_run(_run_of(run_id, g, name), name)
        except DataError as exc:
            if strict:
                raise
            prefix = f"{name}: run {str(run_id)!r}: "
            skipped.append((str(run_id), str(exc).removeprefix(prefix)))
    if skipped:
        df = df[~df["run"].isin([run for run, _ in skipped])]
        if len(df) == 0:
            run, reason = skipped[0]
            raise DataError(
                f"{name}: no usable run left ({len(skipped)} set aside; run {run!r}: {reason})"
            )
    df = df.reset_index(drop=True)
    df.attrs["skipped_runs"] = skipped
    return df


def iter_runs(df: pd.DataFrame, validate: bool = False, name: str = "<data>") -> Iterator[Run]:
    """Yield the runs of a dataset in order of first appearance."""
    for run_id, g in df.groupby("run", sort=False):
        run = _run_of(run_id, g, name)
        if validate:
            check_run(run, name)
        yield run


def _run_of(run_id: object, g: pd.DataFrame, name: str) -> Run:
    """The :class:`Run` of one run's rows; its metadata must not change within it."""
    meta = g.iloc[0]
    for col in ("kind", "axis", "amplitude"):
        if g[col].nunique(dropna=False) != 1:
            raise DataError(f"{name}: run {str(run_id)!r}: '{col}' changes within the run")
    return Run(
        run=str(run_id),
        kind=str(meta["kind"]),
        axis=str(meta["axis"]),
        amplitude=float(meta["amplitude"]),
        omega=float(meta["omega"]),
        t=g["t"].to_numpy(dtype=float),
        cmd=g["cmd"].to_numpy(dtype=float),
        vel=g["vel"].to_numpy(dtype=float),
    )


def check_run(r: Run, name: str) -> None:
    """Apply the dataset checks to one run; raise :class:`DataError` naming ``name`` and the run
    (what :func:`read_dataset` applies to every run of a file)."""
    where = f"{name}: run {r.run!r}"
    for col in ("t", "cmd", "vel"):
        arr = getattr(r, col)
        bad = ~np.isfinite(arr)
        if bad.any():
            raise DataError(f"{where}: non-finite {col} (NaN or inf) at sample {int(bad.argmax())}")
    if not np.isfinite(r.amplitude) or r.amplitude <= 0:
        raise DataError(f"{where}: amplitude must be a positive finite number, got {r.amplitude}")
    if len(r.t) < 3:
        raise DataError(f"{where}: too short ({len(r.t)} samples)")
    dts = np.diff(r.t)
    if (dts == 0).any():
        raise DataError(f"{where}: duplicate t at sample {int(np.argmax(dts == 0)) + 1}")
    if (dts < 0).any():
        raise DataError(
            f"{where}: t not sorted (decreases at sample {int(np.argmax(dts < 0)) + 1})"
        )
    dt = float(np.median(dts))
    lo, hi = SAMPLE_PERIOD_RANGE_S
    if not lo <= dt <= hi:
        raise DataError(f"{where}: median sample period {dt:g} s is implausible; is t in seconds?")
    if dts.max() > MAX_GAP_PERIODS * dt:
        k = int(dts.argmax())
        raise DataError(
            f"{where}: gap of {dts[k]:.3g} s at t={r.t[k]:.3f} s "
            f"(more than {MAX_GAP_PERIODS:g} sample periods of {dt:.3g} s)"
        )
    peak = float(np.max(np.abs(r.cmd)))
    if peak > MAX_PLAUSIBLE_SPEED_MPS:
        raise DataError(f"{where}: |cmd| reaches {peak:.3g}, implausible in m/s (wrong units?)")
    if r.kind == "step":  # the step's size: its largest change from the start level
        peak = float(np.max(np.abs(r.cmd - step_start(r.cmd, r.amplitude))))
    if not 0.8 * r.amplitude <= peak <= 1.25 * r.amplitude:
        what = "command peak" if r.kind == "sine" else "command change"
        raise DataError(
            f"{where}: {what} {peak:.3g} m/s does not match amplitude "
            f"{r.amplitude:.3g} m/s (wrong units?)"
        )
    duration = r.t[-1] - r.t[0]
    if r.kind == "sine":
        _check_sine(r, where, duration, dt)
    else:
        _check_step(r, where)


def _check_sine(r: Run, where: str, duration: float, dt: float) -> None:
    if not np.isfinite(r.omega) or r.omega <= 0:
        raise DataError(f"{where}: sine run needs a positive omega (rad/s), got {r.omega}")
    if r.omega > np.pi / dt:
        raise DataError(f"{where}: omega {r.omega:g} rad/s is above the Nyquist rate (Hz given?)")
    need = MIN_SINE_PERIODS * 2 * np.pi / r.omega
    if duration < need:
        raise DataError(
            f"{where}: too short ({duration:.3g} s) for two periods at {r.omega:g} rad/s "
            f"({need:.3g} s)"
        )


def _check_step(r: Run, where: str) -> None:
    onset = step_onset(r.cmd, r.amplitude)
    after = len(r.t) - onset
    if onset < 0 or after < MIN_STEP_SAMPLES:
        raise DataError(f"{where}: too short to contain a settled step")
    # Settled on its last command level (a level starts where the command jumps by half the
    # height or more), or, for an out-and-back step, on the level before its reversal: at a
    # slowly tuned autopilot's acceleration limit the reversal (twice the height) may still be
    # ramping when the run ends, and it is the limiter's best record. A pulse back to its
    # start must settle there (a vehicle still swinging after the release is not a pulse).
    jumps = onset + 1 + np.flatnonzero(np.abs(np.diff(r.cmd[onset:])) >= 0.5 * r.amplitude)
    bounds = [onset, *jumps.tolist(), len(r.t)]
    levels = list(zip(bounds[:-1], bounds[1:], strict=True))
    start = step_start(r.cmd, r.amplitude)
    reversed_ = len(levels) >= 2 and (r.cmd[-1] - start) * (r.cmd[levels[-2][0]] - start) < 0
    for first, end in levels[-2:] if reversed_ else levels[-1:]:
        tail = r.vel[first + (3 * (end - first)) // 4 : end]
        if end - first >= MIN_STEP_SAMPLES and np.std(tail) <= STEP_SETTLED_FRACTION * r.amplitude:
            return
    raise DataError(f"{where}: step has not settled by the end of the run (too short)")


def step_start(cmd: np.ndarray, amplitude: float) -> float:
    """Start level (m/s) of a step run's command: its first sample, or 0 when the command
    never moves half the step height from it (a step taken at ``t = 0`` from zero)."""
    first = float(cmd[0])
    return first if np.any(np.abs(cmd - first) >= 0.5 * amplitude) else 0.0


def step_onset(cmd: np.ndarray, amplitude: float) -> int:
    """Index of the first sample where the command is half the step height away from its
    start level (:func:`step_start`), or -1."""
    hit = np.flatnonzero(np.abs(cmd - step_start(cmd, amplitude)) >= 0.5 * amplitude)
    return int(hit[0]) if hit.size else -1


#: A command sample that moves by this fraction of the step height from the one before is part
#: of a jump (a jump may be spread over a few samples by resampling).
MOVING_FRACTION = 0.05


def step_changes(cmd: np.ndarray, amplitude: float, onset: int) -> list[tuple[int, float]]:
    """The later steps of a step run: ``(index, height)`` of every jump of its command after
    the step at ``onset`` (a reversal, a release), by half the step height or more.

    A jump is a stretch of consecutive samples that each move by :data:`MOVING_FRACTION` of
    the height or more; its index is its first sample, its height the command's change over
    it. A command that moves more slowly (a shaped ramp) has no jumps after its onset.
    """
    moving = np.flatnonzero(np.abs(np.diff(cmd)) >= MOVING_FRACTION * amplitude) + 1
    out: list[tuple[int, float]] = []
    for jump in np.split(moving, np.flatnonzero(np.diff(moving) > 1) + 1):
        if jump.size == 0 or jump[0] <= onset:  # before the step, or the step's own jump
            continue
        height = abs(float(cmd[jump[-1]] - cmd[jump[0] - 1]))
        if height >= 0.5 * amplitude:
            out.append((int(jump[0]), height))
    return out


#: Seconds before a step over which the measured start level is averaged (s).
START_WINDOW_S = 0.5


def step_levels(run: Run, gain: float) -> tuple[int, float, float]:
    """Onset index, measured start level (m/s: the mean velocity over the
    :data:`START_WINDOW_S` before the step) and a model's start level (m/s: ``gain`` times the
    start command) of a step run; what a step's response is taken relative to."""
    start = step_start(run.cmd, run.amplitude)
    onset = max(step_onset(run.cmd, run.amplitude), 0)
    before = run.t >= run.t[onset] - START_WINDOW_S
    before[onset:] = False
    exp_start = float(np.mean(run.vel[before])) if before.any() else 0.0
    if onset == 0 and start != 0.0:
        exp_start = float(run.vel[0])
    return onset, exp_start, gain * start


def write_dataset(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write a dataset atomically as CSV or Parquet, chosen by the file suffix."""
    path = Path(path)
    suffix = path.suffix.lower()
    out = df.loc[:, list(COLUMNS)]
    if suffix == ".csv":
        return write_atomic(path, lambda p: out.to_csv(p, index=False))
    if suffix in (".parquet", ".pq"):
        return write_atomic(path, lambda p: out.to_parquet(p, index=False))
    raise DataError(f"{path}: unknown file type '{suffix}' (use .csv or .parquet)")


def runs_to_frame(runs: list[Run]) -> pd.DataFrame:
    """Assemble :class:`Run` objects into a dataset table."""
    parts = []
    for r in runs:
        n = len(r.t)
        parts.append(
            pd.DataFrame(
                {
                    "run": [r.run] * n,
                    "kind": [r.kind] * n,
                    "axis": [r.axis] * n,
                    "amplitude": np.full(n, r.amplitude),
                    "omega": np.full(n, r.omega),
                    "t": r.t,
                    "cmd": r.cmd,
                    "vel": r.vel,
                }
            )
        )
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=COLUMNS)
