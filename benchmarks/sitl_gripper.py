"""Does ArduCopter SITL's gripper simulation load the vehicle? The experiment behind the
mission's choice of a gripper simulated in cotsuav (README, mission section, "Over SITL").

Starts ArduCopter SITL with the gripper simulation (``SIM_GRPS_ENABLE``, ``SIM_GRPS_PIN`` 8,
``SERVO8_FUNCTION`` 28 = gripper, ``GRIP_ENABLE``, servo type; in the defaults file: the
gripper is set up at boot), closes the gripper on the ground (MAV_CMD_DO_GRIPPER), takes off to
3 m in GUIDED, then releases and grabs again in flight, printing the hover throttle
(VFR_HUD, %) after each step: a load shows as a higher hover throttle.

    python benchmarks/sitl_gripper.py --arducopter PATH [--instance 5]

About 1 minute of wall time (speedup 5).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil

from cotsuav.vehicles.launcher import ArduCopterSITL

GRIPPER_PARAMS = {
    "SIM_GRPS_ENABLE": 1,
    "SIM_GRPS_PIN": 8,
    "SERVO8_FUNCTION": 28,
    "GRIP_ENABLE": 1,
    "GRIP_TYPE": 1,
    "GRIP_GRAB": 2000,
    "GRIP_RELEASE": 1000,
}
MAV_CMD_DO_GRIPPER = 211


def _command(conn, command: int, *params: float) -> None:
    p = [*params, *([0.0] * (7 - len(params)))]
    conn.mav.command_long_send(conn.target_system, conn.target_component, command, 0, *p)


def _hover_throttle(conn, seconds: float) -> tuple[float, list[str]]:
    """Mean VFR_HUD throttle (%) over the last half of ``seconds`` of wall time, and the
    status texts seen."""
    end = time.time() + seconds
    samples, texts = [], []
    while time.time() < end:
        msg = conn.recv_match(type=["VFR_HUD", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "VFR_HUD":
            samples.append(msg.throttle)
        else:
            texts.append(msg.text)
    tail = samples[len(samples) // 2 :] or [float("nan")]
    return sum(tail) / len(tail), texts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arducopter", required=True, help="the ArduCopter SITL binary")
    ap.add_argument("--instance", type=int, default=5)
    args = ap.parse_args()
    binary = Path(args.arducopter).resolve()
    with tempfile.TemporaryDirectory(prefix="cotsuav-grip-") as tmp:
        parm = Path(tmp) / "gripper.parm"
        base = (binary.parent / "copter.parm").read_text()
        parm.write_text(base + "".join(f"\n{k} {v}" for k, v in GRIPPER_PARAMS.items()) + "\n")
        with ArduCopterSITL(binary=binary, instance=args.instance, defaults=parm) as sim:
            conn = None
            for _ in range(100):
                try:
                    conn = mavutil.mavlink_connection(sim.url, source_system=255)
                    break
                except OSError:
                    time.sleep(0.2)
            conn.wait_heartbeat(timeout=20)
            conn.mav.request_data_stream_send(conn.target_system, conn.target_component, 0, 10, 1)
            _, texts = _hover_throttle(conn, 3.0)
            _command(conn, MAV_CMD_DO_GRIPPER, 0, 1)  # grab, on the ground
            _, texts = _hover_throttle(conn, 8.0)
            print("grab on the ground:", [t for t in texts if "Gripper" in t])
            conn.set_mode("GUIDED")
            for _ in range(30):
                _command(conn, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                _hover_throttle(conn, 1.0)
                if conn.motors_armed():
                    break
            _command(conn, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)
            _hover_throttle(conn, 15.0)
            thr, _ = _hover_throttle(conn, 6.0)
            print(f"hover at 3 m after the grab on the ground: throttle {thr:.0f} %")
            for action, label in ((0, "release"), (1, "grab")):
                _command(conn, MAV_CMD_DO_GRIPPER, 0, action)
                thr, texts = _hover_throttle(conn, 8.0)
                gripper = [t for t in texts if "Gripper" in t]
                print(f"{label} in flight {gripper}: throttle {thr:.0f} %")


if __name__ == "__main__":
    main()
