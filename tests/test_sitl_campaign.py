"""A robustness campaign on ArduCopter SITL: 4 cases on 2 local Dask workers (two simulators
at once, instances 1 and 2), interrupted and resumed, one simulator killed under its case."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from cotsuav.identification.model_file import first_order_model, write_model
from cotsuav.vehicles.launcher import wait_gone

from .sitl_common import ARDUCOPTER, needs_arducopter, sigint_at_default

pytestmark = needs_arducopter
FIRST_INSTANCE = 1


def _model(path):
    """ArduCopter's identified response (README, "The identification"), with its delay."""
    axes = {a: first_order_model(0.98, 0.37) for a in "xy"} | {"z": first_order_model(0.99, 0.26)}
    for entry in axes.values():
        entry["delay_s"], entry["delay_fitted"] = 0.26, True
    write_model({"schema": "cotsuav.model/2", "axes": axes, "xy_shared": True}, path)


@pytest.fixture
def started():
    """The campaign processes a test starts; on its failure, interrupted (SIGINT: the
    campaign stops its simulators by pid) and reaped, so no simulator outlives the test."""
    procs: list[subprocess.Popen] = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


def _campaign(model, out, *extra):
    vehicle = f"sitl?binary={ARDUCOPTER}&instance={FIRST_INSTANCE}&speedup=5"
    cmd = [sys.executable, "-m", "cotsuav", "campaign", "--model", str(model), "--cases", "4"]
    cmd += ["--controller", "smc", "--vehicle", vehicle, "--workers", "2", "--out", str(out)]
    return subprocess.Popen(
        [*cmd, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=sigint_at_default,  # the test interrupts it
    )


def _parts(out) -> list:
    return sorted((out / "parts").glob("part-*.parquet")) if (out / "parts").is_dir() else []


def _wait(proc, until, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = until()
        if value:
            return value
        if proc.poll() is not None:
            pytest.fail(f"campaign ended before {what}: {proc.communicate()[0][-2000:]}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail(f"no {what} within {timeout_s} s: {proc.communicate()[0][-2000:]}")


def test_sitl_campaign_resumes_only_the_missing_cases_and_records_a_killed_simulator(
    tmp_path, started
):
    model, out = tmp_path / "model.json", tmp_path / "camp"
    _model(model)
    # 1. Interrupted once two cases are done: they stay, the simulators in flight are stopped.
    first = _campaign(model, out)
    started.append(first)
    _wait(first, lambda: len(_parts(out)) >= 2, 240, "two finished cases")
    flying = [json.loads(p.read_text())["pid"] for p in out.glob("running-*.json")]
    first.send_signal(signal.SIGINT)
    output = first.communicate(timeout=60)[0]
    assert first.returncode == 130, output
    kept = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    done_before = set(pd.concat(pd.read_parquet(p) for p in _parts(out))["case"])
    assert 2 <= len(done_before) < 4
    outlived = [pid for pid in flying if not wait_gone(pid, 2.0)]  # exited (or a zombie)
    assert not outlived, "a simulator outlived the interruption"
    assert not list(out.glob("running-*.json"))
    # 2. Resumed: only the missing cases fly; the first simulator seen is killed under its case.
    second = _campaign(model, out, "--resume")
    started.append(second)
    note = _wait(second, lambda: sorted(out.glob("running-*.json")), 120, "a running simulator")
    victim = json.loads(note[0].read_text())
    time.sleep(3.0)  # airborne, or nearly
    os.killpg(victim["pid"], signal.SIGKILL)
    output = second.communicate(timeout=300)[0]
    assert second.returncode == 0, output
    assert {p.name: p.stat().st_mtime_ns for p in _parts(out) if p.name in kept} == kept
    res = pd.read_parquet(out / "results.parquet")
    assert sorted(res["case"]) == [0, 1, 2, 3]  # all 4 recorded, once each
    flown_now = set(res["case"]) - done_before
    assert victim["case"] in flown_now and victim["case"] not in done_before
    failed = res[res["status"] == "failed"]
    assert list(failed["case"]) == [victim["case"]], res[["case", "status", "reason"]]
    reason = failed["reason"].iloc[0]
    assert "\n" not in reason and ("SITL" in reason or "sitl" in reason or "link" in reason)
    ok = res[res["status"] == "ok"]
    assert len(ok) == 3 and ok["time_optimal_bound_s"].gt(0).all()
    summary = json.loads((out / "summary.json").read_text())["controllers"]["smc"]
    assert summary["failed"] == 1 and summary["flown"] == 3
    assert (out / "case-{:06d}".format(int(ok["case"].iloc[0])) / "smc").is_dir()  # its log
