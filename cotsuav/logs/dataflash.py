"""ArduPilot DataFlash (``.bin``) via pymavlink's DFReader: GUIP, PSCN/PSCE/PSCD, SystemID.

* **GUIP** (ArduCopter 4.1 and later): one row per guided setpoint as the autopilot accepted
  it, ``vX vY vZ`` (m/s) in ArduCopter's own frame, North-East-*Up* (a climb of 1.25 m/s
  logs ``vZ`` +1.25 where PSCD logs ``VD`` -1.25): the command, turned to NED, held from row
  to row (zero-order hold) and zero after the vehicle leaves GUIDED (a ``MODE`` record). It
  is a velocity command only where its ``Type`` is one (:data:`GUIDED_VELOCITY`): a
  position target reads zero but is no command (``FlightSeries.commanded``).
* **PSCN / PSCE / PSCD** (position controller, NED, m/s): ``VN/VE/VD``, the measured
  velocity, logged at ~10 Hz in ArduCopter outside SystemID. With GUIP as the command the
  time base is :data:`FINE_DT_S` over the PSC span, the velocity interpolated onto it by a
  cubic spline (it is smooth at that rate), so each setpoint keeps its own time: on PSC's
  10 Hz times a change reads up to 0.1 s late, which z (no dead time to take it in) could not
  absorb. Seed
  2717 of ArduCopter SITL, its log: z's acceleration limit 3.64 m/s^2 for 2.66 on PSC's
  times, 2.69 on the finer ones. Without GUIP, PSC's own times are the time base.
  ``DVN/DVE/DVD`` is the desired velocity *after* the autopilot's jerk-limited shaping: the
  command only when the log has no GUIP (a note says so); ``TVN/TVE/TVD`` (the target) with
  ``command="target"``.
* **SIDS / SIDD** (SystemID mode): when ``SIDS.Ax`` is 18 (input lateral velocity) or 19
  (input longitudinal velocity), ``SIDD.Targ`` is the chirp added to the velocity input along
  the body's lateral / longitudinal axis, rotated by the heading into North-East. Each such
  test becomes its own series (:mod:`.systemid`).

Times are the log's ``TimeUS`` (time since boot, as Mission Planner and MAVExplorer show).
Only armed, airborne samples (``ARM`` / ``EV`` records, :mod:`.dfread`) may form runs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import LogError
from .dfread import DataFlashLog, flying_mask, read_messages
from .series import FlightSeries, end_note, hold_onto, make_series, ned_to_enu, state_at
from .systemid import nearest, sid_series, sid_windows

PSC = ("PSCN", "PSCE", "PSCD")
COMMANDS = ("desired", "target")
#: ArduCopter's GUIDED and GUIDED_NOGPS mode numbers (``MODE.Mode``).
GUIDED_MODES = (4, 20)
#: ``GUIP.Type`` of a velocity setpoint: ArduCopter's guided sub-mode VelAccel, as ArduCopter
#: 4.1 and later (the versions that log GUIP) number it; 2 is a position target (Pos), which
#: a campaign holds between its runs (both read from the SITL logs of V4.7).
GUIDED_VELOCITY = 4
#: Time base (s) of a log whose command is GUIP (module docstring).
FINE_DT_S = 0.02
#: Old layouts the import does not read (ArduCopter 3.x NTUN, 4.0 PSC).
OLD_LAYOUTS = ("NTUN", "PSC")


def read_dataflash(path: str | Path, command: str = "desired") -> list[FlightSeries]:
    """Read a DataFlash log into series (ENU): the PSC flight, then one per SystemID test.

    Parameters
    ----------
    path : str or Path
        The ``.bin`` file.
    command : {"desired", "target"}
        ``desired``: the setpoints asked (GUIP; the shaped ``DV*`` when the log has no GUIP);
        ``target``: ``TV*``, the position controller's target after its shaping.
    """
    name = str(path)
    if command not in COMMANDS:
        raise LogError(f"{name}: --command must be desired or target, got {command!r}")
    log = read_messages(name, (*PSC, *OLD_LAYOUTS, "GUIP", "MODE", "SIDS", "SIDD", "ATT"))
    msgs = log.msgs
    if any(not msgs[m] for m in PSC):
        raise LogError(_missing_psc(name, log))
    t = _column(msgs["PSCN"], "TimeUS", name) / 1e6
    cmd_ned = np.empty((len(t), 3))
    vel_ned = np.empty((len(t), 3))
    prefix = "TV" if command == "target" else "DV"
    for i, m in enumerate(PSC):
        tm = _column(msgs[m], "TimeUS", name) / 1e6
        cmd_ned[:, i] = nearest(tm, _column(msgs[m], f"{prefix}{'NED'[i]}", name), t)
        vel_ned[:, i] = nearest(tm, _column(msgs[m], f"V{'NED'[i]}", name), t)
    notes = _log_notes(name, log, t)
    given = None
    t_psc, vel_psc = t, vel_ned
    if command == "desired" and msgs["GUIP"]:
        # the time base made finer, so the setpoints keep their own times (PSC is 10 Hz)
        t, vel_ned = _finer(t_psc, vel_psc)
        cmd_ned, given = _guided_command(msgs, t, name)
        rate = _rate(_column(msgs["GUIP"], "TimeUS", name) / 1e6)
        notes.append(
            f"ArduPilot: command GUIP vX/vY/vZ (each accepted guided setpoint, ~{rate:.0f} Hz), "
            "held between rows"
        )
    elif command == "desired":
        notes.append(
            f"warning: {name} has no GUIP (guided setpoints): command DVN/DVE/DVD, the "
            "autopilot's jerk-limited shaped desired velocity, not the setpoint asked (the "
            "identified lag leaves that shaping out)"
        )
    else:
        notes.append("ArduPilot: command TVN/TVE/TVD (the controller's target, after shaping)")
    cmd, vel = ned_to_enu(cmd_ned), ned_to_enu(vel_ned)
    sid = sid_windows(msgs, t[-1])
    for t0, t1, _ in sid:
        cmd[(t >= t0) & (t <= t1)] = 0.0  # analysed as SystemID series below
    psc_out = np.ones(len(t_psc), dtype=bool)
    for t0, t1, _ in sid:
        psc_out &= ~((t_psc >= t0) & (t_psc <= t1))
    gaps = np.diff(t_psc)[psc_out[1:] & psc_out[:-1]]  # SystemID logs PSC faster
    rate = 1.0 / np.median(gaps) if len(gaps) else float("nan")
    notes.append(
        f"ArduPilot: velocity VN/VE/VD from PSC* logged at {rate:.0f} Hz; at {rate:.0f} Hz a "
        f"sine gets 8 samples a period up to {2 * math.pi * rate / 8:.1f} rad/s only"
        + ("" if t is t_psc else f"; interpolated onto {1 / FINE_DT_S:.0f} Hz for GUIP's times")
    )
    flying = flying_mask(log.events, t)
    out = [make_series(name, t, cmd, vel, f"{name} (PSC*)", notes, flying, given)]
    for t0, t1, axis_code in sid:
        out.append(sid_series(name, msgs, t_psc, vel_psc, t0, t1, axis_code))
    return out


def _finer(t_psc: np.ndarray, vel_psc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The :data:`FINE_DT_S` time base over PSC's span and the velocity interpolated onto it
    by a cubic spline; NaN (dropped by ``make_series``, a gap the dataset checks see) across a
    gap in PSC of more than three of its median intervals: a log's hole is not filled in.

    Not linearly: a straight line between rows 0.1 s apart passes a sine's fundamental at
    ``sinc^2(omega T / 2)`` of it, 0.987 at 4 rad/s and 0.951 at 7.9 rad/s, a bias in every
    gain the sines measure; the spline's is within 0.1 % up to 7.9 rad/s. PSC times that do
    not increase are kept as they are, for the dataset checks to name."""
    if len(t_psc) < 2 or np.any(np.diff(t_psc) <= 0) or not np.all(np.isfinite(vel_psc)):
        return t_psc, vel_psc
    t = np.arange(t_psc[0], t_psc[-1], FINE_DT_S)
    vel = np.full((len(t), vel_psc.shape[1]), np.nan)
    # one spline per stretch between holes, so a hole's wide interval bends no neighbour
    hole = np.flatnonzero(np.diff(t_psc) > 3 * float(np.median(np.diff(t_psc))))
    for a, b in zip(np.r_[0, hole + 1], np.r_[hole + 1, len(t_psc)], strict=True):
        at = (t >= t_psc[a]) & (t <= t_psc[b - 1])
        if b - a >= 4:
            vel[at] = CubicSpline(t_psc[a:b], vel_psc[a:b], axis=0)(t[at])
        elif b - a >= 2:
            vel[at] = np.column_stack([np.interp(t[at], t_psc[a:b], c) for c in vel_psc[a:b].T])
    return t, vel


