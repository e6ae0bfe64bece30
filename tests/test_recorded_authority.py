"""The vehicle's own bound (its authority) against a command shaper, on campaigns recorded on
the shipped autopilots (tests/data): which explains a recording's steps, and the guards that
keep an autopilot's shaper (its acceleration limit) where the bound only mimics it. Each test
says what was flown and what the rule it pins down got wrong before."""

from __future__ import annotations

import pytest

from cotsuav.dataset import read_dataset
from cotsuav.validation import validate

from .recorded import DATA, identified, model_of


def test_px4_sih_z_creeps_behind_its_thrust_bound_a_dipole_behind_the_authority(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.39, MPC_Z_VEL_P_ACC=4.78,
    # MPC_Z_VEL_I_ACC=2.66 (the seeded tune of px4_sih_x_stiff_tune, z kept; 2026-12-21).
    # Its climbs ride a bound of about 3.5 m/s^2 (the thrust), and every step then creeps
    # on by a tenth over seconds (the velocity integrator on SIH's drag): the first order
    # behind the bounds left the creep (3.06 / 3.37 %), the dipole alone the bound.
    import cotsuav.identification.by_steps as by_steps
    import cotsuav.identification.slow_pair as slow_pair

    df = read_dataset(DATA / "px4_sih_z_creep_and_thrust.parquet")
    e = model_of(df)["axes"]["z"]
    v = validate({"z": e}, df)[0]["axes"]["z"]
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert 3.0 < e["authority_up_mps2"] < 4.5 and 7.0 < e["authority_down_mps2"] < 10.0
    assert 0.8 < e["dipole_zero_s"] / e["dipole_pole_s"] < 1 / 1.1  # a significant lag pair
    assert e["gain"] == pytest.approx(1.0, abs=0.1)  # the integrator's
    errors = e["step_error"]
    assert errors["dipole_authority"] < by_steps.DIPOLE_STEP_GAIN * errors["authority"]
    assert errors["dipole_authority"] < by_steps.DIPOLE_STEP_GAIN * errors["first_order_dipole"]
    assert v["mean_mapd_pct"] <= 2.9 and v["max_mapd_pct"] <= 4.0
    monkeypatch.setattr(by_steps, "_dipole_authority", lambda *a, **k: None)  # no dipole behind it
    alone = model_of(df)["axes"]["z"]  # the dipole's step error beats the bound's by < 0.9 x
    assert alone["structure"] == "first_order_dipole" and not alone.get("authority_up_mps2")
    assert validate({"z": alone}, df)[0]["axes"]["z"]["max_mapd_pct"] > 5.0  # the big climb
    monkeypatch.setattr(slow_pair, "LED_POLE_HOLDS", 1.0)  # ... and the pair held as before
    before = model_of(df)["axes"]["z"]
    assert before["structure"] == "first_order" and before["authority_up_mps2"] is not None
    assert validate({"z": before}, df)[0]["axes"]["z"]["mean_mapd_pct"] > 3.0


def test_px4_sih_z_on_a_soft_tune_creeps_past_its_hold_and_keeps_its_pair(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.09, SIH_WIND_N=1.8, SIH_WIND_E=-1.3,
    # MPC_Z_VEL_P_ACC=3.09, MPC_Z_VEL_I_ACC=1.31 (a seeded random tune, z kept; 2026-12-21).
    # A soft z loop: its steps reach 0.86 of the command and creep on over the 4 s holds
    # toward the integrator's 1 with a pole near 5 s. Led by the steps, the pole held within
    # one hold ended at that bound and was set aside, and the first order (K 0.88) validated
    # at 4.58 / 5.11 %; held within LED_POLE_HOLDS (1.5) holds, the pair is kept.
    import cotsuav.identification.slow_pair as slow_pair

    df = read_dataset(DATA / "px4_sih_z_low_gain_tune.parquet")
    e = model_of(df)["axes"]["z"]
    v = validate({"z": e}, df)[0]["axes"]["z"]
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert 4.0 < e["dipole_pole_s"] <= slow_pair.LED_POLE_HOLDS * 4.0
    assert e["gain"] == pytest.approx(1.0, abs=0.05)
    assert e["step_error"]["first_order_dipole"] < 0.5 * e["step_error"]["first_order"]
    assert v["mean_mapd_pct"] <= 3.0 and v["max_mapd_pct"] <= 4.0
    monkeypatch.setattr(slow_pair, "LED_POLE_HOLDS", 1.0)  # the rule before
    before = model_of(df)["axes"]["z"]
    assert before["structure"] == "first_order"
    assert validate({"z": before}, df)[0]["axes"]["z"]["mean_mapd_pct"] > 4.0


def test_px4_sih_x_on_a_stiff_tune_saturates_its_own_tilt_not_a_shaper(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.39, SIH_WIND_N=-0.6, SIH_WIND_E=-2.2,
    # MPC_XY_VEL_P_ACC=2.74, MPC_XY_VEL_I_ACC=1.39, MPC_ACC_HOR=4.5 (a seeded random tune;
    # quick x/z, x kept; 2026-12-21). Its 2-4.5 m/s steps ask up to 16 m/s^2 and peak at
    # 5.5-7.5: PX4 passes an offboard velocity setpoint to its loop unshaped, which then
    # saturates its tilt. Read as a command shaper (8.3 m/s^2, 25 m/s^3) before a second
    # order, x validated at 5.6 / 6.6 %; the first order behind its own authority explains
    # the steps better by far (AUTHORITY_OVER_SHAPER) and validates within 4 %.
    import cotsuav.identification.by_steps as by_steps

    df = read_dataset(DATA / "px4_sih_x_stiff_tune.parquet")
    e = model_of(df)["axes"]["x"]
    v = validate({"x": e}, df)[0]["axes"]["x"]
    assert e["structure"] == "first_order", e["step_error"]
    assert e["accel_limit_from"] == "authority" and e["jerk_limit_mps3"] is None
    assert e["limits_evidence"]["shaper_found_mps2"] > 5.0  # found, then set aside
    assert 6.0 < e["authority_up_mps2"] < 10.0 and 5.0 < e["authority_down_mps2"] < 10.0
    kept_before = min(e["step_error"][k] for k in ("first_order", "second_order"))
    assert e["step_error"]["authority"] < by_steps.AUTHORITY_OVER_SHAPER * kept_before
    assert v["mean_mapd_pct"] <= 4.0 and v["max_mapd_pct"] <= 5.0
    monkeypatch.setattr(by_steps, "AUTHORITY_OVER_SHAPER", 0.0)  # the rule before
    before = model_of(df)["axes"]["x"]
    assert before["accel_limit_from"] == "shaper" and before.get("authority_up_mps2") is None
    assert validate({"x": before}, df)[0]["axes"]["x"]["mean_mapd_pct"] > 5.0


def test_px4_sih_x_with_a_weak_integrator_creeps_behind_its_tilt_a_dipole_not_a_shaper():
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.14, SIH_WIND_N=-2.4, SIH_WIND_E=-0.1,
    # MPC_XY_VEL_P_ACC=2.51, MPC_XY_VEL_I_ACC=0.39, MPC_XY_VEL_D_ACC=0.22, MPC_TILTMAX_AIR=40
    # (a seeded random tune, quick x/z, x kept; 2026-12-22). Its 2-4.5 m/s steps rise to
    # 0.8 of the command within 1 s and creep to 0.9-0.97 over 8 s (the weak integrator); the
    # 4.5 m/s one saturates the tilt, read as a shaper. Through it the first order led by the
    # steps validated at 5.8 / 7.3 % (the whole x/z campaign) and the bounded first order tied
    # with it; the dipole behind the bound explains the steps 3.8 x better.
    e, v = identified("px4_sih_x_low_integrator", "x")
    err = e["step_error"]
    assert e["structure"] == "first_order_dipole", err
    assert e["accel_limit_from"] == "authority" and e["limits_evidence"]["shaper_found_mps2"] > 5.0
    assert 5.0 < e["authority_up_mps2"] < 10.0 and 5.0 < e["authority_down_mps2"] < 10.0
    assert err["dipole_authority"] < 0.3 * min(err["steps_led"], err["authority"])
    assert e["dipole_zero_s"] / e["dipole_pole_s"] < 0.9  # a lag: the creep
    assert v["mean_mapd_pct"] <= 3.5 and v["max_mapd_pct"] <= 4.0


def test_arducopter_sitl_z_keeps_its_shaper_whose_jerk_ramp_a_bound_takes_as_dead_time(
    monkeypatch,
):
    # Recorded by `acquire` on ArduCopter SITL with mass_kg=3.31, WPNAV_ACCEL_Z=175,
    # PSC_JERK_Z=3.7, PSC_VELZ_P=6.42, PSC_POSZ_P=1.75, 1.6 m/s wind, turbulence 0.31 (a
    # seeded random tune, quick x/y/z, z kept; 2026-12-22). The dipole behind the vehicle's
    # own bound explains its steps better than the second order through the shaper, but only
    # with a dead time 0.1 s longer than the sines': the shaper's jerk ramp
    # (AUTHORITY_DELAY_MARGIN_S); taken, z lost its acceleration limit.
    import cotsuav.identification.by_steps as by_steps

    e, v = identified("arducopter_sitl_z_jerk_onset", "z")
    assert e["accel_limit_mps2"] == pytest.approx(1.75, rel=0.06)  # WPNAV_ACCEL_Z
    assert e.get("authority_up_mps2") is None
    assert v["mean_mapd_pct"] <= 2.0 and v["max_mapd_pct"] <= 2.5
    monkeypatch.setattr(by_steps, "AUTHORITY_DELAY_MARGIN_S", float("inf"))
    without = identified("arducopter_sitl_z_jerk_onset", "z")[0]
    assert without["structure"] == "first_order_dipole"
    assert without["accel_limit_from"] == "authority"  # the limit in the authority
    # The bound takes the shaper's jerk ramp as dead time: at least the ramp's mean delay,
    # half its length a / j, over the kept structure's own.
    ramp_s = e["accel_limit_mps2"] / e["jerk_limit_mps3"]
    assert without["delay_s"] > e["delay_s"] + 0.5 * ramp_s


def test_arducopter_sitl_x_keeps_its_shaper_where_the_authority_bends_the_sines(monkeypatch):
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=200, WPNAV_ACCEL_Z=80,
    # PSC_JERK_XY=4 (quick x/z, x kept; 2026-12-21): the tune of tests/test_sitl_acquire.py.
    # Behind the vehicle's own authority its steps are as well explained as through the
    # shaper by the tracking loop (0.92 x here; in one CI flight of this tune, below 0.9 x,
    # and the authority replaced the shaper: the limit was lost), but only with a dead time of
    # 0.28 s where the sines ask 0.16: the sines' rms error 11 x theirs (AUTHORITY_SINE_COST),
    # and 0.13 s more dead time than theirs (AUTHORITY_DELAY_MARGIN_S), each enough alone.
    import cotsuav.identification.by_steps as by_steps

    df = read_dataset(DATA / "arducopter_sitl_x_retuned.parquet")
    monkeypatch.setattr(by_steps, "AUTHORITY_OVER_SHAPER", 1.0)  # the steps alone: a tie
    e = model_of(df)["axes"]["x"]
    assert e["structure"] == "tracking_loop", e["step_error"]
    assert e["accel_limit_mps2"] == pytest.approx(2.0, rel=0.05)  # WPNAV_ACCEL 200 cm/s^2
    assert 0.8 < e["step_error"]["authority"] / e["step_error"]["tracking_loop"] < 1.1
    assert e.get("authority_up_mps2") is None
    monkeypatch.setattr(by_steps, "AUTHORITY_SINE_COST", 1e9)  # no look at the sines ...
    onset = model_of(df)["axes"]["x"]
    assert onset["accel_limit_mps2"] == pytest.approx(2.0, rel=0.05)  # ... the onset's delay
    monkeypatch.setattr(by_steps, "AUTHORITY_DELAY_MARGIN_S", float("inf"))  # nor at that
    without = model_of(df)["axes"]["x"]
    assert without["accel_limit_from"] == "authority" and without["authority_up_mps2"]


def test_arducopter_sitl_heavy_z_keeps_its_shaper_where_a_refit_through_it_beats_the_authority():
    # Recorded by `acquire` on ArduCopter SITL with mass_kg=4.36, WPNAV_ACCEL_Z=98,
    # PSC_JERK_Z=7.2, PSC_VELZ_P=5.47, 1.7 m/s wind from 171 deg, turbulence 0.32 (a seeded
    # random tune, quick x/y/z, z kept; 2026-12-22). Behind a jerk ramp this short (a / j
    # 0.14 s) the shaper and a bound on the vehicle's own acceleration make nearly the same
    # steps: the authority (+-1.01 m/s^2, symmetric: a rate bound, no thrust's) beat the
    # second order kept through the shaper by 0.73 and replaced it, and the limit was lost;
    # the first order led by the steps through the shaper, not kept, explains them better
    # still, so the shaper stays.
    e, v = identified("arducopter_sitl_z_heavy", "z")
    err = e["step_error"]
    assert err["steps_led"] < err["authority"] < 0.9 * err[e["structure"]]
    assert e["accel_limit_mps2"] == pytest.approx(0.98, rel=0.05)  # WPNAV_ACCEL_Z
    assert e.get("authority_up_mps2") is None
    assert e["accel_bound_mps2"] == e["accel_limit_mps2"] and e["accel_bound_from"] == "shaper"
    assert v["mean_mapd_pct"] <= 4.0 and v["max_mapd_pct"] <= 5.0


def test_arducopter_sitl_x_states_its_bound_where_its_own_authority_holds_it():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=150 (PSC_JERK_XY as shipped),
    # mass_kg=4, 4 m/s of wind (quick x; 2026-12-24). A shaper of 1.50 m/s^2 was found, but a
    # first order whose own rate is bounded, +-1.52 m/s^2 and symmetric to 0.05 %, explains the
    # steps 17 x better than any structure through it: the limit sits in the authority, and
    # accel_limit_mps2 says so (it was null: only the authority's fields held it).
    e, v = identified("arducopter_sitl_x_authority_bound", "x")
    assert e["accel_limit_from"] == "authority" and e["jerk_limit_mps3"] is None
    assert e["limits_evidence"]["shaper_found_mps2"] == pytest.approx(1.5, rel=0.05)
    up, down = e["authority_up_mps2"], e["authority_down_mps2"]
    assert up == pytest.approx(down, rel=0.02)
    assert e["accel_bound_from"] == "authority"
    assert e["accel_bound_mps2"] == min(up, down) == pytest.approx(1.5, rel=0.05)  # WPNAV_ACCEL
    assert e["accel_limit_mps2"] == e["accel_bound_mps2"]
    assert v["mean_mapd_pct"] <= 2.0 and v["max_mapd_pct"] <= 3.0


def test_px4_sih_x_at_a_low_tilt_in_wind_spends_its_authority_on_the_drag(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.27, SIH_WIND_N=2.4, SIH_WIND_E=2.3,
    # MPC_XY_VEL_P_ACC=1.68, MPC_XY_VEL_I_ACC=1.4, MPC_XY_VEL_D_ACC=0.21,
    # MPC_TILTMAX_AIR=28, MPC_ACC_HOR=4.2 (a seeded random tune; quick x/z, x kept;
    # 2026-12-24). Its 4.5 m/s step levels at 3.8 m/s and the reversal after it reaches
    # -4.6: at 28 deg the tilt gives g tan 28 = 5.2 m/s^2, less SIH's linear drag (SIH_KDV
    # 1 N s/m over 1.27 kg: 0.79 /s) times the airspeed. A constant bound each way left the
    # big step 11 % off (6.6 / 11.0 % on x); the bound less its drag follows it.
    import cotsuav.identification.authority as authority

    df = read_dataset(DATA / "px4_sih_x_tilt_drag.parquet")
    e = model_of(df)["axes"]["x"]
    v = validate({"x": e}, df)[0]["axes"]["x"]
    assert e["structure"] == "first_order" and e["accel_limit_from"] == "authority", e["step_error"]
    assert 0.7 < e["authority_drag_per_s"] < 1.0  # SIH's 0.79 /s (0.88 here)
    # at rest the tilt's 5.2 m/s^2 either way, shifted by the wind's drag: their sum is
    # 2 g tan 28 = 10.4 m/s^2 (9.8 here), their difference twice the drag at rest
    up, down = e["authority_up_mps2"], e["authority_down_mps2"]
    assert up + down == pytest.approx(2 * 9.81 * 0.5317, rel=0.1) and up < down
    assert v["mean_mapd_pct"] <= 3.5 and v["max_mapd_pct"] <= 5.0
    monkeypatch.setattr(authority, "DRAG_GAIN", 0.0)  # no drag: the rule before
    before = model_of(df)["axes"]["x"]
    assert before.get("authority_drag_per_s") is None and before["authority_up_mps2"] < up
    after = validate({"x": before}, df)[0]["axes"]["x"]
    assert after["mean_mapd_pct"] > 5.0 and after["max_mapd_pct"] > 10.0


def test_px4_sih_x_at_a_low_tilt_in_the_other_wind_is_a_shaper_no_more(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.4, SIH_WIND_N=-2.0, SIH_WIND_E=-2.8,
    # MPC_XY_VEL_P_ACC=2.2, MPC_XY_VEL_I_ACC=1.0, MPC_XY_VEL_D_ACC=0.2, MPC_TILTMAX_AIR=25,
    # MPC_ACC_HOR=5 (quick x; 2026-12-24): the wind the other way, so the bound at rest is
    # the larger one rising. Without the drag its steps read as a shaper of 2.75 m/s^2 and
    # x validated at 10.9 / 17.5 %; the dipole behind the bounds less the drag explains them.
    import cotsuav.identification.authority as authority

    df = read_dataset(DATA / "px4_sih_x_tilt_drag_other_wind.parquet")
    e = model_of(df)["axes"]["x"]
    v = validate({"x": e}, df)[0]["axes"]["x"]
    assert e["accel_limit_from"] == "authority" and e["limits_evidence"]["shaper_found_mps2"] > 2.0
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert 0.55 < e["authority_drag_per_s"] < 0.85  # SIH's 1 / 1.4 = 0.71 /s (0.67 here)
    up, down = e["authority_up_mps2"], e["authority_down_mps2"]
    assert up > 2 * down  # the wind's drag at rest helps it rise: 5.6 / 2.2 here
    assert up + down == pytest.approx(2 * 9.81 * 0.4663, rel=0.2)  # 2 g tan 25: 9.1
    assert v["mean_mapd_pct"] <= 3.5 and v["max_mapd_pct"] <= 4.0
    monkeypatch.setattr(authority, "DRAG_GAIN", 0.0)  # no drag: the rule before
    before = model_of(df)["axes"]["x"]
    assert before["accel_limit_from"] == "shaper"  # the shaper again
    after = validate({"x": before}, df)[0]["axes"]["x"]
    assert after["mean_mapd_pct"] > 8.0 and after["max_mapd_pct"] > 12.0


def test_px4_sih_wind_parameters_point_where_the_wind_comes_from():
    # SIH's drag is -SIH_KDV (v + SIH_WIND): at rest it pushes against SIH_WIND. The two
    # low-tilt tunes above show it: SIH_WIND_E=+2.3 leaves less authority to speed up East
    # than West (the drag at rest pushes West), SIH_WIND_E=-2.8 more. So a wind from the East
    # (90 deg, blowing West) is a positive SIH_WIND_E; the px4-sih backend set the opposite.
    from cotsuav.vehicles.sitl import sih_wind

    east = model_of(read_dataset(DATA / "px4_sih_x_tilt_drag.parquet"))["axes"]["x"]
    west = model_of(read_dataset(DATA / "px4_sih_x_tilt_drag_other_wind.parquet"))["axes"]["x"]
    assert east["authority_up_mps2"] < 0.7 * east["authority_down_mps2"]
    assert west["authority_up_mps2"] > 1.5 * west["authority_down_mps2"]
    assert sih_wind(2.3, 90.0) == pytest.approx((0.0, 2.3), abs=1e-12)
    assert sih_wind(2.0, 0.0) == pytest.approx((2.0, 0.0), abs=1e-12)  # from the North
    assert sih_wind(1.5, 270.0) == pytest.approx((0.0, -1.5), abs=1e-12)  # the demo's West


def test_px4_sih_x_overshoots_behind_its_tilt_a_lead_pair_behind_the_authority(monkeypatch):
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.55, SIH_WIND_N=0.3, SIH_WIND_E=-2.2,
    # MPC_XY_VEL_P_ACC=1.72, MPC_XY_VEL_I_ACC=1.84, MPC_XY_VEL_D_ACC=0.23,
    # MPC_TILTMAX_AIR=36 (a seeded random tune; quick x/z, 2026-12-24; its last run, the z
    # reversal, was not flown: a floor breach on the range finder, the height estimate 1 m
    # off). The integrator, as strong as the proportional gain, overshoots every x step by a
    # tenth or more and decays to its level over seconds, while the tilt bounds the rise: the
    # first order behind the bounds left the overshoot (5.04 / 5.62 %), a lead pair behind
    # them follows it.
    import cotsuav.identification.by_steps as by_steps

    df = read_dataset(DATA / "px4_sih_x_overshoot.parquet")
    df = df[df["axis"] == "x"]
    e = model_of(df)["axes"]["x"]
    v = validate({"x": e}, df)[0]["axes"]["x"]
    assert e["structure"] == "first_order_dipole", e["step_error"]
    ratio = e["dipole_zero_s"] / e["dipole_pole_s"]
    assert 1.1 < ratio <= by_steps.LEAD_RATIO_MAX  # a lead pair: the step overshoots
    # its first moment, tau + b - a, is below zero: the rise's fast tau stands for it
    assert e["fast_time_constant_s"] + e["dipole_pole_s"] < e["dipole_zero_s"]
    assert e["time_constant_s"] == e["fast_time_constant_s"] > 0.3
    assert e["authority_up_mps2"] is not None and e["authority_down_mps2"] is not None
    assert e["accel_limit_from"] == "authority" and e["accel_bound_from"] == "authority"
    assert v["mean_mapd_pct"] <= 4.5 and v["max_mapd_pct"] <= 5.0
    monkeypatch.setattr(by_steps, "LEAD_RATIO_MAX", 1.0)  # lag pairs only: the rule before
    before = model_of(df)["axes"]["x"]
    assert before["structure"] == "first_order"
    assert validate({"x": before}, df)[0]["axes"]["x"]["mean_mapd_pct"] > 5.0
