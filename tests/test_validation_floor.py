"""The MAPD floor: the model's own chain fitted to each step run alone."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.dataset import Run, runs_to_frame, write_dataset
from cotsuav.identification.hammerstein import simulate_runs
from cotsuav.identification.model_file import first_order_model, write_model
from cotsuav.validation import validate
from cotsuav.validation.floor import run_floor

from .conftest import first_order


def _second_order(gain: float, wn: float, zeta: float, delay: float, accel: float) -> dict:
    return {
        "structure": "second_order",
        "gain": gain,
        "natural_frequency_rad_s": wn,
        "damping": zeta,
        "delay_s": delay,
        "num": [gain],
        "den": [1 / wn**2, 2 * zeta / wn, 1.0],
        "accel_limit_mps2": accel,
        "jerk_limit_mps3": 5.0,
    }


def _out_and_back(entry: dict, height: float, noise: float, seed: int, name: str) -> Run:
    """A step out and back (5 s each way) flown by ``entry``, with seeded velocity noise."""
    t = np.arange(0, 11.0, 0.02)
    cmd = np.where(t >= 6.0, -height, np.where(t >= 1.0, height, 0.0))
    vel = simulate_runs(entry, [(t, cmd, 0.0)])[0]
    vel = vel + noise * np.random.default_rng(seed).standard_normal(len(t))
    return Run(name, "step", "z", height, float("nan"), t, cmd, vel)


def test_the_floor_finds_the_run_s_own_chain_under_a_wrong_model():
    truth = _second_order(1.0, 5.0, 0.7, 0.10, 1.0)
    run = _out_and_back(truth, 1.0, noise=0.01, seed=4, name="z-step-1")
    wrong = _second_order(1.08, 3.0, 0.7, 0.0, 1.3)
    report, _ = validate({"z": wrong}, runs_to_frame([run]), floor=True)
    row = report["runs"][0]
    # The wrong model is far off; the run's own fit is down at its 1 % noise.
    assert row["mapd_pct"] > 6.0
    assert row["floor_mapd_pct"] < 1.5
    fit = row["floor_fit"]
    assert fit["gain"] == pytest.approx(1.0, rel=0.01)
    assert fit["delay_s"] == pytest.approx(0.10, abs=0.02)
    assert fit["accel_limit_mps2"] == pytest.approx(1.0, rel=0.05)
    axis = report["axes"]["z"]
    assert axis["mean_floor_mapd_pct"] == pytest.approx(row["floor_mapd_pct"])
    assert axis["max_floor_mapd_pct"] <= axis["max_mapd_pct"]


def test_the_floor_rises_with_the_noise_and_never_exceeds_the_model_s_mapd():
    truth = _second_order(1.0, 5.0, 0.7, 0.10, 1.0)
    floors = []
    for noise in (0.005, 0.04):
        run = _out_and_back(truth, 1.0, noise=noise, seed=7, name="z-step-1")
        floors.append(run_floor(truth, run)["floor_mapd_pct"])
        report, _ = validate({"z": truth}, runs_to_frame([run]))
        # The true model is itself a candidate fit of the run.
        assert floors[-1] <= report["runs"][0]["mapd_pct"] + 1e-9
    assert floors[0] < 0.8
    assert floors[1] > 3 * floors[0]


def test_a_hand_made_transfer_function_gets_its_gain_and_dead_time_refitted():
    truth = {**first_order_model(0.9, 0.5), "delay_s": 0.15}
    run = _out_and_back(truth, 2.0, noise=0.0, seed=0, name="z-step-2")
    report, _ = validate({"z": first_order(1.0, 0.5)}, runs_to_frame([run]), floor=True)
    row = report["runs"][0]
    assert row["mapd_pct"] > 8.0
    assert row["floor_mapd_pct"] < 0.5
    assert row["floor_fit"]["gain"] == pytest.approx(0.9, rel=0.005)
    assert row["floor_fit"]["delay_s"] == pytest.approx(0.15, abs=0.01)


def test_validate_floor_on_the_command_line(tmp_path):
    truth = _second_order(1.0, 5.0, 0.7, 0.10, 1.0)
    data = tmp_path / "steps.parquet"
    write_dataset(runs_to_frame([_out_and_back(truth, 1.0, 0.01, 3, "z-step-1")]), data)
    model = tmp_path / "model.json"
    write_model({"axes": {"z": first_order_model(1.05, 0.4, "z")}}, model)
    out = tmp_path / "validation.json"
    result = CliRunner().invoke(
        app, ["validate", str(model), str(data), "--out", str(out), "--floor"]
    )
    assert result.exit_code == 0, result.output
    assert "floor" in result.output
    report = json.loads(out.read_text())
    z = report["axes"]["z"]
    assert z["mean_floor_mapd_pct"] < z["mean_mapd_pct"]
    # The HTML report shows the floor beside the MAPD.
    result = CliRunner().invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 0, result.output
    html = (tmp_path / "report.html").read_text()
    assert "floor mean / max (%)" in html
    assert f"{z['mean_floor_mapd_pct']:.1f} / {z['max_floor_mapd_pct']:.1f}" in html
    # Without --floor the report has no floor fields.
    plain = tmp_path / "plain.json"
    result = CliRunner().invoke(app, ["validate", str(model), str(data), "--out", str(plain)])
    assert result.exit_code == 0, result.output
    assert "floor_mapd_pct" not in json.loads(plain.read_text())["runs"][0]
    plain.replace(out)
    assert CliRunner().invoke(app, ["report", str(tmp_path)]).exit_code == 0
    assert "floor mean" not in (tmp_path / "report.html").read_text()


def test_on_arducopter_sitl_z_the_floor_is_below_the_model_and_above_the_noise():
    # Recorded by `acquire` on ArduCopter SITL at its defaults (z only, calm air): the steps
    # overshoot and settle slowly. The tracking loop follows them closely (1.1 %; the second
    # order 3.9 %), each run's own fit closer still.
    from pathlib import Path

    from cotsuav.dataset import read_dataset
    from cotsuav.identification import ModelIdentifier

    df = read_dataset(Path(__file__).parent / "data" / "arducopter_sitl_z_quick.parquet")
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    z = validate(model, df, floor=True)[0]["axes"]["z"]
    assert z["mean_floor_mapd_pct"] < 0.7 * z["mean_mapd_pct"]
    # The velocity's own wander stays: no chain reaches 0.
    assert 0.25 < z["mean_floor_mapd_pct"] < 1.5
