"""Robustness campaigns on dask.distributed: cases, streaming, resume, failures, envelope."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cotsuav.campaign import cases as C
from cotsuav.campaign import distributed as D
from cotsuav.campaign import fly_cases, sample_cases, summarize
from cotsuav.cli import app
from cotsuav.identification.model_file import paper_model, write_model
from cotsuav.stages import design_controller
from cotsuav.vehicles import BuiltinVehicle
from cotsuav.vehicles.delay import DelayedVehicle


@pytest.fixture(scope="module")
def model_and_ctrl():
    model = paper_model()
    return model, design_controller(model, tune_pd_on="builtin")


def test_cases_are_seeded_and_span_the_documented_ranges():
    a, b = sample_cases(2000, seed=3), sample_cases(2000, seed=3)
    pd.testing.assert_frame_equal(a, b)
    assert not a.equals(sample_cases(2000, seed=4))
    for col, (lo, hi) in {
        "wind_speed_mps": C.WIND_MPS,
        "delay_s": C.DELAY_S,
        "accel_limit_mps2": C.ACCEL_MPS2,
        "payload_kg": C.PAYLOAD_KG,
        "k_error_x": C.MODEL_ERROR,
    }.items():
        assert (
            lo <= a[col].min() < lo + 0.02 * (hi - lo)
            and hi - 0.02 * (hi - lo) < a[col].max() <= hi
        )
    np.testing.assert_allclose(a["accel_limit_z_mps2"], 0.4 * a["accel_limit_mps2"])
    dist = np.hypot(a["target_x"], a["target_y"])
    assert dist.min() >= 2.0 and dist.max() <= 15.0


def test_builtin_vehicles_each_have_their_own_dead_time_and_acceleration_limit():
    n, dt = 3, 0.02
    veh = BuiltinVehicle(
        n=n,
        seed=0,
        delay_s=np.array([0.0, 0.1, 0.3]),
        accel_limit_mps2=np.array([[50.0] * 3, [50.0] * 3, [1.0] * 3]),
        jerk_limit_mps3=np.full((n, 3), np.inf),
    )
    veh.reset()
    vel = []
    for _ in range(150):
        veh.command(np.tile([2.0, 0.0, 0.0], (n, 1)))
        veh.step()
        vel.append(veh.true_velocity[:, 0])
    vel = np.array(vel)
    moved = np.argmax(np.abs(vel) > 1e-6, axis=0)  # first step the vehicle moves
    assert moved[1] - moved[0] == pytest.approx(round(0.1 / dt), abs=1)
    accel = np.diff(vel, axis=0) / dt
    # Its reference ramps at 1 m/s^2; the stabilizer follows it (within its small overshoot).
    assert 0.95 <= accel[:, 2].max() <= 1.05
    assert accel[:, 0].max() > 2.0  # the others are not limited
    assert np.all(veh.accel_limits_mps2[2] == 1.0)


def test_delayed_vehicle_shifts_the_command_by_whole_steps():
    inner = BuiltinVehicle(n=2, seed=0)
    veh = DelayedVehicle(inner, np.array([0.0, 0.2]))
    ref = BuiltinVehicle(n=2, seed=0)
    veh.reset(), ref.reset()
    a, b = [], []
    for k in range(100):
        u = np.tile([1.0 if k >= 5 else 0.0, 0.0, 0.0], (2, 1))
        veh.command(u), ref.command(u)
        veh.step(), ref.step()
        a.append(veh.true_velocity[:, 0]), b.append(ref.true_velocity[:, 0])
    a, b = np.array(a), np.array(b)
    np.testing.assert_allclose(a[:, 0], b[:, 0])  # no delay: the inner vehicle as it is
    np.testing.assert_allclose(a[10:, 1], b[:-10, 1], atol=1e-12)  # 0.2 s = 10 steps later
    assert veh.dt == inner.dt and veh.n == 2


def test_dead_time_and_slow_acceleration_cost_the_controllers(model_and_ctrl):
    """On the same cases, a large dead time and a low acceleration limit land fewer cases or
    later than none: the campaign sees what broke the controller on a real autopilot."""
    model, ctrl = model_and_ctrl
    cases = sample_cases(60, seed=5)
    cases[["wind_speed_mps", "gust_intensity", "payload_kg"]] = 0.0
    easy = cases.assign(
        delay_s=0.0, accel_limit_mps2=5.0, accel_limit_z_mps2=2.0, jerk_limit_mps3=10.0
    )
    hard = cases.assign(
        delay_s=0.3, accel_limit_mps2=1.0, accel_limit_z_mps2=0.4, jerk_limit_mps3=2.0
    )
    r_easy = fly_cases("builtin", easy, model, ctrl, ["smc", "pd"], seed=0)
    r_hard = fly_cases("builtin", hard, model, ctrl, ["smc", "pd"], seed=0)
    for kind in ("smc", "pd"):
        e, h = r_easy[r_easy.controller == kind], r_hard[r_hard.controller == kind]
        assert e["landed"].mean() >= 0.9, kind
        assert h["landed"].mean() < e["landed"].mean() or (
            h["settle_time_s"].median() > 1.2 * e["settle_time_s"].median()
        ), kind
        landed = e[e.landed]
        assert (landed["settle_to_bound_ratio"] > 1.0).all()  # never faster than the bound


def test_campaign_streams_parts_refuses_to_overwrite_and_resumes_nothing_twice(tmp_path):
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    out = tmp_path / "camp"
    args = ["campaign", "--model", str(model), "--cases", "30", "--seed", "1", "--out", str(out)]
    runner = CliRunner()
    result = runner.invoke(app, [*args, "--workers", "2"])
    assert result.exit_code == 0, result.output
    res = pd.read_parquet(out / "results.parquet")
    assert len(res) == 60 and set(res["status"]) == {"ok"}
    smc, pd_ = res[res.controller == "smc"], res[res.controller == "pd"]
    np.testing.assert_array_equal(
        smc["wind_speed_mps"].to_numpy(), pd_["wind_speed_mps"].to_numpy()
    )
    summary = json.loads((out / "summary.json").read_text())
    s = summary["controllers"]["smc"]
    assert s["flown"] == 30 and s["failed"] == 0
    assert sum(map(sum, s["envelope"]["cases"])) == 30
    assert s["success_rate"] == pytest.approx(smc["landed"].mean())
    assert (out / "envelope.png").stat().st_size > 10_000
    report = runner.invoke(app, ["report", str(out)])
    assert report.exit_code == 0, report.output
    html = (out / "report.html").read_text()
    assert "Robustness campaign: 30 cases on builtin" in html and "smc: worst cases" in html
    assert 'src="envelope.png"' in html
    parts = sorted((out / "parts").glob("part-*.parquet"))
    assert parts
    stamps = {p.name: p.stat().st_mtime_ns for p in parts}
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "--resume" in again.output
    resumed = runner.invoke(app, [*args, "--resume"])
    assert resumed.exit_code == 0, resumed.output
    assert {p.name: p.stat().st_mtime_ns for p in sorted((out / "parts").glob("*"))} == stamps
    other = runner.invoke(app, [*args[:-4], "--seed", "2", "--out", str(out), "--resume"])
    assert other.exit_code == 2 and "seed" in other.output


def test_a_failing_task_is_recorded_with_its_reason_and_the_rest_finish(
    tmp_path, monkeypatch, model_and_ctrl
):
    """In-process workers (threads), so the failure can be planted in the task."""
    from distributed import LocalCluster

    model, ctrl = model_and_ctrl
    real = D.fly_cases

    def flaky(vehicle, cases, *args, **kw):
        if 3 in set(cases["case"]):
            raise RuntimeError("simulator crashed\nwith a second line")
        return real(vehicle, cases, *args, **kw)

    monkeypatch.setattr(D, "fly_cases", flaky)
    cases = sample_cases(8, seed=2)
    with LocalCluster(n_workers=2, processes=False, dashboard_address="127.0.0.1:0") as cluster:
        rows = D.run_distributed(
            "builtin",
            cases,
            model,
            ctrl,
            ["smc"],
            tmp_path,
            scheduler=cluster.scheduler_address,
            chunk=2,
        )
    assert len(rows) == 8
    failed = rows[rows.status == "failed"]
    assert set(failed["case"]) == {2, 3}  # the chunk that held case 3
    assert failed["reason"].iloc[0] == "task failed: simulator crashed with a second line"
    summary = summarize(cases.merge(rows, on="case"))["controllers"]["smc"]
    assert summary["failed"] == 2 and summary["flown"] == 6
    assert list(summary["failure_reasons"].values()) == [2]


def test_rotorpy_cases_fly_as_one_batch_with_their_own_limits(model_and_ctrl):
    from cotsuav.vehicles.rotorpy_batch import RotorPyBatchVehicle

    veh = RotorPyBatchVehicle(n=2, seed=0)
    veh.set_shaping(np.array([[1.0] * 3, [5.0] * 3]), np.full((2, 3), np.inf))
    veh.reset()
    vel = []
    for _ in range(150):
        veh.command(np.tile([3.0, 0.0, 0.0], (2, 1)))
        veh.step()
        vel.append(veh.true_velocity[:, 0])
    accel = np.diff(np.array(vel), axis=0) / veh.dt
    assert 0.95 <= accel[:, 0].max() <= 1.05 and accel[:, 1].max() > 2.5
    model, ctrl = model_and_ctrl
    cases = sample_cases(3, seed=7).assign(wind_speed_mps=1.0, gust_intensity=0.0)
    rows = fly_cases("rotorpy", cases, model, ctrl, ["smc"], seed=0, duration_s=30.0)
    assert list(rows["case"]) == [0, 1, 2] and set(rows["status"]) == {"ok"}
    assert rows["rms_error_x_m"].notna().all() and (rows["time_optimal_bound_s"] > 0).all()


def test_an_existing_scheduler_flies_the_cases_and_the_table_names_the_failures(tmp_path):
    """``--scheduler ADDRESS``: the cases go to that cluster's workers, none is started."""
    from distributed import LocalCluster

    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    out = tmp_path / "camp"
    with LocalCluster(n_workers=1, processes=False, dashboard_address="127.0.0.1:0") as cluster:
        args = ["campaign", "--model", str(model), "--cases", "6", "--controller", "smc"]
        result = CliRunner().invoke(
            app, [*args, "--scheduler", cluster.scheduler_address, "--out", str(out)]
        )
        assert result.exit_code == 0, result.output
        assert len(cluster.workers) == 1  # its own worker, no local cluster beside it
    res = pd.read_parquet(out / "results.parquet")
    assert sorted(res["case"]) == list(range(6)) and set(res["controller"]) == {"smc"}
    assert "Campaign: 6 cases on builtin" in result.output and "failed" in result.output
    bad = CliRunner().invoke(app, [*args, "--vehicle", "px4", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "a campaign flies builtin, rotorpy, sitl" in bad.output
    import sys

    sitl = f"sitl?binary={sys.executable}&instance=8"  # any executable: refused before launch
    many = CliRunner().invoke(
        app, [*args, "--vehicle", sitl, "--workers", "3", "--out", str(tmp_path / "y")]
    )
    assert many.exit_code == 2 and "instances run 0-9" in many.output, many.output
