"""Validation of the whole model (limits and dead time) on steps, pulses and steps from a
non-zero start velocity, flown on the built-in vehicle with autopilot-style shaping."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from cotsuav.dataset import Run, runs_to_frame, validate_dataset, write_dataset
from cotsuav.fileio import write_json
from cotsuav.identification import paper_model
from cotsuav.identification.hammerstein import AFTER_LIMITER
from cotsuav.stages import validate_stage
from cotsuav.validation import validate
from cotsuav.vehicles.builtin import BuiltinParams, BuiltinVehicle
from cotsuav.vehicles.mavlink.peer_config import AUTOPILOT_PARAMS

from .test_limits import _exact_entry, _paper_entry, _params, _steps

DT = 0.02


def _fly(params: BuiltinParams, cmds: np.ndarray, axis: int = 0, seed: int = 3) -> np.ndarray:
    """Velocity on ``axis`` of one vehicle per row of ``cmds`` (m/s, one column a 20 ms
    sample), logged as the campaign logs it: measured before the sample's command acts."""
    v = BuiltinVehicle(n=len(cmds), params=params, seed=seed)
    state = v.reset()
    vel = np.empty_like(cmds)
    full = np.zeros((len(cmds), 3))
    for k in range(cmds.shape[1]):
        vel[:, k] = state.velocity[:, axis]
        full[:, axis] = cmds[:, k]
        v.command(full)
        state = v.step()
    return vel


def _shaped_runs(params: BuiltinParams) -> list[Run]:
    """A pulse 0 -> 2 -> 0 m/s; a step 1 -> 3 m/s from 1 m/s held long before the run
    (only the last 12 s are logged); out and back 0 -> 1.5 -> -1.5 m/s."""
    t = np.arange(int(12.0 / DT) + 1) * DT
    pulse = np.where((t >= 1.0) & (t < 5.0), 2.0, 0.0)
    lead = int(15.0 / DT)
    from_one = np.concatenate([np.ones(lead), np.where(t >= 1.0, 3.0, 1.0)])
    back = np.where(t >= 6.0, -1.5, np.where(t >= 1.0, 1.5, 0.0))
    cmds = np.stack([np.concatenate([np.zeros(lead), pulse]), from_one]
                    + [np.concatenate([np.zeros(lead), back])])  # fmt: skip
    vel = _fly(params, cmds)[:, lead:]
    meta = [("x-pulse-2", 2.0), ("x-step-1to3", 2.0), ("x-back-1.5", 1.5)]
    return [
        Run(name, "step", "x", amp, float("nan"), t.copy(), cmds[i, lead:], vel[i])
        for i, (name, amp) in enumerate(meta)
    ]


def _model(entry: dict) -> dict:
    return {"schema": "cotsuav.model/1", "axes": {"x": entry}}


def test_limits_lower_the_mapd_on_a_limited_vehicle():
    """ArduCopter-like shaping (the fast tests' simulated autopilot: 0.2 s, 2.5 / 1.0 m/s^2,
    5 m/s^3): the paper model with the limits and the dead time scores far better than the
    same linear model without them."""
    p = AUTOPILOT_PARAMS
    runs = _steps(p, (1.0, 2.0, 3.0, 4.0, 5.0))
    df = runs_to_frame(runs)
    entry = _paper_entry(accel_limit_mps2=2.5, jerk_limit_mps3=5.0)
    with_limits, _ = validate(_model(entry), df)
    without, _ = validate(_model(entry), df, limits=False)
    assert with_limits["axes"]["x"]["accel_limit_mps2"] == 2.5
    assert without["axes"]["x"]["accel_limit_mps2"] is None
    # The paper model lacks the built-in's slow PI pole-zero pair (its steps settle 7 % below
    # the band's K): about 4 % of MAPD; the limits are what matter here.
    assert with_limits["overall"]["max_mapd_pct"] < 6.0
    assert without["overall"]["mean_mapd_pct"] > 15.0
    assert with_limits["overall"]["mean_nrmse_fit_pct"] > without["overall"]["mean_nrmse_fit_pct"]


