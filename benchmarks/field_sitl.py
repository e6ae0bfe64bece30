"""Field numbers on real autopilot firmware: the paper's field test on ArduCopter SITL and PX4 SIH.

Flies, on each autopilot, SMC and PD from the demo (designed and tuned on the built-in
vehicle's model) and an SMC designed on a model identified on that autopilot itself, to
(10, 5, 3) m in 5 km/h wind (with turbulence where the simulator has it) and 2 kg the
autopilot does not know (PX4 SIH's 1 kg quad: a third of a kilogram, the same share),
landing once +-8 cm is held for 5 s; prints settle time, the
time-optimal bound under the velocity and the autopilot's acceleration limits, and their ratio.

    python benchmarks/field_sitl.py --arducopter PATH [--px4 PATH] [--out DIR]
        [--tunes default,slow,slower] [--repeats N]

ArduCopter flies three tunes: its defaults and two slower ones (:data:`TUNES`), with the same
controllers (designed on the default tune); ``--repeats N`` flies each case N times (SITL's
turbulence is its own, not seeded by cotsuav) and prints the spread. Wall time: about 5
minutes for ArduCopter (speedup 5), 5 more for PX4 (real time).
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from pathlib import Path

import numpy as np

from cotsuav.control import write_controller
from cotsuav.dataset import write_dataset
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification import read_model
from cotsuav.report.html import write_report
from cotsuav.simulation.fly import Environment
from cotsuav.stages import design_controller, identify_stage
from cotsuav.stages.flight import fly_stage

TARGET = (10.0, 5.0, 3.0)
#: Autopilot tunes flown besides the defaults: slower acceleration, jerk and attitude input
#: time constant than the campaign was identified on (ArduCopter's units: cm/s^2, m/s^3, s).
TUNES = {
    "default": {},
    "slow": {"WPNAV_ACCEL": 150, "WPNAV_ACCEL_Z": 70, "PSC_JERK_XY": 3, "ATC_INPUT_TC": 0.25},
    "slower": {"WPNAV_ACCEL": 100, "WPNAV_ACCEL_Z": 50, "PSC_JERK_XY": 2, "ATC_INPUT_TC": 0.4},
}
WIND_MPS = 5.0 / 3.6


def _model(data, path: Path) -> Path:
    """Write the dataset beside ``path`` and identify the model from that file."""
    write_dataset(data, path.with_suffix(".parquet"))
    identify_stage(path.with_suffix(".parquet"), path)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arducopter", required=True, help="ArduCopter SITL binary")
    ap.add_argument("--px4", help="PX4 bin/px4 (SIH)")
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--tunes", default=",".join(["default", *TUNES]), help="ArduCopter tunes to fly"
    )
    ap.add_argument(
        "--repeats", type=int, default=1, help="flights per case (SITL turbulence is unseeded)"
    )
    args = ap.parse_args()
    wanted = args.tunes.split(",")
    unknown = set(wanted) - {"default", *TUNES}
    if unknown or args.repeats < 1:
        ap.error(f"unknown tunes {sorted(unknown)}" if unknown else "--repeats must be >= 1")
    out = Path(args.out or tempfile.mkdtemp(prefix="cotsuav-field-"))
    out.mkdir(parents=True, exist_ok=True)

    demo_model = _model(acquire(Campaign(), vehicle="builtin", seed=0), out / "builtin-model.json")
    demo_ctrl = design_controller(read_model(demo_model), tune_pd_on="builtin")
    write_controller(demo_ctrl, out / "builtin-controller.json")

    env = Environment(
        wind_speed_mps=WIND_MPS, wind_dir_deg=270.0, gust_intensity=1.0, payload_kg=2.0, seed=0
    )
    rows = []
    res = fly_stage(
        demo_model,
        ["smc", "pd"],
        out / "builtin",
        TARGET,
        controller_file=out / "builtin-controller.json",
        env=env,
        seed=0,
    )
    rows += [("builtin", f"{kind} (demo model)", m) for kind, m in res.items()]
    vehicles = {"arducopter": f"sitl?binary={args.arducopter}&instance=4&fence_xy_m=30"}
    if args.px4:
        vehicles["px4"] = f"px4-sih?binary={args.px4}&instance=4&fence_xy_m=30&altitude_m=2"
    for name, vehicle in vehicles.items():
        gusts = 1.0 if name == "arducopter" else 0.0  # SIH has no turbulence
        # The paper's 2 kg were a third of its vehicle; SIH's 1 kg quad (4 x 5 N of thrust)
        # cannot lift 2 kg more: it carries the same third.
        payload = 2.0 if name == "arducopter" else 1.0 / 3.0
        env = Environment(
            wind_speed_mps=WIND_MPS,
            wind_dir_deg=270.0,
            gust_intensity=gusts,
            payload_kg=payload,
            seed=0,
        )
        t0 = time.monotonic()
        data = acquire(Campaign.for_autopilot(quick=True), vehicle=vehicle)
        own_model = _model(data, out / f"{name}-model.json")
        own_ctrl = design_controller(read_model(own_model), tune_pd_on=None)
        write_controller(own_ctrl, out / f"{name}-controller.json")
        acquired = time.monotonic() - t0
        tunes = {"default": {}, **TUNES} if name == "arducopter" else {"default": {}}
        for (tune, params), rep in itertools.product(tunes.items(), range(args.repeats)):
            if tune not in wanted:
                continue
            tuned = vehicle + "".join(f"&{k}={v}" for k, v in params.items())
            for label, model, ctrl_file, kinds in (
                ("demo", demo_model, out / "builtin-controller.json", ["smc", "pd"]),
                (f"{name}-identified", own_model, out / f"{name}-controller.json", ["smc"]),
            ):
                res = fly_stage(
                    model,
                    kinds,
                    out / f"{name}-{tune}-{label}" / f"flight-{rep}",
                    TARGET,
                    controller_file=ctrl_file,
                    vehicle=tuned,
                    env=env,
                    seed=rep,
                )
                for kind, m in res.items():
                    rows.append((f"{name}/{tune}", f"{kind} ({label} model)", m))
        print(f"{name}: quick campaign acquired and identified in {acquired:.0f} s wall")
    print(f"\nfield test at {TARGET} m, wind {WIND_MPS:.2f} m/s from 270 deg, +2 kg; out: {out}")
    print(
        f"{'autopilot':<11} {'controller':<32} {'landed':<6} {'settle s':>8} {'bound s':>8} "
        f"{'ratio':>6} {'max err cm':>10}"
    )
    for name, label, m in rows:
        settle = m["settle_time_s"]
        ratio = m["settle_to_bound_ratio"]
        err = m["max_abs_error_after_settle_m"]
        print(
            f"{name:<11} {label:<32} {'yes' if m['landed'] else 'no':<6} "
            f"{settle if settle is not None else float('nan'):8.1f} "
            f"{m['time_optimal_bound_s']:8.2f} {ratio if ratio else float('nan'):6.2f} "
            f"{100 * max(err.values()) if err else float('nan'):10.1f}"
        )

    if args.repeats > 1:
        _summary(rows)
    print(f"report: {write_report(out)}")


def _summary(rows: list) -> None:
    """Per autopilot tune and controller: flights landed, mean and range of settle and ratio."""
    print("\nover the repeated flights (landed ones):")
    cases: dict[tuple[str, str], list[dict]] = {}
    for name, label, m in rows:
        cases.setdefault((name, label), []).append(m)
    for (name, label), ms in cases.items():
        landed = [m for m in ms if m["landed"]]
        settle = np.array([m["settle_time_s"] for m in landed])
        ratio = np.array([m["settle_to_bound_ratio"] for m in landed])
        text = (
            ""
            if not landed
            else (
                f" settle {settle.mean():.1f} s ({settle.min():.1f}-{settle.max():.1f}),"
                f" ratio {ratio.mean():.2f} ({ratio.min():.2f}-{ratio.max():.2f})"
            )
        )
        print(f"{name:<11} {label:<32} landed {len(landed)}/{len(ms)}{text}")


if __name__ == "__main__":
    main()
