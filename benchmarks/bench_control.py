"""Controller step time and campaign throughput (vehicle-steps per second).

The baseline, measured in the same process, is the built-in vehicle's own step for the same
batch: the controller's cost is printed as a ratio to it.

    python benchmarks/bench_control.py
"""

from __future__ import annotations

import time

import numpy as np

from cotsuav.campaign import fly_cases, sample_cases
from cotsuav.control import build_controller
from cotsuav.identification import paper_model
from cotsuav.stages import design_controller
from cotsuav.vehicles import BuiltinVehicle


def per_call(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls


def main() -> None:
    model = paper_model()
    ctrl = design_controller(model, tune_pd_on="builtin")
    for n in (1, 1000):
        veh = BuiltinVehicle(n=n, seed=0)
        state = veh.reset()
        target = np.ones((n, 3))
        t_veh = per_call(veh.step, 2000 if n == 1 else 300)
        for kind in ("smc", "pd"):
            c = build_controller(ctrl, kind, n=n)
            t_c = per_call(
                lambda c=c, s=state, g=target: c.command(s.position, s.velocity, g),
                2000 if n == 1 else 300,
            )
            print(
                f"n={n:5d} {kind}: {1e6 * t_c:8.1f} us/step "
                f"({1e6 * t_c / n:.3f} us per vehicle), vehicle step {1e6 * t_veh:8.1f} us, "
                f"controller/vehicle = {t_c / t_veh:.2f}"
            )
    cases = sample_cases(1000, seed=0)
    t0 = time.perf_counter()
    res = fly_cases("builtin", cases, model, ctrl, ["smc", "pd"], seed=0)  # one process, one batch
    elapsed = time.perf_counter() - t0
    # Every case is stepped until all of its batch has landed or timed out (60 s at 50 Hz).
    steps = len(cases) * 2 * 3000
    print(
        f"campaign 1000 cases x 2 controllers: {elapsed:.1f} s, "
        f"<= {steps / elapsed / 1e6:.2f} M vehicle-steps/s, success "
        f"{res.groupby('controller')['landed'].mean().round(3).to_dict()}"
    )


if __name__ == "__main__":
    main()