def _guided_command(msgs: dict, t: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """GUIP's velocity (NED) held from row to row, zero from each change out of GUIDED; and
    where it is a velocity command (a ``VelAccel`` row in force, in GUIDED)."""
    rows = msgs["GUIP"]
    t_cmd = _column(rows, "TimeUS", name) / 1e6
    # GUIP is North-East-Up (ArduCopter's guided targets are kept so): z turned to NED's down
    v = np.column_stack([_column(rows, f, name) for f in ("vX", "vY", "vZ")]) * [1.0, 1.0, -1.0]
    given = _column(rows, "Type", name) == GUIDED_VELOCITY
    leave = [m.TimeUS / 1e6 for m in msgs["MODE"] if int(m.Mode) not in GUIDED_MODES]
    if leave:
        t_cmd = np.concatenate([t_cmd, leave])
        v = np.vstack([v, np.zeros((len(leave), 3))])
        given = np.concatenate([given, np.zeros(len(leave), bool)])
        order = np.argsort(t_cmd, kind="stable")
        t_cmd, v, given = t_cmd[order], v[order], given[order]
    return hold_onto(t_cmd, v, t), state_at(t_cmd, given, t, before=False)


def _log_notes(name: str, log: DataFlashLog, t: np.ndarray) -> list[str]:
    notes = [f"ArduPilot firmware: {log.firmware or 'not named in the log'}"]
    if log.skipped_bytes:
        notes.append(f"{name}: skipped {log.skipped_bytes} corrupt bytes")
    if not log.events:
        notes.append(f"{name}: no ARM / EV records: every sample taken as armed and airborne")
    flying = flying_mask(log.events, t)
    still_flying = flying is not None and bool(flying[-1])
    # ArduPilot often leaves an incomplete message at the end of a whole log: only a log
    # that stops in flight (or one without flight records) is taken as cut short.
    cut = end_note(name, float(t[-1]), still_flying, log.cut_bytes)
    if not still_flying and flying is not None:
        cut = None
    if cut:
        notes.append(cut)
    return notes


def _missing_psc(name: str, log: DataFlashLog) -> str:
    fw = log.firmware or "the firmware (not named in the log)"
    old = [m for m in OLD_LAYOUTS if log.msgs[m]]
    has = f"; it logs {'/'.join(old)} (the older layout, not read)" if old else ""
    return (
        f"{name}: {fw} logs no PSCN/PSCE/PSCD{has}: the import needs PSCN/PSCE/PSCD with "
        "VN/VE/VD (measured) and DVN/DVE/DVD, or GUIP vX/vY/vZ, as the command "
        "(ArduCopter 4.1 and later)"
    )


def _rate(t: np.ndarray) -> float:
    return float(1.0 / np.median(np.diff(t))) if len(t) > 1 else float("nan")


def _column(msgs: list, field: str, name: str) -> np.ndarray:
    try:
        return np.array([float(getattr(m, field)) for m in msgs])
    except AttributeError:
        kind = msgs[0].get_type() if msgs else "?"
        raise LogError(f"{name}: message {kind} has no field {field}") from None