@pytest.mark.parametrize("jerk", [None, 5.0])
def test_pulse_out_and_back_and_non_zero_start_steps_are_validated(jerk):
    p = _params(2.5, jerk)
    runs = _shaped_runs(p)
    df = validate_dataset(runs_to_frame(runs), "shaped")  # the dataset checks accept them
    limits = {"accel_limit_mps2": 2.5, "jerk_limit_mps3": jerk}
    exact, _ = validate(_model(_exact_entry(p, **limits)), df)
    rows = {r["run"]: r for r in exact["runs"]}
    # The true model, 20 mm/s sensor noise: the score is the noise's (largest where the
    # response passes close to its start level, out and back).
    assert all(r["mapd_pct"] < 2.0 for r in rows.values()), rows
    # Held at 1 m/s, the vehicle flies at its stabilizer gain (1.164 m/s): the start level.
    assert rows["x-step-1to3"]["start_level_mps"] == pytest.approx(p.stabilizer_gain[0], abs=0.02)
    assert rows["x-pulse-2"]["start_level_mps"] == pytest.approx(0.0, abs=0.02)
    paper, sims = validate(_model(_paper_entry(**limits)), df)
    assert paper["overall"]["max_mapd_pct"] < 6.0
    # The simulated step from 1 m/s is drawn from the measured level, not from K * 1 m/s.
    assert sims["x-step-1to3"][0] == pytest.approx(runs[1].vel[:25].mean(), abs=0.01)


def test_validate_takes_a_model_dict_entries_or_transfer_functions(quick_builtin):
    from cotsuav.identification import transfer_functions

    model = paper_model()
    by_dict, _ = validate(model, quick_builtin)
    by_tf, _ = validate(transfer_functions(model), quick_builtin)
    by_entry, _ = validate(model["axes"], quick_builtin)
    for other in (by_tf, by_entry):
        assert other["overall"]["mean_mapd_pct"] == pytest.approx(
            by_dict["overall"]["mean_mapd_pct"], rel=1e-9
        )
    assert 0 < by_dict["overall"]["mean_mapd_pct"] < 12


def test_a_campaigns_validation_scores_every_run_with_limits_and_dead_time():
    """30 step runs of 3000 samples (60 s at 50 Hz), with limits and dead time; its speed is
    printed by ``benchmarks/bench_identify.py``, not timed here."""
    t = np.arange(3000) * DT
    rng = np.random.default_rng(0)
    entry = _paper_entry(accel_limit_mps2=2.5, jerk_limit_mps3=5.0)
    frames = []
    for axis in "xyz":
        for k in range(10):
            h = 1.0 + 0.5 * k
            cmd = np.where(t >= 1.0, h, 0.0)
            vel = h * 1.16 * (1 - np.exp(-np.clip(t - 1.2, 0, None) / 0.75))
            vel = vel + 0.02 * rng.standard_normal(len(t))
            run = Run(f"{axis}-{k}", "step", axis, h, float("nan"), t, cmd, vel)
            frames.append(runs_to_frame([run]))
    df = pd.concat(frames, ignore_index=True)
    report, _ = validate({"axes": {a: entry for a in "xyz"}}, df)
    assert len(report["runs"]) == 30
    # The limiter slows the larger steps' rise, which the unshaped data do not have.
    by_height = {r["amplitude"]: r["mapd_pct"] for r in report["runs"] if r["axis"] == "x"}
    assert by_height[5.5] > by_height[1.0]


def test_validate_stage_reads_the_limits_from_the_model_file(tmp_path):
    p = _params(1.0, 2.0)
    data = write_dataset(runs_to_frame(_steps(p, (1.0, 3.0))), tmp_path / "d.parquet")
    entry = _paper_entry(accel_limit_mps2=1.0, jerk_limit_mps3=2.0)
    model = write_json(tmp_path / "m.json", _model(entry))
    report = validate_stage(model, data, tmp_path / "v.json")
    assert report["axes"]["x"]["accel_limit_mps2"] == 1.0
    assert report["axes"]["x"]["jerk_limit_mps3"] == 2.0
    assert report["overall"]["max_mapd_pct"] < 6.0  # the paper model: see above
    assert json.loads((tmp_path / "v.json").read_text())["limits_simulated"] is True
    linear = dict(entry, accel_limit_mps2=None, jerk_limit_mps3=None)
    write_json(tmp_path / "m.json", _model(linear))
    assert validate_stage(model, data, tmp_path / "v.json")["overall"]["max_mapd_pct"] > 10.0
    assert entry["linear_part"] == AFTER_LIMITER
