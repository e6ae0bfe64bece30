"""Time the identification of the full default campaign and of a shaped autopilot campaign
(target: <= 2 s each).

Prints samples per second and the ratio against a baseline measured in the same process:
one least-squares sine fit per run (the least any frequency-response method must do); the
default method (gates, complex fits, cross-validation, limits, bootstrap) and the paper's
steps, on the built-in vehicle and on the built-in vehicle with an autopilot's command shaping
(0.2 s dead time, 2.5 / 1.0 m/s^2, 5 m/s^3), flown with the autopilot campaign. Each
identification is timed as it runs by default (z fitted in a forked process where that is
safe) and serial (``n_jobs=1``) beside it.

    python benchmarks/bench_identify.py
    python benchmarks/bench_identify.py --files a.parquet b.parquet   # recordings instead
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from cotsuav.dataset import iter_runs, read_dataset, validate_dataset
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification import ModelIdentifier
from cotsuav.identification.beside import can_fork, usable_cores
from cotsuav.validation import validate
from cotsuav.vehicles.builtin import DEFAULT_PARAMS

AUTOPILOT = dataclasses.replace(
    DEFAULT_PARAMS, delay_s=0.2, rate_limit_mps2=(2.5, 2.5, 1.0), jerk_limit_mps3=(5.0,) * 3
)

TARGET_S = 2.0


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def baseline(df) -> None:
    for r in iter_runs(df):
        if r.kind == "sine":
            basis = np.column_stack([np.sin(r.omega * r.t), np.cos(r.omega * r.t)])
            np.linalg.lstsq(basis, r.vel, rcond=None)


def time_files(paths: list[str]) -> None:
    """Each recording's identification, best of three, against the same target."""
    for path in paths:
        df = read_dataset(path)
        t = best_of(lambda df=df, path=path: ModelIdentifier().fit(df, source=path))
        serial = best_of(lambda df=df, path=path: ModelIdentifier(n_jobs=1).fit(df, source=path))
        base = best_of(lambda df=df: baseline(df))  # the host's speed, measured beside it
        verdict = "met" if t <= TARGET_S else "MISSED"
        runs = df["run"].nunique()
        print(
            f"{path}: {runs} runs, {len(df)} samples, identify {t:.2f} s ({verdict}; "
            f"serial {serial:.2f} s, {serial / t:.2f}x), baseline sine LS {base:.3f} s, "
            f"identify / baseline {t / base:.1f}x"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", nargs="+", help="time these recordings instead")
    args = parser.parse_args()
    if args.files:
        time_files(args.files)
        return
    t0 = time.perf_counter()
    df = acquire(Campaign(), seed=0)
    t_acq = time.perf_counter() - t0
    n = len(df)
    t_val = best_of(lambda: validate_dataset(df))
    t_id = best_of(lambda: ModelIdentifier().fit(df))
    t_id1 = best_of(lambda: ModelIdentifier(n_jobs=1).fit(df))
    t_paper = best_of(lambda: ModelIdentifier(method="paper").fit(df))
    t_base = best_of(lambda: baseline(df))
    shaped = acquire(Campaign.for_autopilot(), vehicle="builtin", params=AUTOPILOT, seed=0)
    shaped_model = ModelIdentifier().fit(shaped).model_
    t_shaped = best_of(lambda: ModelIdentifier().fit(shaped))
    t_shaped1 = best_of(lambda: ModelIdentifier(n_jobs=1).fit(shaped))
    # The whole Hammerstein model (limiter, linear part, dead time) on every step run.
    t_steps = best_of(lambda: validate(shaped_model, shaped))
    print(f"campaign: {df['run'].nunique()} runs, {n} samples, acquired in {t_acq:.2f} s")
    print(f"usable cores {usable_cores()}, z fitted in a forked process: {can_fork()}")
    print(f"validate dataset : {t_val:.3f} s ({n / t_val / 1e6:.2f} M samples/s)")
    print(f"identify         : {t_id:.3f} s ({n / t_id / 1e6:.2f} M samples/s)")
    print(f"identify, serial : {t_id1:.3f} s (serial / default = {t_id1 / t_id:.2f}x)")
    print(f"identify (paper) : {t_paper:.3f} s")
    print(
        f"identify, shaped autopilot campaign ({shaped['run'].nunique()} runs): {t_shaped:.3f} s"
        f" (serial {t_shaped1:.3f} s, {t_shaped1 / t_shaped:.2f}x)"
    )
    n_steps = int((shaped.groupby("run")["kind"].first() == "step").sum())
    print(
        f"validate the shaped campaign's {n_steps} step runs (limits, dead time): {t_steps:.3f} s"
    )
    print(f"baseline sine LS : {t_base:.3f} s; identify / baseline = {t_id / t_base:.1f}x")
    for name, t in (("default campaign", t_id), ("shaped autopilot campaign", t_shaped)):
        print(
            f"target {TARGET_S:.1f} s, {name}: {'met' if t <= TARGET_S else 'MISSED'} "
            f"(identify / target = {t / TARGET_S:.2f})"
        )


if __name__ == "__main__":
    main()
