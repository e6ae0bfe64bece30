"""Acquire and identify on a real autopilot: ArduCopter SITL (instance 3), when present.

The binary is looked for beside the repository (``../shared/sitl``); the product never
looks there. Skipped, with the reason, when it is absent.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from cotsuav.dataset import iter_runs, validate_dataset
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification import ModelIdentifier

SITL = Path(__file__).resolve().parents[2] / "shared" / "sitl"
ARDUCOPTER = SITL / "arducopter"
INSTANCE = 3
PORT = 5760 + 10 * INSTANCE
SPEEDUP = 5

pytestmark = pytest.mark.skipif(
    not os.access(ARDUCOPTER, os.X_OK), reason=f"ArduCopter SITL not found at {ARDUCOPTER}"
)


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.fixture
def arducopter(tmp_path):
    """ArduCopter SITL instance 3 at speedup 5 in a scratch directory; killed by its pid."""
    if _port_open(PORT):
        pytest.skip(f"TCP {PORT} is already in use (another SITL instance {INSTANCE}?)")
    log = open(tmp_path / "sitl.log", "wb")  # noqa: SIM115 (closed below)
    proc = subprocess.Popen(
        [
            str(ARDUCOPTER),
            "--model",
            "quad",
            "--speedup",
            str(SPEEDUP),
            "--defaults",
            str(SITL / "copter.parm"),
            f"-I{INSTANCE}",
            "-w",
            "--serial1",
            "none:",
            "--serial2",
            "none:",
        ],
        cwd=tmp_path,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 20.0
        while not _port_open(PORT):
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"ArduCopter SITL did not listen on {PORT} (see {tmp_path}/sitl.log)")
            time.sleep(0.1)
        yield f"tcp:127.0.0.1:{PORT}"
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)
        log.close()


def test_acquire_on_arducopter_sitl_identifies_the_gain_the_steps_show(arducopter):
    camp = Campaign.for_autopilot(axes=("x",), quick=True)
    notes: list[str] = []
    started = time.monotonic()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no retry hidden in a warning: notes collect them
        df = acquire(camp, vehicle=f"mavlink:{arducopter}?altitude_m=5", note=notes.append)
    wall = time.monotonic() - started
    df = validate_dataset(df, "sitl")  # what identify reads: every run passes the checks
    runs = {r.run: r for r in iter_runs(df)}
    assert set(runs) == {e.run for e in camp.experiments()}, notes
    for r in runs.values():  # every 50 Hz telemetry sample of the autopilot's clock
        period = np.median(np.diff(r.t))
        assert abs(period - 0.02) <= 0.002, (r.run, period)
        assert len(r.t) >= 0.95 * 50 * r.t[-1]
    e = next(e for e in camp.experiments() if e.kind == "step" and e.amplitude == 1.0)
    step = runs[e.run]
    plateau = (step.t > e.back_at_s - 2.0) & (step.t < e.back_at_s)
    k_step = float(np.mean(step.vel[plateau]) / e.amplitude)
    model = ModelIdentifier().fit(df, source="sitl").model_
    k = model["axes"]["x"]["gain"]
    print(
        f"SITL: {len(df)} samples, {len(runs)} runs, {wall:.0f} s wall, "
        f"K={k:.3f}, step gain={k_step:.3f}, tau={model['axes']['x']['time_constant_s']:.3f}, "
        f"notes={notes}"
    )
    assert 0.7 < k_step < 1.3  # ArduCopter tracks velocity commands with a gain near one
    assert abs(k - k_step) <= 0.15 * k_step


@pytest.fixture(scope="module")
def retuned_campaign():
    """A quick x/z campaign on ArduCopter SITL re-tuned away from its defaults."""
    from .sitl_common import sitl_name

    tune = {"WPNAV_ACCEL": 200, "WPNAV_ACCEL_Z": 80, "PSC_JERK_XY": 4}
    camp = Campaign.for_autopilot(axes=("x", "z"), quick=True)
    df = acquire(camp, vehicle=sitl_name(INSTANCE, **tune), note=lambda _: None)
    if os.environ.get("COTSUAV_KEEP_SITL_DATA"):  # for looking into a failure by hand
        df.to_parquet(os.environ["COTSUAV_KEEP_SITL_DATA"], index=False)
    return df, {"x": tune["WPNAV_ACCEL"] / 100, "z": tune["WPNAV_ACCEL_Z"] / 100}


def test_identified_hammerstein_model_validates_on_a_retuned_autopilot(retuned_campaign):
    from cotsuav.validation import validate

    df, configured = retuned_campaign
    for r in iter_runs(df):  # every 50 Hz telemetry sample, not one per command slot
        assert abs(np.median(np.diff(r.t)) - 0.02) <= 0.002, r.run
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
        assert 0.05 < e["delay_s"] < 0.4 or e["structure"] == "second_order", axis
