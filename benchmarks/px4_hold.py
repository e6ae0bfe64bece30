"""How well does PX4 SIH hold a point by itself, in its own position estimate? The experiment
behind the README's "PX4 SIH: where it does not hold".

Starts PX4 SIH, takes off with MAV_CMD_NAV_TAKEOFF (PX4 climbs to ``MIS_TAKEOFF_ALT`` and
then holds in AUTO_LOITER, its own position controller), records LOCAL_POSITION_NED at 50 Hz
and prints, over the hold after the climb: the range and standard deviation of the estimate
per axis, and the longest stretch during which the estimate stayed inside a 16 cm box on every
axis (the most a +-8 cm landing band could ask of a target placed at its centre).

    python benchmarks/px4_hold.py --px4 PATH/bin/px4 [--instance 6] [--seconds 90]
        [--param NAME=VALUE ...]

``--param`` sets a float PX4 parameter before take-off (e.g. the estimator's
``EKF2_GPS_P_NOISE``).

About ``seconds + 10`` s of wall time (PX4 SIH runs in real time).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from cotsuav.vehicles.px4_launcher import PX4SIH  # noqa: E402

#: Recorded time before the hold is counted (s): take-off and climb.
CLIMB_S = 30.0
BOX_M = 0.16


def _command(conn, command: int, *params: float) -> None:
    p = [*params, *([0.0] * (7 - len(params)))]
    conn.mav.command_long_send(conn.target_system, conn.target_component, command, 0, *p)


def _take_off(conn, timeout_s: float = 120.0) -> float:
    """Arm and take off, retried until PX4 accepts (its estimator must be ready first)."""
    nan = float("nan")
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        _command(conn, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan)
        time.sleep(0.3)
        _command(conn, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if hb is not None and hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                return time.monotonic() - started
    raise SystemExit(f"PX4 did not arm within {timeout_s:.0f} s")


def _set_param(conn, name: str, value: float, timeout_s: float = 5.0) -> None:
    """PARAM_SET until PX4 echoes the value (as a float; PX4 takes the type it knows)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        conn.mav.param_set_send(
            conn.target_system,
            conn.target_component,
            name.encode(),
            value,
            mavutil.mavlink.MAV_PARAM_TYPE_REAL32,
        )
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if msg is not None and msg.param_id == name and abs(msg.param_value - value) < 1e-6:
            print(f"{name} = {msg.param_value:g}")
            return
    raise SystemExit(f"PX4 did not take {name}={value:g} within {timeout_s:g} s")


def longest_inside_box(t: np.ndarray, pos: np.ndarray, box_m: float) -> float:
    """Longest time (s) over which every axis of ``pos`` stays within a ``box_m`` range."""
    best, j = 0.0, 0
    for i in range(len(t)):
        j = max(j, i)
        while j + 1 < len(t) and np.all(np.ptp(pos[i : j + 2], axis=0) <= box_m):
            j += 1
        best = max(best, t[j] - t[i])
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--px4", required=True, help="the bin/px4 of a PX4 build folder")
    ap.add_argument("--instance", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=90.0, help="recorded after arming")
    ap.add_argument("--param", action="append", default=[], help="NAME=VALUE before take-off")
    args = ap.parse_args()
    params = {k: float(v) for k, v in (p.split("=", 1) for p in args.param)}
    with PX4SIH(binary=args.px4, instance=args.instance) as sim:
        conn = mavutil.mavlink_connection(sim.url, source_system=255)
        conn.wait_heartbeat(timeout=60)
        _command(conn, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 20000)  # 50 Hz
        for name, value in params.items():
            _set_param(conn, name, value)
        print(f"armed after {_take_off(conn):.0f} s")
        rows = []
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            msg = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0)
            if msg is not None:
                rows.append((msg.time_boot_ms / 1e3, msg.x, msg.y, msg.z))
    data = np.array(rows)
    t = data[:, 0] - data[0, 0]
    hold = t > CLIMB_S
    t, ned = t[hold], data[hold, 1:]
    for i, axis in enumerate(("North", "East", "Down")):
        print(f"{axis:>5}: range {np.ptp(ned[:, i]):.3f} m, std {ned[:, i].std():.3f} m")
    longest = longest_inside_box(t, ned, BOX_M)
    print(
        f"longest stretch inside a {100 * BOX_M:.0f} cm box on every axis: {longest:.1f} s "
        f"of {t[-1] - t[0]:.0f} s of AUTO_LOITER"
    )


if __name__ == "__main__":
    main()
