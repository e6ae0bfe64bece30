"""The command in force at each telemetry sample of a MAVLink run.

A recorded run pairs every velocity sample with the command the autopilot was following then.
Two sources time that command: the autopilot's own echo of the setpoint its position
controller used (PX4's ``POSITION_TARGET_LOCAL_NED``, on its clock), and, where it does not
echo, the setpoints as sent, stamped by the link's estimate of the autopilot clock. The echo is
preferred: PX4 SIH took some setpoints up to 0.18 s after they were sent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .frames import ned_to_enu

#: Largest gap (s) between the autopilot's echoes of its setpoint over a run for them to time
#: the run's commands (:func:`echoed_commands`); else the setpoints sent do.
ECHO_MAX_GAP_S = 0.1


def echoed_commands(echoes: Sequence, tb: np.ndarray) -> tuple[np.ndarray | None, str]:
    """The command in force at each sample time from the autopilot's echoes.

    Parameters
    ----------
    echoes : sequence of echo records
        Each with ``time_boot_ms`` (int, ms), ``velocity_ned`` (3 floats, m/s) and
        ``position_held`` (bool: the autopilot held a position, so the command was zero);
        in time order, from the first at or before ``tb[0]``.
    tb : ndarray of int, shape (n,)
        Sample times on the autopilot clock (ms), increasing, n >= 1.

    Returns
    -------
    command : ndarray, shape (n, 3), or None
        ENU velocity command (m/s) at each sample: the last one echoed at or before it; None
        when the echoes do not cover the samples.
    missing : str
        Empty, or what is missing where ``command`` is None (for a warning).
    """
    if not echoes:
        return None, "no message"
    if echoes[0].time_boot_ms > tb[0]:
        late = (echoes[0].time_boot_ms - tb[0]) / 1e3
        return None, f"no message in its first {late:.2f} s"
    et = np.array([e.time_boot_ms for e in echoes], dtype=np.int64)
    covered = et[(et >= tb[0]) & (et <= tb[-1])]
    edges = np.concatenate([[et[0]], covered, [tb[-1]]])
    gaps = np.diff(edges)
    if gaps.max() > 1e3 * ECHO_MAX_GAP_S:
        at = (edges[np.argmax(gaps)] - tb[0]) / 1e3
        return None, f"a gap of {gaps.max() / 1e3:.2f} s at {max(at, 0.0):.2f} s"
    vel = np.array([np.zeros(3) if e.position_held else e.velocity_ned for e in echoes])
    k = np.searchsorted(et, tb, side="right") - 1
    return ned_to_enu(vel[k]), ""


def sent_commands(sent: Sequence[tuple[float, Sequence[float]]], tb: np.ndarray) -> np.ndarray:
    """The command in force at each sample time from the setpoints as sent.

    Parameters
    ----------
    sent : sequence of (t_s, velocity_ned)
        Each setpoint's send time on the link's estimate of the autopilot clock (s) and its
        NED velocity (m/s), in time order.
    tb : ndarray of int, shape (n,)
        Sample times on the autopilot clock (ms).

    Returns
    -------
    ndarray, shape (n, 3)
        ENU velocity command (m/s): the last one sent before each sample, zero before the first.
    """
    cmd = np.zeros((len(tb), 3))
    if len(sent):
        sent_t = np.array([x[0] for x in sent])
        sent_v = ned_to_enu(np.array([x[1] for x in sent]))
        k = np.searchsorted(sent_t, tb / 1e3, side="right") - 1
        cmd[k >= 0] = sent_v[k[k >= 0]]
    return cmd
