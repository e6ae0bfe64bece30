"""Where does a vehicle go while the program is busy between two runs? The experiment behind
the README's "Between two runs".

Flies, on one vehicle (a ``px4-sih?...`` or ``sitl?...`` name, or ``mavlink:URL``), a run
that ends in a descent (``--speed`` up for 2 s, then down for 2 s), then leaves the vehicle
alone for ``--idle`` seconds three ways, each ``--trials`` times:

* ``zero``: zero velocity, renewed (the idle before :meth:`Vehicle.hold`: the link's
  decay of a command left to zero);
* ``stale``: nothing renewed (the link's own rule: a moving command nobody renews turns into
  a position hold after ``command_timeout_s``);
* ``hold``: :meth:`Vehicle.hold` at once (what ``fly_timed`` does at the end of every run).

Prints, per way and trial, the height where the descent ended, how far under it the vehicle
went during the idle, and where it was at the end of it.

    python benchmarks/hold_between_runs.py "px4-sih?binary=PATH/bin/px4&instance=4&
        MPC_Z_VEL_P_ACC=2.53&MPC_Z_VEL_I_ACC=1.24" [--trials 2] [--idle 6]

About ``3 trials (idle + 25 s)`` of wall time plus the take-off (PX4 SIH runs in real time).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from cotsuav.vehicles import make_vehicle


def _descent(v, speed: float, height: float) -> tuple[float, float]:
    """Rest at ``height``, 2 s up and 2 s down at ``speed``: the height and climb rate at the
    end (m, m/s)."""
    s = v.reset(np.array([0.0, 0.0, height]))
    t0 = s.t
    while s.t - t0 < 4.0:
        v.command([0.0, 0.0, speed if s.t - t0 < 2.0 else -speed])
        s = v.step()
    return float(s.position[0, 2]), float(s.velocity[0, 2])


def _idle(v, way: str, seconds: float) -> list[float]:
    """Leave the vehicle alone ``way`` for ``seconds``; its heights (m) every 50 ms."""
    if way == "hold":
        v.hold()
    heights: list[float] = []
    t1 = time.monotonic()
    while time.monotonic() - t1 < seconds:
        if way == "zero":
            v.command([0.0, 0.0, 0.0])
            heights.append(float(v.step().position[0, 2]))
        else:
            heights.append(float(v.read().position[0, 2]))
            time.sleep(0.05)
    return heights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("vehicle")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--idle", type=float, default=6.0, help="idle time (s)")
    ap.add_argument("--speed", type=float, default=1.4, help="climb and descent (m/s)")
    ap.add_argument("--height", type=float, default=6.0, help="start height (m)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(f"{'way':6s} {'ended m':>8s} {'at m/s':>7s} {'lowest under':>13s} {'last under':>11s}")
    with make_vehicle(args.vehicle) as v:
        for way in ("zero", "stale", "hold"):
            for _ in range(args.trials):
                end, rate = _descent(v, args.speed, args.height)
                heights = np.array(_idle(v, way, args.idle))
                print(
                    f"{way:6s} {end:8.2f} {rate:7.2f} {end - heights.min():13.2f} "
                    f"{end - heights[-1]:11.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
