"""Cut a flight's commanded velocity into the dataset's runs: steps, pulses and sines.

Rules (SI units, the thresholds are module constants). Only armed, airborne stretches
(``FlightSeries.flying``) are cut; each is cut on its own, per axis:

* a **level** is a stretch of at least ``MIN_STEP_S`` where the command is constant (within
  1 % or 1 mm/s), or at rest (``|cmd| <= QUIET_MPS``);
* a **step** is a jump from one level to the next (within ``JUMP_S``): from rest, or from a
  non-zero velocity ``v0`` to ``v1`` (amplitude ``|v1 - v0|``); its run starts up to
  ``PRE_STEP_S`` before the jump and ends with the new level (at most ``MAX_LEVEL_S``), or
  where the velocity command ends (``FlightSeries.commanded``: a position hold reads as a
  zero command but is none, so no step or pulse ends in one);
* a step from a moving start ``v0`` that the vehicle had not settled on (its velocity short
  of ``v0`` by more than ``SETTLED_FRACTION`` of the step into it or of the step out of it,
  the smaller), or that ``v0`` was held
  less than ``STAIR_LEVEL_S`` before, is joined to the run of that step: one run
  ``0 -> v0 -> v1`` (``x-step-v0-then-v1``), as a campaign flies out and
  back (and so on, while the vehicle is not settled);
* a **pulse** is a step from rest and its release back to rest (``0 -> A -> 0``): one run,
  amplitude ``|A|``, ending up to the release plateau's length after the release; one that the
  dataset checks refuse is cut at its release instead (a plain step);
* stretches where another axis moves too (more than 20 % of the time) are not single-axis
  experiments and are skipped; another axis moves where its command exceeds a share of the
  stretch's own size (a step's height, a sine stretch's peak; ``OTHER_AXIS_SHARE`` for the
  other horizontal axis, ``VERTICAL_SHARE`` between z and x or y), and at least
  ``QUIET_MPS``: smaller, it is a correction (the off-axis hold of an autopilot campaign's
  runs, up to 0.5 m/s, 0.17 m/s typical on PX4 SIH: a whole z campaign's log lost every run
  to the rule of ``QUIET_MPS`` alone);
* a **sine** is a series of whole cycles between upward zero crossings (interpolated) whose
  periods agree within ``PERIOD_TOL`` and peaks within ``AMP_TOL``, at least ``MIN_PERIODS``
  of them; its frequency is refined by least squares on ``[sin, cos, 1]`` and its amplitude
  is that fit's. A chirp (a sweep) is thus cut into short runs of nearly constant frequency;
  a stretch the sine fit explains to worse than ``FIT_TOL`` is skipped.

Times in notes are the log's own (time since boot for ULog and DataFlash).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..dataset import START_WINDOW_S, Run, check_run
from ..errors import DataError
from .series import AXES, QUIET_MPS, FlightSeries, make_run
from .sines import find_sines

GAP_S = 1.0
MIN_STEP_S = 1.0
PRE_STEP_S = 1.0
JUMP_S = 2.0
MAX_LEVEL_S = 10.0
#: Another axis moves where its command exceeds this share of the stretch's own size: the
#: other horizontal axis at half of it (a horizontal acceleration limit is a vector's, and a
#: diagonal gives each axis 1/sqrt(2) of it), z beside x or y, or x or y beside z, at all of
#: it (their limits are apart, and only a tilt of comparable size couples them).
OTHER_AXIS_SHARE = 0.5
VERTICAL_SHARE = 1.0
#: A step from a moving start ``v0`` counts as from a settled one where the mean velocity over
#: the ``START_WINDOW_S`` before it is within this share of the step into ``v0`` from ``v0``;
#: otherwise it is joined to the run of that step (one run, as a campaign flies it).
SETTLED_FRACTION = 0.15
#: A level held less than this (s) between two jumps is a stair of one run, not a step's
#: level: scored alone its run is all transient (PX4 SIH's z staircase, 1.375 m/s for 1.2 s
#: on the way to 2.5: 22 % against 7 % for the campaign's run that holds it).
STAIR_LEVEL_S = 2.0

Found = list[tuple[float, Run]]


def segment(series: FlightSeries, first: int = 0) -> tuple[list[Run], list[str]]:
    """Runs found in ``series`` (numbered from ``first``) and notes on what was skipped."""
    found: Found = []
    notes: list[str] = []
    fly = np.ones(len(series.t), bool) if series.flying is None else series.flying
    for a, b in _intervals(~fly):
        if (np.abs(series.cmd[a:b]) > QUIET_MPS).any():
            notes.append(
                f"t={series.t[a]:.1f}-{series.t[min(b, len(fly) - 1)]:.1f} s: a command while "
                "disarmed or on the ground; not used"
            )
    for a, b in _intervals(fly):
        if b - a >= 3:
            runs, why = _segment_flight(_part(series, a, b))
            found += runs
            notes += why
    found.sort(key=lambda item: item[0])
    return [replace(r, run=f"{r.run}-{first + i:03d}") for i, (_, r) in enumerate(found)], notes


def _part(s: FlightSeries, a: int, b: int) -> FlightSeries:
    given = None if s.commanded is None else s.commanded[a:b]
    return FlightSeries(s.t[a:b], s.cmd[a:b], s.vel[a:b], s.source, [], None, given)


def _segment_flight(s: FlightSeries) -> tuple[Found, list[str]]:
    active = np.abs(s.cmd) > QUIET_MPS
    found: Found = []
    notes: list[str] = []
    for axis in range(3):
        steps, used, why = _steps(s, axis)
        found += steps
        notes += why
        engaged = _near_any(s.t, active[:, axis], GAP_S / 2)
        corrections = 0
        for i0, i1 in _intervals(engaged):
            size = float(np.max(np.abs(s.cmd[i0:i1, axis])))
            if _others_move(s, axis, i0, i1, size):
                beside = float(np.max(np.abs(np.delete(s.cmd[i0:i1], axis, axis=1))))
                if beside > size / OTHER_AXIS_SHARE:  # a correction beside another's run
                    corrections += 1
                else:
                    notes.append(_multi_axis(s, axis, i0, i1))
                continue
            for j0, j1 in _intervals(~used[i0:i1]):
                # from one sample earlier: a sine's first upward crossing starts at rest
                runs, why = find_sines(s, axis, max(i0, i0 + j0 - 1), i0 + j1)
                found += runs
                notes += why
        if corrections:  # one note, not one per stretch: an autopilot campaign has dozens
            notes.append(
                f"{corrections} stretch(es) of {AXES[axis]} commands beside a larger move of "
                "another axis (corrections, e.g. a campaign's off-axis hold); not used"
            )
    return found, notes


def _others_move(s: FlightSeries, axis: int, a: int, b: int, size: float) -> bool:
    """Whether another axis moves in ``[a, b)`` for more than 20 % of it, beside a stretch of
    ``size`` (m/s) on ``axis`` (module docstring)."""
    share = np.full(3, VERTICAL_SHARE)
    if axis != 2:
        share[:2] = OTHER_AXIS_SHARE  # the other horizontal axis
    floor = np.maximum(QUIET_MPS, share * size)
    moving = np.abs(s.cmd[a:b]) > floor
    moving[:, axis] = False
    return bool(moving.any(axis=1).mean() > 0.2)


def _multi_axis(s: FlightSeries, axis: int, i0: int, i1: int) -> str:
    return (
        f"t={s.t[i0]:.1f}-{s.t[i1 - 1]:.1f} s: {AXES[axis]} moves with another axis; "
        "not a single-axis experiment, skipped"
    )


def _steps(s: FlightSeries, axis: int) -> tuple[Found, np.ndarray, list[str]]:
    """Steps and pulses on ``axis``; the samples they and the non-zero levels take."""
    t, u = s.t, s.cmd[:, axis]
    levels = _levels(t, u)
    used = np.zeros(len(t), dtype=bool)
    for a, b, v in levels:
        used[a:b] |= v != 0.0
    runs: Found = []
    notes: list[str] = []
    pulse_ends: set[int] = set()
    given = np.ones(len(t), bool) if s.commanded is None else s.commanded
    # the last run appended: its level, first sample, the height of the step into that level
    # and its name
    last: tuple[int, int, float, str] | None = None
    for i, (a1, b1, v1) in enumerate(levels):
        if not given[a1]:  # into a hold (or another mode): no command, no step
            continue
        # a level that runs on into a hold ends where the command does
        b1 = a1 + int(np.argmin(given[a1:b1])) if not given[a1:b1].all() else b1
        prev = levels[i - 1] if i > 0 else None
        if prev is None or t[a1] - t[prev[1] - 1] > JUMP_S or prev[2] == v1:
            if v1 != 0.0:
                notes.append(
                    f"t={t[a1]:.1f} s: {AXES[axis]} level {v1:.3g} m/s not reached by a jump "
                    "from a level; skipped"
                )
            continue
        if i in pulse_ends:
            continue
        a0, _, v0 = prev
        k = max(a0, int(np.searchsorted(t, t[a1] - PRE_STEP_S, side="left")))
        end = _capped(t, a1, b1, v1 == 0.0)
        nxt = levels[i + 1] if i + 1 < len(levels) else None
        run = None
        if (
            v0 == 0.0
            and nxt is not None
            and nxt[2] == 0.0
            and given[nxt[0]]
            and t[nxt[0]] - t[b1 - 1] <= JUMP_S
        ):
            stop = int(np.searchsorted(t, t[nxt[0]] + (t[b1 - 1] - t[a1]), side="right"))
            stop = min(stop, _capped(t, nxt[0], nxt[1], True))
            run = _step_run(s, axis, k, stop, v0, v1, "pulse")
            try:
                check_run(run, s.source)
                pulse_ends.add(i + 1)
            except DataError as exc:
                notes.append(f"{exc}: pulse cut at its release (a step)")
                run = None
        joined = None
        if run is None and last is not None and last[0] == i - 1 and v0 != 0.0:
            joined = _joined(s, axis, last, a0, a1, end, v0, v1)
            if joined is not None:
                run, k = joined, last[1]
        if run is None:
            run = _step_run(s, axis, k, end, v0, v1, "step")
        height = max(abs(v1 - v0), last[2] if joined is not None else 0.0)  # type: ignore[index]
        if _others_move(s, axis, k, k + len(run.t), height):
            notes.append(_multi_axis(s, axis, k, k + len(run.t)))
            last = None
            continue
        used[k : k + len(run.t)] = True
        if joined is not None:
            runs[-1] = (t[k], run)
            last = (i, k, abs(v1 - v0), run.run)  # the step into this level, for the next
        else:
            runs.append((t[k], run))
            step = run.run.startswith(f"{AXES[axis]}-step-")  # a pulse is not joined to
            last = (i, k, abs(v1 - v0), run.run) if step else None
    return runs, used, notes


def _joined(
    s: FlightSeries,
    axis: int,
    last: tuple[int, int, float, str],
    a0: int,
    a1: int,
    end: int,
    v0: float,
    v1: float,
) -> Run | None:
    """The run before and the step at ``a1`` (``v0 -> v1``, ``v0`` from ``a0``) as one run,
    where the vehicle had not settled on ``v0`` before it (:data:`SETTLED_FRACTION` of the
    smaller of the step into ``v0`` and ``v0 -> v1``) or ``v0``
    lasted less than :data:`STAIR_LEVEL_S`; else None.

    Taken alone from its unsettled start, a step is scored against a model that starts settled
    on ``v0``: on ArduCopter SITL behind a 2.2 m/s^3 jerk limit, a 4.5 m/s step at 3.66 m/s
    when reversed validated at 27 % MAPD. Joined, the model flies the first step too (as the
    campaign's own out-and-back run has it), and the reversal starts where it got to."""
    _, k, height, name = last
    before = (s.t >= s.t[a1] - START_WINDOW_S) & (s.t < s.t[a1])
    if not before.any():
        return None
    level = float(np.mean(s.vel[before, axis]))
    stair = s.t[a1] - s.t[a0] < STAIR_LEVEL_S
    # Settled for both steps: the one into v0 and the one scored from it, whose MAPD the
    # shortfall enters at its own scale (ArduCopter SITL, its log: a 1.5 m/s release from
    # -1.12 m/s after a 4 m/s reversal into -1.5, alone at 33 %).
    if abs(level - v0) <= SETTLED_FRACTION * min(height, abs(v1 - v0)) and not stair:
        return None
    rid = f"{name}-then-{v1:.3g}"  # x-step-4.5-then--4.5 (-then-0 where it goes on)
    u = s.cmd[k:end, axis]
    size = float(np.max(np.abs(u - u[0])))  # a staircase's, as a campaign sizes it
    run = make_run(s, axis, k, end, "step", size, float("nan"), rid)
    try:
        check_run(run, s.source)
    except DataError:
        return None
    return run


def _capped(t: np.ndarray, a: int, b: int, rest: bool) -> int:
    """The end of a run into level ``[a, b)``: at most ``MAX_LEVEL_S`` of it, and a rest
    leaves its last ``GAP_S / 2`` to what follows (a sine starts at rest)."""
    stop = min(b, int(np.searchsorted(t, t[a] + MAX_LEVEL_S, side="right")))
    if rest:
        stop = min(stop, int(np.searchsorted(t, t[b - 1] - GAP_S / 2, side="right")))
    return max(stop, a + 1)


def _step_run(s: FlightSeries, axis: int, a: int, b: int, v0: float, v1: float, kind: str) -> Run:
    if kind == "pulse":
        rid = f"{AXES[axis]}-pulse-{v1:.3g}"
    elif v0 == 0.0:
        rid = f"{AXES[axis]}-step-{v1:.3g}"
    else:
        rid = f"{AXES[axis]}-step-{v0:.3g}-to-{v1:.3g}"
    return make_run(s, axis, a, b, "step", abs(v1 - v0), float("nan"), rid)


def _levels(t: np.ndarray, u: np.ndarray) -> list[tuple[int, int, float]]:
    """``[start, stop)`` stretches of at least ``MIN_STEP_S`` at one command value (0.0 for
    rest), in time order."""
    out = []
    k, n = 0, len(u)
    while k < n:
        m = k + 1
        if abs(u[k]) <= QUIET_MPS:
            while m < n and abs(u[m]) <= QUIET_MPS:
                m += 1
            value = 0.0
        else:
            tol = max(1e-3, 0.01 * abs(u[k]))
            while m < n and abs(u[m] - u[k]) <= tol:
                m += 1
            value = float(np.median(u[k:m]))
        if t[m - 1] - t[k] >= MIN_STEP_S:
            out.append((k, m, value))
        k = m
    return out


def _near_any(t: np.ndarray, mask: np.ndarray, half: float) -> np.ndarray:
    """True where some ``mask`` sample lies within ``half`` seconds."""
    cs = np.concatenate([[0], np.cumsum(mask)])
    lo = np.searchsorted(t, t - half, side="left")
    hi = np.searchsorted(t, t + half, side="right")
    return (cs[hi] - cs[lo]) > 0


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges where ``mask`` is True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))
