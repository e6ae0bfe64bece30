"""Campaign throughput on this machine: cases per minute for builtin / rotorpy / sitl with 1 and
2 local Dask workers, and what a 6-DOF campaign case costs against stock RotorPy.

Every run is a fresh campaign folder (no resume), the paper's model, both controllers, the
default case distributions (:mod:`cotsuav.campaign.cases`); the wall time includes starting
the local cluster. The 6-DOF ratio: the wall time of one ``rotorpy`` campaign case (a chunk
of cases flown as one numpy batch, one worker, one core) against the same flight time of stock
RotorPy ``Multirotor.step`` (its ``cmd_vel`` controller and ``solve_ivp``, the same
stabilizer and 100 Hz control rate), measured in the same run.

    python benchmarks/bench_campaign.py [--arducopter PATH] [--sitl-cases 4]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from cotsuav.campaign.cases import sample_cases  # noqa: E402
from cotsuav.campaign.distributed import run_distributed  # noqa: E402
from cotsuav.campaign.fly import DURATION_S, fly_cases  # noqa: E402
from cotsuav.identification import paper_model  # noqa: E402
from cotsuav.stages import design_controller  # noqa: E402

KINDS = ["smc", "pd"]


def campaign_rate(vehicle: str, n: int, workers: int, model, ctrl, options=None) -> tuple:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        rows = run_distributed(
            vehicle,
            sample_cases(n, seed=0),
            model,
            ctrl,
            KINDS,
            out,
            workers=workers,
            options=options,
        )
        wall = time.perf_counter() - t0
    failed = int((rows["status"] == "failed").sum())
    return n / wall * 60.0, wall, failed


def stock_case_s(steps: int = 300) -> float:
    """Seconds of stock ``Multirotor.step`` for one flight of DURATION_S (one core)."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_rotorpy import fly_stock  # the stock stepping of the rotorpy benchmark

    from cotsuav.vehicles.rotorpy_params import DEFAULT_ROTORPY_PARAMS as p

    _, _, wall = fly_stock(p, steps)
    return wall / steps * (DURATION_S / p.dt)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arducopter", help="ArduCopter SITL binary (else sitl is skipped)")
    parser.add_argument("--sitl-cases", type=int, default=4)
    parser.add_argument("--instance", type=int, default=1, help="first SITL instance")
    args = parser.parse_args()
    model = paper_model()
    ctrl = design_controller(model, tune_pd_on="builtin")
    sizes = {"builtin": 1000, "rotorpy": 50}
    options = {}
    if args.arducopter:
        sizes["sitl"] = args.sitl_cases
        options["sitl"] = {"binary": args.arducopter, "instance_base": args.instance}
    print(f"{'vehicle':8s} {'cases':>6s} {'workers':>7s} {'wall s':>8s} {'cases/min':>10s} failed")
    for vehicle, n in sizes.items():
        for workers in (1, 2):
            rate, wall, failed = campaign_rate(
                vehicle, n, workers, model, ctrl, options.get(vehicle)
            )
            print(f"{vehicle:8s} {n:6d} {workers:7d} {wall:8.1f} {rate:10.1f} {failed}")
    # The 6-DOF ratio, one core: a campaign case (in its batch) against a stock flight.
    cases = sample_cases(25, seed=0)
    t0 = time.perf_counter()
    fly_cases("rotorpy", cases, model, ctrl, ["smc"], seed=0)
    batch_case = (time.perf_counter() - t0) / len(cases)
    stock = stock_case_s()
    print(
        f"6-DOF case ({DURATION_S:.0f} s flight at most): campaign {batch_case:.2f} s per case "
        f"(batch of {len(cases)}), stock Multirotor.step {stock:.2f} s per {DURATION_S:.0f} s "
        f"flight: stock / campaign = {stock / batch_case:.1f}x"
    )


if __name__ == "__main__":
    main()
