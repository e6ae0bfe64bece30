"""A shaper the steps do better without is set aside (identification/shaper_check.py)."""

from __future__ import annotations

import pytest

from cotsuav.dataset import read_dataset
from cotsuav.validation import validate

from .recorded import DATA, model_of


def test_px4_sih_z_sets_aside_a_shaper_no_step_reaches(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.15, SIH_WIND_N=0.78, SIH_WIND_E=1.24,
    # MPC_Z_VEL_P_ACC=5.85, MPC_Z_VEL_I_ACC=1.87 (a seeded random tune, seed 2726; quick x/z,
    # z kept; the height estimate on the range finder; 2026-12-25). Its steps' onsets are
    # rounded, and the limits' fit pinned a "shaper" of 10.1 m/s^2 above every step's peak
    # (5.4-6.9 m/s^2, none limited): z validated at 5.3 / 9.6 % with it, 3.6 / 5.2 % without.
    import cotsuav.identification.shaper_check as shaper_check

    df = read_dataset(DATA / "px4_sih_z_unreached_shaper.parquet")
    e = model_of(df)["axes"]["z"]
    v = validate({"z": e}, df)[0]["axes"]["z"]
    assert e["accel_limit_mps2"] is None and e["jerk_limit_mps3"] is None
    evidence = e["limits_evidence"]
    assert evidence["shaper_found_mps2"] > 1.3 * evidence["max_accel_seen_mps2"]
    assert evidence["limited_runs"] == []
    assert e["accel_limit_lower_bound_mps2"] == pytest.approx(evidence["max_accel_seen_mps2"])
    assert v["mean_mapd_pct"] <= 4.0 and v["max_mapd_pct"] <= 6.0
    monkeypatch.setattr(shaper_check, "SHAPER_MAPD_GAIN", 0.0)  # the rule before
    before = model_of(df)["axes"]["z"]
    assert before["accel_limit_mps2"] == pytest.approx(evidence["shaper_found_mps2"])
    after = validate({"z": before}, df)[0]["axes"]["z"]
    assert after["mean_mapd_pct"] > 5.0 and after["max_mapd_pct"] > 9.0
