"""ArduPilot DataFlash (``.bin``) via pymavlink's DFReader: PSCN/PSCE/PSCD and SystemID.

* **PSCN / PSCE / PSCD** (position controller, NED): ``DVN/DVE/DVD`` is the desired
  (commanded) velocity, ``TVN/TVE/TVD`` the target after the controller's acceleration and
  jerk shaping, ``VN/VE/VD`` the measured velocity (m/s). ArduCopter logs them at only
  ~10 Hz outside SystemID, which limits the sine frequencies a log can identify (a note
  says so).
* **SIDS / SIDD** (SystemID mode): when ``SIDS.Ax`` is 18 (input lateral velocity) or 19
  (input longitudinal velocity), ``SIDD.Targ`` is the chirp added to the velocity input along
  the body's lateral / longitudinal axis, rotated by the heading into North-East. Each such
  test becomes its own series: the command is ``Targ``, the measured velocity the PSC
  velocity projected on the excitation direction, labelled with the nearest world axis.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np

from ..errors import LogError
from .series import FlightSeries, make_series, ned_to_enu

PSC = ("PSCN", "PSCE", "PSCD")
COMMAND_FIELDS = {"desired": "DV", "target": "TV"}
SID_AXES = {18: "lateral", 19: "longitudinal"}


#: Every DataFlash message starts with these two bytes.
DATAFLASH_MAGIC = bytes([0xA3, 0x95])


def read_dataflash(path: str | Path, command: str = "desired") -> list[FlightSeries]:
    """Read a DataFlash log into series (ENU): the PSC flight, then one per SystemID test.

    Parameters
    ----------
    path : str or Path
        The ``.bin`` file.
    command : {"desired", "target"}
        Use ``DV*`` (what was asked) or ``TV*`` (after ArduPilot's shaping) as the command.
    """
    name = str(path)
    if command not in COMMAND_FIELDS:
        raise LogError(f"{name}: command must be desired or target, got {command!r}")
    msgs = _read(name, (*PSC, "SIDS", "SIDD", "ATT"))
    prefix = COMMAND_FIELDS[command]
    missing = [m for m in PSC if not msgs[m]]
    if missing:
        raise LogError(
            f"{name}: no {', '.join(missing)} messages: needs PSCN/PSCE/PSCD with fields "
            f"{prefix}N/{prefix}E/{prefix}D and VN/VE/VD (position-controlled flight)"
        )
    axes = "NED"
    t = _column(msgs["PSCN"], "TimeUS", name) / 1e6
    cmd_ned = np.empty((len(t), 3))
    vel_ned = np.empty((len(t), 3))
    for i, m in enumerate(PSC):
        tm = _column(msgs[m], "TimeUS", name) / 1e6
        cmd_ned[:, i] = _nearest(tm, _column(msgs[m], f"{prefix}{axes[i]}", name), t)
        vel_ned[:, i] = _nearest(tm, _column(msgs[m], f"V{axes[i]}", name), t)
    cmd, vel = ned_to_enu(cmd_ned), ned_to_enu(vel_ned)
    sid = _sid_windows(msgs, t[-1])
    outside = np.ones(len(t), dtype=bool)
    for t0, t1, _ in sid:
        inside = (t >= t0) & (t <= t1)
        cmd[inside] = 0.0  # analysed as SystemID series below
        outside &= ~inside
    gaps = np.diff(t)[outside[1:] & outside[:-1]]
    rate = 1.0 / np.median(gaps) if len(gaps) else float("nan")
    notes = [
        f"ArduPilot: command {prefix}N/{prefix}E/{prefix}D, velocity VN/VE/VD from PSC* logged at "
        f"{rate:.0f} Hz; at {rate:.0f} Hz a sine gets 8 samples a period up to "
        f"{2 * math.pi * rate / 8:.1f} rad/s only"
    ]
    out = [make_series(name, t, cmd, vel, f"{name} (PSC*)", notes)]
    for t0, t1, axis_code in sid:
        out.append(_sid_series(name, msgs, t, vel_ned, t0, t1, axis_code))
    return out


def _read(name: str, types: tuple[str, ...]) -> dict[str, list]:
    from pymavlink import DFReader

    path = Path(name)
    if not path.exists():
        raise LogError(f"{name}: file not found")
    if path.stat().st_size == 0:
        raise LogError(f"{name}: file is empty")
    with path.open("rb") as fh:
        if fh.read(2) != DATAFLASH_MAGIC:
            raise LogError(
                f"{name}: not a DataFlash log (no 0xA3 0x95 message header at the start)"
            )
    out: dict[str, list] = {k: [] for k in types}
    try:
        # DFReader prints a line per corrupt byte on stdout; the user gets one error instead.
        with contextlib.redirect_stdout(io.StringIO()):
            log = DFReader.DFReader_binary(name, zero_time_base=False)
            while (m := log.recv_match(type=list(types))) is not None:
                out[m.get_type()].append(m)
    except Exception as exc:  # DFReader raises several types on a corrupt file
        raise LogError(
            f"{name}: not a readable DataFlash log ({type(exc).__name__}: {exc})"
        ) from None
    return out


def _column(msgs: list, field: str, name: str) -> np.ndarray:
    try:
        return np.array([float(getattr(m, field)) for m in msgs])
    except AttributeError:
        kind = msgs[0].get_type() if msgs else "?"
        raise LogError(f"{name}: message {kind} has no field {field}") from None


def _nearest(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values of ``v_src`` at the source samples nearest to ``t``."""
    i = np.clip(np.searchsorted(t_src, t), 1, len(t_src) - 1) if len(t_src) > 1 else None
    if i is None:
        return np.full(len(t), v_src[0])
    left_closer = (t - t_src[i - 1]) <= (t_src[i] - t)
    return v_src[np.where(left_closer, i - 1, i)]


def _sid_windows(msgs: dict, t_end: float) -> list[tuple[float, float, int]]:
    """(start, end, SID_AXIS) of every SystemID test on a velocity input axis."""
    if not msgs["SIDS"] or not msgs["SIDD"]:
        return []
    starts = [(float(m.TimeUS) / 1e6, int(m.Ax)) for m in msgs["SIDS"]]
    t_sidd = np.array([float(m.TimeUS) / 1e6 for m in msgs["SIDD"]])
    out = []
    for k, (t0, axis) in enumerate(starts):
        t_next = starts[k + 1][0] if k + 1 < len(starts) else t_end + 1.0
        inside = t_sidd[(t_sidd >= t0) & (t_sidd < t_next)]
        if axis in SID_AXES and len(inside) > 2:
            out.append((float(inside[0]), float(inside[-1]), axis))
    return out


def _sid_series(name, msgs, t_psc, vel_ned, t0, t1, axis_code) -> FlightSeries:
    sidd = [m for m in msgs["SIDD"] if t0 <= float(m.TimeUS) / 1e6 <= t1]
    t = np.array([float(m.TimeUS) / 1e6 for m in sidd])
    targ = np.array([float(m.Targ) for m in sidd])
    freq = np.array([float(m.F) for m in sidd])
    if msgs["ATT"]:
        t_att = np.array([float(m.TimeUS) / 1e6 for m in msgs["ATT"]])
        yaw_deg = _nearest(t_att, np.array([float(m.Yaw) for m in msgs["ATT"]]), t[:1])[0]
    else:
        yaw_deg = 0.0
    psi = math.radians(yaw_deg)
    # Body forward (x) / right (y) rotated by the heading into North, East.
    if axis_code == 19:
        d_ne = np.array([math.cos(psi), math.sin(psi)])
    else:
        d_ne = np.array([-math.sin(psi), math.cos(psi)])
    vn = _nearest(t_psc, vel_ned[:, 0], t)
    ve = _nearest(t_psc, vel_ned[:, 1], t)
    along = vn * d_ne[0] + ve * d_ne[1]
    world = 0 if abs(d_ne[1]) >= abs(d_ne[0]) else 1  # ENU x = East, y = North
    sign = 1.0 if d_ne[1 if world == 0 else 0] >= 0 else -1.0
    cmd = np.zeros((len(t), 3))
    vel = np.zeros((len(t), 3))
    cmd[:, world] = sign * targ
    vel[:, world] = sign * along
    off = math.degrees(math.acos(min(1.0, abs(d_ne[1 if world == 0 else 0]))))
    notes = [
        f"SystemID axis {axis_code} ({SID_AXES[axis_code]} velocity) at heading {yaw_deg:.0f} deg, "
        f"{freq.min():.2f}-{freq.max():.2f} Hz: projected on the excitation direction, "
        f"labelled {'xy'[world]} ({off:.0f} deg off it)"
    ]
    return make_series(name, t, cmd, vel, f"{name} (SIDD, SID_AXIS {axis_code})", notes)
