"""ArduCopter SystemID velocity tests (``SIDS`` / ``SIDD``) as flight series: the chirp
``SIDD.Targ`` added to the velocity input along the body's lateral (``SID_AXIS`` 18) or
longitudinal (19) axis, rotated by the heading into North-East and labelled with the nearest
world axis; the measured velocity is the PSC velocity projected on that direction."""

from __future__ import annotations

import math

import numpy as np

from .series import FlightSeries, make_series

SID_AXES = {18: "lateral", 19: "longitudinal"}


def nearest(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values of ``v_src`` at the source samples nearest to ``t``."""
    if len(t_src) <= 1:
        return np.full(len(t), v_src[0])
    i = np.clip(np.searchsorted(t_src, t), 1, len(t_src) - 1)
    left_closer = (t - t_src[i - 1]) <= (t_src[i] - t)
    return v_src[np.where(left_closer, i - 1, i)]


def sid_windows(msgs: dict, t_end: float) -> list[tuple[float, float, int]]:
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


def sid_series(name, msgs, t_psc, vel_ned, t0, t1, axis_code) -> FlightSeries:
    """The series of one SystemID test (see module docstring)."""
    sidd = [m for m in msgs["SIDD"] if t0 <= float(m.TimeUS) / 1e6 <= t1]
    t = np.array([float(m.TimeUS) / 1e6 for m in sidd])
    targ = np.array([float(m.Targ) for m in sidd])
    freq = np.array([float(m.F) for m in sidd])
    if msgs["ATT"]:
        t_att = np.array([float(m.TimeUS) / 1e6 for m in msgs["ATT"]])
        yaw_deg = nearest(t_att, np.array([float(m.Yaw) for m in msgs["ATT"]]), t[:1])[0]
    else:
        yaw_deg = 0.0
    psi = math.radians(yaw_deg)
    # Body forward (x) / right (y) rotated by the heading into North, East.
    if axis_code == 19:
        d_ne = np.array([math.cos(psi), math.sin(psi)])
    else:
        d_ne = np.array([-math.sin(psi), math.cos(psi)])
    vn = nearest(t_psc, vel_ned[:, 0], t)
    ve = nearest(t_psc, vel_ned[:, 1], t)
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
