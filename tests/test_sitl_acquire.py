"""Acquire and identify on a real autopilot: ArduCopter SITL (instance 3), when present.

One quick x/z campaign, flown once on an autopilot re-tuned away from its defaults, serves
both tests. The binary is looked for beside the repository (``../shared/sitl``); the product
never looks there. Skipped, with the reason, when it is absent.
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np
import pytest

from cotsuav.dataset import iter_runs, validate_dataset
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification import ModelIdentifier

from .sitl_common import needs_arducopter, sitl_name

INSTANCE = 3

pytestmark = needs_arducopter


@pytest.fixture(scope="module")
def retuned_campaign():
    """A quick x/z campaign on ArduCopter SITL re-tuned away from its defaults, with the notes
    the acquisition left and its wall time."""
    tune = {"WPNAV_ACCEL": 200, "WPNAV_ACCEL_Z": 80, "PSC_JERK_XY": 4}
    camp = Campaign.for_autopilot(axes=("x", "z"), quick=True)
    notes: list[str] = []
    started = time.monotonic()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no retry hidden in a warning: notes collect them
        df = acquire(camp, vehicle=sitl_name(INSTANCE, **tune), note=notes.append)
    wall = time.monotonic() - started
    if os.environ.get("COTSUAV_KEEP_SITL_DATA"):  # for looking into a failure by hand
        df.to_parquet(os.environ["COTSUAV_KEEP_SITL_DATA"], index=False)
    configured = {"x": tune["WPNAV_ACCEL"] / 100, "z": tune["WPNAV_ACCEL_Z"] / 100}
    return camp, df, configured, notes, wall


def test_acquire_on_arducopter_sitl_identifies_the_gain_the_steps_show(retuned_campaign):
    camp, df, _, notes, wall = retuned_campaign
    df = validate_dataset(df, "sitl")  # what identify reads: every run passes the checks
    runs = {r.run: r for r in iter_runs(df)}
    assert set(runs) == {e.run for e in camp.experiments()}, notes
    for r in runs.values():  # every 50 Hz telemetry sample of the autopilot's clock
        period = np.median(np.diff(r.t))
        assert abs(period - 0.02) <= 0.002, (r.run, period)
        assert len(r.t) >= 0.95 * 50 * r.t[-1]
    xs = [e for e in camp.experiments() if e.kind == "step" and e.axis == "x"]
    e = min(xs, key=lambda e: e.amplitude)  # the smallest x step, in the linear range
    step = runs[e.run]
    plateau = (step.t > e.back_at_s - 2.0) & (step.t < e.back_at_s)
    k_step = float(np.mean(step.vel[plateau]) / e.amplitude)
    model = ModelIdentifier().fit(df, source="sitl").model_
    k = model["axes"]["x"]["gain"]
    print(
        f"SITL: {len(df)} samples, {len(runs)} runs, {wall:.0f} s wall, "
        f"K={k:.3f}, step gain={k_step:.3f}, notes={notes}"
    )
    assert 0.7 < k_step < 1.3  # ArduCopter tracks velocity commands with a gain near one
    assert abs(k - k_step) <= 0.15 * k_step


def test_identified_hammerstein_model_validates_on_a_retuned_autopilot(retuned_campaign):
    from cotsuav.validation import validate

    _, df, configured, _, _ = retuned_campaign
    model = ModelIdentifier().fit(df, source="sitl").model_
    report, _ = validate(model, df, source="sitl")
    for axis, limit in configured.items():
        e, v = model["axes"][axis], report["axes"][axis]
        print(
            f"SITL {axis}: {e['structure']} K={e['gain']:.3f} tau={e['time_constant_s']:.3f} "
            f"d={e['delay_s']:.3f} a={e.get('accel_limit_mps2')} (configured {limit}) "
            f"MAPD {v['mean_mapd_pct']:.1f} / {v['max_mapd_pct']:.1f} %"
        )
        assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0, axis
        assert e["accel_limit_mps2"] == pytest.approx(limit, rel=0.2), axis
        lo, hi = e["accel_limit_ci95"]
        assert lo <= e["accel_limit_mps2"] <= hi
        # A second order (with a zero or not) carries the lag in its poles, not in a delay, and
        # a tracking loop in its acceleration and reference lags.
        lagged = e["structure"] in ("second_order", "second_order_zero", "tracking_loop")
        assert 0.05 < e["delay_s"] < 0.4 or lagged, axis
