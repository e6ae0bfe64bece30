"""Identification on campaigns recorded on the shipped autopilots (tests/data): ArduCopter
SITL and PX4 SIH, flown by ``acquire`` with ``Campaign.for_autopilot``; each file's test says
what was flown and what the rule it pins down got wrong before."""

from __future__ import annotations

import pytest

from cotsuav.dataset import read_dataset
from cotsuav.identification import ModelIdentifier, identify
from cotsuav.identification.by_steps import LED_OVER_ORDER_GAIN
from cotsuav.identification.limits import SEARCH_MAPD_PCT, linear_lag
from cotsuav.validation import validate

from .recorded import DATA, identified, model_of


def test_arducopter_sitl_z_the_steps_choose_the_second_order_the_led_first_order_the_loop():
    # Recorded by `acquire` on ArduCopter SITL at its defaults (Campaign.for_autopilot quick,
    # z only). Its sines peak at 1.09 near 2 rad/s with little phase lag below: neither order
    # fits them closely, and held out they prefer the second order by less than the margin.
    # The steps choose the second order; the first order they lead, fitted with the limits
    # (steps_led), has a step error below LED_OVER_ORDER_GAIN times its (with the limits held
    # it cut it 2.0 x, and the second order validated at 3.9 / 4.2 %); the led first order
    # validated at 3.3 / 4.0 %. The tracking loop led by the steps cuts the led first order's
    # step error 14 x: ArduCopter's position controller (kp 1.03 1/s for PSC_POSZ_P 1) behind
    # the shaper's lag (0.24 s, a / j 0.22 s).
    path = DATA / "arducopter_sitl_z_quick.parquet"
    df = read_dataset(path)
    model = model_of(df)
    e = model["axes"]["z"]
    cv, err = e["held_out_error"], e["step_error"]
    assert cv["second_order"] > 0.8 * cv["first_order"]  # the sines alone would keep the first
    assert err["second_order"] < 0.9 * err["first_order"]  # the steps choose the second
    assert err["steps_led"] < LED_OVER_ORDER_GAIN * err["second_order"]
    assert err["tracking_loop"] < 0.2 * err["steps_led"]
    assert e["structure"] == "tracking_loop"
    assert e["position_gain_1_s"] == pytest.approx(1.0, rel=0.1)  # PSC_POSZ_P
    lag = e["accel_limit_mps2"] / e["jerk_limit_mps3"]
    assert e["reference_lag_s"] == pytest.approx(lag, rel=0.15)
    v = validate(model, df)[0]["axes"]["z"]
    assert v["mean_mapd_pct"] <= 1.6 and v["max_mapd_pct"] <= 2.0  # led first order 3.3 / 4.0
    assert e["gain"] == pytest.approx(0.99, rel=0.05)  # its steps settle at 0.99
    assert e["accel_limit_mps2"] == pytest.approx(1.0, rel=0.06)  # WPNAV_ACCEL_Z (was 1.08)


def test_arducopter_sitl_slow_tune_z_the_zero_then_the_tracking_loop_validate():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL_Z=50 (and WPNAV_ACCEL=100,
    # PSC_JERK_XY=2, 3 m/s wind, turbulence 0.5, 4 kg), z only. The 0.5 m/s^2 limit gates the
    # sines above 1.33 rad/s; below, the response peaks at 1.12 with 9 deg of lag: the second
    # order followed it with zeta 0.17 and its steps rang (7.1 / 8.7 % MAPD). The second order
    # with a zero validated at 3.5 / 4.9 %; the tracking loop led by the steps at 1.7 / 2.45 %.
    df = read_dataset(DATA / "arducopter_sitl_z_slow_tune.parquet")
    model = model_of(df)
    e = model["axes"]["z"]
    assert e["step_error"]["second_order_zero"] < 0.9 * e["step_error"]["second_order"]
    assert e["step_error"]["tracking_loop"] < 0.2 * e["step_error"]["second_order_zero"]
    assert e["structure"] == "tracking_loop"
    report = validate(model, df, floor=True)[0]
    v = report["axes"]["z"]
    assert v["mean_mapd_pct"] <= 2.0 and v["max_mapd_pct"] <= 3.0
    fields = {"accel_lag_s", "velocity_gain_1_s", "position_gain_1_s", "reference_lag_s"}
    for run in report["runs"]:  # the floor refits this structure's own fields, run by run
        own = run["floor_fit"]
        assert fields <= set(own) and own["accel_lag_s"] * own["position_gain_1_s"] < 1.0
    assert v["mean_floor_mapd_pct"] < v["mean_mapd_pct"]
    assert e["accel_limit_mps2"] == pytest.approx(0.5, rel=0.2)  # WPNAV_ACCEL_Z / 100


def test_arducopter_sitl_z_in_turbulence_validates_per_step():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=150, _Z=70, PSC_JERK_XY=3,
    # 5 km/h wind from the West, SIM_WIND_TURB=1.4, 4.5 kg, z only (quick). Its velocity moves
    # by 0.03-0.07 m/s around any model: scored from the run's start level, the reversals'
    # samples near zero (their response passed through it) put it at 6.2 % mean.
    df = read_dataset(DATA / "arducopter_sitl_z_turbulence.parquet")
    model = model_of(df)
    e = model["axes"]["z"]
    v = validate(model, df, floor=True)[0]["axes"]["z"]
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0
    assert v["mean_mapd_from_run_start_pct"] > v["mean_mapd_pct"] + 1.0
    # the turbulence alone: the model's own chain fitted to each run still leaves > 3 %
    assert v["mean_floor_mapd_pct"] > 3.0
    assert e["accel_limit_mps2"] == pytest.approx(0.7, rel=0.2)  # WPNAV_ACCEL_Z / 100


def test_px4_sih_z_is_its_velocity_loops_dipole_and_validates_per_step():
    # Recorded by `acquire` on PX4 SIH at its defaults (quick x/z, z kept; 2026-12-18). Its z
    # loop (MPC_Z_VEL_P/I_ACC 4 / 2 on SIH's drag of 1/s) is a lag pair of 0.88 with unit gain:
    # the dipole cuts the step error by 11 % here, and a first order in its place (K 0.91)
    # validated at 5.5 / 7.7 % (DIPOLE_STEP_GAIN). Led by its steps (STEP_LEAD) with the
    # pole free, the pole went to 8.3 s on the 5 s hold and K to 1.08; held within the hold,
    # that fit ends at its bound and is set aside.
    e, v = identified("px4_sih_z_quick", "z")
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert e["gain"] == pytest.approx(1.0, abs=0.03)  # the integrator's
    assert 0.8 < e["dipole_zero_s"] / e["dipole_pole_s"] < 0.95
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0


def test_px4_sih_z_on_another_tune_is_led_by_its_steps_where_the_sines_disagree():
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.3, SIH_WIND_N=1.5, SIH_WIND_E=1.0,
    # MPC_XY_VEL_I_ACC=0.8, MPC_Z_VEL_I_ACC=1.5, the commands timed by PX4's echo (quick x/z,
    # z kept; 2026-12-20). The sines' phase at 8 rad/s asks for a delay of 0.066 s, the
    # steps' rise for 0.026 s: fitted on both as their residuals come, the dipole
    # validated at 5.1 / 6.5 %; led by the steps (STEP_LEAD), at 2.7 / 3.1 %.
    e, v = identified("px4_sih_z_tune", "z")
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert e["delay_s"] < 0.045
    assert e["gain"] == pytest.approx(1.0, abs=0.05)  # the integrator's
    assert e["dipole_pole_s"] <= 4.0 + 0.1  # within the steps' hold: its gain is seen
    assert v["mean_mapd_pct"] <= 4.0 and v["max_mapd_pct"] <= 5.0


def test_px4_sih_x_on_a_light_tune_gets_its_pair_from_the_steps_leading():
    # Recorded by `acquire` on PX4 SIH with mass_kg=0.9, SIH_WIND_E=-1.2,
    # MPC_XY_VEL_P_ACC=2.4, MPC_Z_VEL_P_ACC=3.0, echo-timed (quick x/z, x kept; 2026-12-20),
    # after the steps-led candidate was written, on other data: before it, no candidate kept
    # a pair, and the first order (K 0.78) validated at 6.5 / 7.2 %.
    e, v = identified("px4_sih_x_light_tune", "x")
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert e["step_error"]["first_order_dipole"] < 0.3 * e["step_error"]["first_order"]
    assert 0.6 < e["dipole_zero_s"] / e["dipole_pole_s"] < 0.9
    assert v["mean_mapd_pct"] <= 4.5 and v["max_mapd_pct"] <= 5.5


def test_a_close_pair_that_cuts_the_step_error_is_kept_px4_sih_x_on_another_tune():
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.3, SIH_WIND_N=1.5, SIH_WIND_E=1.0,
    # MPC_XY_VEL_I_ACC=0.8 (quick x/z, x kept; 2026-12-18): the pair the steps show is close
    # (the joint fit's 1/1.07, under DIPOLE_MIN_RATIO; the steps and sines in turn 1/1.13;
    # led by the steps 1/1.10, kept as the best on the steps: 2.95 % against 4.0 % for the
    # turns), yet it cuts their error by more than half; the first order in its place
    # (K 0.90) validated at 7.0 / 7.9 %.
    e, v = identified("px4_sih_x_other_tune", "x")
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert 1.0 < e["dipole_pole_s"] / e["dipole_zero_s"] < 1.2
    assert e["step_error"]["first_order_dipole"] < 0.8 * e["step_error"]["first_order"]
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0


def test_px4_sih_x_keeps_the_steps_pair_when_the_sines_pull_it_to_the_bound():
    # Recorded by `acquire` on PX4 SIH at its defaults with the commands timed by PX4's echo
    # (quick x/z, x kept; 2026-12-20). The steps pin a pair near 13 s (a rise to 0.72 of the
    # command, a creep to about 0.9 over the 10 s hold); fitted again on sines and steps
    # together, the pair ran to its slowest bound (20 s, twice the hold), which had left no
    # pair and a first order of K 0.74 that validated at 10.1 / 10.7 %.
    from cotsuav.identification.slow_pair import AT_BOUND, SLOWEST_POLE_HOLDS

    e, v = identified("px4_sih_x_echo", "x")
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert 5.0 < e["dipole_pole_s"] < AT_BOUND * SLOWEST_POLE_HOLDS * 10.0
    assert 0.5 < e["dipole_zero_s"] / e["dipole_pole_s"] < 0.8
    assert e["step_error"]["first_order_dipole"] < 0.2 * e["step_error"]["first_order"]
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0


def test_through_arducopters_limiter_the_pair_is_judged_before_its_joint_fits(monkeypatch):
    # ArduCopter SITL's steps are shaped by its limiter, which the pair's fits leave out (for
    # their cost): the steps' own pair, judged through the limiter, does not beat the order,
    # so the joint fits are skipped; run anyway, they find no better pair and the model is
    # the same.
    import cotsuav.identification.by_steps as by_steps
    import cotsuav.identification.slow_pair as slow_pair

    calls = []
    joint = slow_pair._joint
    monkeypatch.setattr(slow_pair, "_joint", lambda *a: calls.append(1) or joint(*a))
    df = read_dataset(DATA / "arducopter_sitl_z_quick.parquet")
    judged = model_of(df)["axes"]["z"]
    assert judged["accel_limit_mps2"] is not None and calls == []
    fit_pair = by_steps.fit_slow_pair
    monkeypatch.setattr(by_steps, "fit_slow_pair", lambda *a: fit_pair(*a[:4]))
    unjudged = model_of(df)["axes"]["z"]
    assert len(calls) >= 2  # the joint fits ran
    assert unjudged["structure"] == judged["structure"]
    for key in ("num", "den", "delay_s", "accel_limit_mps2", "jerk_limit_mps3"):
        assert unjudged[key] == pytest.approx(judged[key], rel=1e-9), key


def test_arducopter_sitl_fast_z_tune_gets_its_limits_from_all_its_steps():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL_Z=300 (WPNAV_ACCEL=500, 2 m/s
    # wind from 45 deg; PSC_JERK_Z at its default 5 m/s^3), quick x/z, its z runs. The z steps
    # are S-curves of the jerk limit, their peaks 0.81-0.84 of the linear model's: none was
    # limited, the one limited sine left the limit unreached, and without a limiter the first
    # order validated at 13.5 / 14.8 %.
    e, v = identified("arducopter_sitl_z_fast_tune", "z")
    assert e["accel_limit_mps2"] == pytest.approx(3.0, rel=0.10)  # WPNAV_ACCEL_Z 300 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.25)  # PSC_JERK_Z
    fitted = sorted(e["limits_evidence"]["fitted_runs"])
    assert fitted == ["z-step-1", "z-step-1.125", "z-step-1.25"]
    assert v["mean_mapd_pct"] <= 3.0 and v["max_mapd_pct"] <= 4.0


def test_arducopter_sitl_x_through_its_limiter_is_led_by_its_steps():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=500 (WPNAV_ACCEL_Z=300, 2 m/s
    # wind from 45 deg), quick x/z, its x runs. The first order from the sines (K 0.953,
    # d 0.147 s) and the limits fitted holding it validated at 4.3 / 4.7 % where one first
    # order fitted to all three steps left 0.8 %: refitted led by the steps through the limiter,
    # its gain is the position-holding loop's 1 and the steps validate at 1.6 %. The tracking
    # loop led by them (velocity gain 2.03 1/s for PSC_VELXY_P 2, the reference lag 1.0 s for
    # a / j 0.95 s) halves that refit's step error: 0.95 / 1.13 -> 0.68 / 0.85 %.
    e, v = identified("arducopter_sitl_x_fast_tune", "x")
    assert e["structure"] == "tracking_loop"
    assert e["step_error"]["steps_led"] < 0.5 * e["step_error"]["first_order"]
    assert e["step_error"]["tracking_loop"] < 0.9 * e["step_error"]["steps_led"]
    assert e["velocity_gain_1_s"] == pytest.approx(2.0, rel=0.1)  # PSC_VELXY_P
    assert e["gain"] == pytest.approx(1.0, abs=0.02)
    # fitted with the linear part (steps_led): 4.66; held while it was refitted, 4.19
    assert e["accel_limit_mps2"] == pytest.approx(5.0, rel=0.1)  # WPNAV_ACCEL 500 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.2)  # PSC_JERK_XY (was 0.5)
    assert v["mean_mapd_pct"] <= 0.85 and v["max_mapd_pct"] <= 1.0  # led first order 0.95 / 1.1


def test_arducopter_sitl_limiter_lag_is_held_within_the_linear_parts():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=400, PSC_JERK_XY=4 (limiter lag
    # a / j 1.0 s), mass 2.8 kg, 6 m/s wind from 150 deg, turbulence 1.0, quick x/y/z; its x/y
    # runs. Its steps barely reach the limit, and along the limits' valley a limiter lag of
    # 9.5 s and the lead that divided it out fitted them as well: 4.74 m/s^2 with 0.5 m/s^3, the
    # old grid's floor. Held within the small-signal lag of the linear part (1.06 s), the
    # jerk is ArduCopter's and the limit moves toward the configured one.
    df = read_dataset(DATA / "arducopter_sitl_xy_jerk_tune.parquet")
    model = model_of(df)
    scores = validate(model, df)[0]["axes"]
    assert model["xy_shared"]
    e = model["axes"]["x"]
    lag = e["accel_limit_mps2"] / e["jerk_limit_mps3"]
    assert 0.75 * linear_lag(e) - 1e-9 <= lag <= linear_lag(e) + 1e-9
    assert e["jerk_limit_mps3"] == pytest.approx(4.0, rel=0.2)  # PSC_JERK_XY
    assert e["accel_limit_mps2"] == pytest.approx(4.0, rel=0.12)  # WPNAV_ACCEL 400 cm/s^2
    for axis in ("x", "y"):
        assert scores[axis]["mean_mapd_pct"] <= 1.5 and scores[axis]["max_mapd_pct"] <= 1.5


def test_arducopter_sitl_led_first_order_replaces_the_second_order_it_beats_by_far():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=450, PSC_JERK_XY=5, mass 2.5 kg,
    # 5 m/s wind from 30 deg, turbulence 0.8, quick x/y/z with the 2, 3 and 4.5 m/s x/y steps;
    # its x/y runs. The steps chose the second order (10 % under the first), which validated
    # at 3.2-3.3 %; the first order led by the steps cuts that order's step error 3.5 x
    # (1.1 / 1.2 %, 0.9 / 1.05 %), and the tracking loop led by them a little more.
    df = read_dataset(DATA / "arducopter_sitl_xy_big_step.parquet")
    model = model_of(df)
    scores = validate(model, df)[0]["axes"]
    e = model["axes"]["x"]
    assert model["xy_shared"] and e["structure"] == "tracking_loop"
    assert e["step_error"]["steps_led"] < 0.4 * e["step_error"]["second_order"]
    assert e["step_error"]["second_order"] < 0.9 * e["step_error"]["first_order"]
    assert e["accel_limit_mps2"] == pytest.approx(4.5, rel=0.1)  # WPNAV_ACCEL 450 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.2)  # PSC_JERK_XY
    for axis in ("x", "y"):
        assert scores[axis]["mean_mapd_pct"] <= 1.0 and scores[axis]["max_mapd_pct"] <= 1.2


def test_arducopter_sitl_z_limit_barely_reached_is_still_searched_for():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL_Z=350 (PSC_JERK_Z 5, so the
    # 2.5 m/s reversal of the 1.25 m/s step barely reaches the limit; WPNAV_ACCEL=600, 3 m/s
    # wind from 80 deg, turbulence 0.3), its shipped z steps and sines. The steps' peaks are
    # 0.91-0.92 of the linear model's: under a search threshold of 0.9 no limit was fitted, and
    # without one z came out a first-order dipole of K 1.21 that validated at 12.3 %.
    e, v = identified("arducopter_sitl_z_high_accel", "z")
    assert e["accel_limit_mps2"] == pytest.approx(3.5, rel=0.2)  # WPNAV_ACCEL_Z 350 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.2)  # PSC_JERK_Z
    assert e["gain"] == pytest.approx(1.0, abs=0.05)
    assert v["mean_mapd_pct"] <= 3.0 and v["max_mapd_pct"] <= 4.0


def test_arducopter_sitl_z_jerk_limited_onsets_are_searched_for_where_the_peaks_are_not_short():
    # Recorded by `acquire` on ArduCopter SITL, a random wide tune (2026-12-25, seed 3001:
    # WPNAV_ACCEL_Z=425, PSC_JERK_Z=7.31, PSC_ACCZ_P 0.37 / _I 0.41, 4.64 kg, 7.8 m/s wind
    # from 180 deg; quick x/y/z, z kept). The jerk limit slows the steps' onsets by about
    # 0.15 s but not their peaks (0.95-1.0 of the linear model's, above SEARCH_FRACTION):
    # no limit was fitted, and the linear tracking loop alone validated at 9.5 / 10.9 %.
    e, v = identified("arducopter_sitl_z_jerk_unreached", "z")
    evidence = e["limits_evidence"]
    steps = [r for r in evidence["runs"] if r["kind"] == "step"]
    assert min(r["peak_accel_mps2"] / r["linear_peak_accel_mps2"] for r in steps) > 0.95
    assert evidence["linear_steps_mapd_pct"] > 3 * SEARCH_MAPD_PCT
    assert e["accel_limit_mps2"] == pytest.approx(4.25, rel=0.2)  # WPNAV_ACCEL_Z 425 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(7.31, rel=0.2)  # PSC_JERK_Z
    assert v["mean_mapd_pct"] <= 2.5 and v["max_mapd_pct"] <= 3.0


@pytest.mark.parametrize(
    "name", ["arducopter_sitl_xy_slow_shaper", "arducopter_sitl_xy_slow_shaper_log"]
)
def test_arducopter_sitl_xy_slow_shaper_gets_its_limit_from_the_onsets(monkeypatch, name):
    # Recorded by `acquire` on ArduCopter SITL (quick x/y, 3 min 33 s) with WPNAV_ACCEL=763
    # behind PSC_JERK_XY=2.18 (a / j 3.5 s), PSC_VELXY_P/I/D=2.57/0.95/0.68,
    # ATC_RAT_RLL_P/PIT_P=0.16/0.128, ATC_ANG_RLL_P/PIT_P=4.99/5.44, 4.93 m/s of wind from
    # 291 deg, turbulence 0.4, mass_kg=3.84; and `import` of that flight's DataFlash log. Its
    # 2-4.5 m/s steps peak near 2 m/s^2, far below the limit: the least error of the limits
    # lies at the seam of the reached grid, and a dipole without a limiter absorbed the
    # shaper's lag (dataset y 9.7 / 15.8 %). From the onsets: 6.82 and 2.02 m/s^3 (log 7.52
    # and 2.16), x/y 1.4-1.5 / 1.8-2.0 %.
    df = read_dataset(DATA / f"{name}.parquet")
    model = model_of(df)
    scores = validate(model, df)[0]["axes"]
    for axis in "xy":
        e = model["axes"][axis]
        assert e["limits_evidence"]["set_by_onsets"]
        assert e["accel_limit_mps2"] == pytest.approx(7.63, rel=0.2)  # WPNAV_ACCEL
        assert e["jerk_limit_mps3"] == pytest.approx(2.18, rel=0.2)  # PSC_JERK_XY
        assert scores[axis]["mean_mapd_pct"] <= 2.0 and scores[axis]["max_mapd_pct"] <= 2.5
    monkeypatch.setattr(identify, "ONSET_LIMITS", False)
    without = model_of(df)
    unlimited = validate(without, df)[0]["axes"]
    for axis in "xy":
        assert without["axes"][axis]["accel_limit_mps2"] is None
        assert unlimited[axis]["mean_mapd_pct"] > 2 * scores[axis]["mean_mapd_pct"]
    assert max(unlimited[axis]["mean_mapd_pct"] for axis in "xy") > 5.0


@pytest.mark.parametrize(
    "name, max_pct",
    [("arducopter_sitl_z_slow_shaper", 1.5), ("arducopter_sitl_z_slow_shaper_log", 6.5)],
)
def test_arducopter_sitl_z_slow_shaper_gets_its_limit_from_the_onsets(monkeypatch, name, max_pct):
    # Recorded by `acquire` on ArduCopter SITL (quick z, 1 min 33 s) with WPNAV_ACCEL_Z=496
    # behind PSC_JERK_Z=2.92 (a / j 1.7 s), WPNAV_SPEED_UP/DN=266/189, PSC_VELZ_P=7.18,
    # PSC_ACCZ_P/I=0.55/0.44, 7.13 m/s of wind from 171 deg, turbulence 0.27, mass_kg=3.26;
    # and `import` of its DataFlash log. Its 1.25-1.5 m/s steps peak near a third of the
    # limit; without the onsets a dipole (log: a first order) without a limiter, 4.45 / 5.95 %
    # (log 8.82 / 15.11 %); from them 4.88 and 2.93 m/s^3, 0.71 / 0.89 % (log 4.55 and 2.89,
    # 3.63 / 5.74 %: PSC's 10 Hz velocity).
    df = read_dataset(DATA / f"{name}.parquet")
    model = model_of(df)
    e, v = model["axes"]["z"], validate(model, df)[0]["axes"]["z"]
    assert e["limits_evidence"]["set_by_onsets"]
    assert e["accel_limit_mps2"] == pytest.approx(4.96, rel=0.2)  # WPNAV_ACCEL_Z
    assert e["jerk_limit_mps3"] == pytest.approx(2.92, rel=0.2)  # PSC_JERK_Z
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= max_pct
    monkeypatch.setattr(identify, "ONSET_LIMITS", False)
    without = model_of(df)
    unlimited = validate(without, df)[0]["axes"]["z"]
    assert without["axes"]["z"]["accel_limit_mps2"] is None
    assert unlimited["mean_mapd_pct"] > 2 * v["mean_mapd_pct"]
    assert unlimited["max_mapd_pct"] > 2 * v["max_mapd_pct"]


def test_arducopter_sitl_z_reversal_reaches_a_high_limit_the_symmetric_steps_set_by_onsets(
    monkeypatch,
):
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL_Z=450, PSC_JERK_Z=5 (3 m/s
    # wind from 200 deg, turbulence 0.3), quick z: its sines, the 1-1.25 m/s steps out and
    # back and the reversal, up at 2.5 m/s and down at 1.5, each way in two stairs. Behind the
    # 5 m/s^3 jerk limit the 1.25 m/s step's 2.5 m/s reversal peaks near sqrt(2.5 * 5) =
    # 3.5 m/s^2 and reaches the limit; the symmetric steps do not, and only their onsets set
    # it (identify.ONSET_LIMITS): 3.93 m/s^2, the whole flight at 1.96 / 2.81 % on it. Without
    # the onsets no limit was found from them and the vehicle's authority stood in (1.05 m/s^2
    # up, 1.65 down: its small steps' ramps), which the reversal showed up: 4.1 / 9.6 %.
    df = read_dataset(DATA / "arducopter_sitl_z_reversal.parquet")
    run = "z-stairs-2.5-back-1.5"
    model = model_of(df)
    e, v = model["axes"]["z"], validate(model, df)[0]["axes"]["z"]
    assert run not in e["step_error"].get("steps_out_of_linear_range", {})
    assert e["accel_limit_mps2"] == pytest.approx(4.5, rel=0.12)  # WPNAV_ACCEL_Z 450 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.3)  # PSC_JERK_Z
    assert not e["limits_evidence"]["set_by_onsets"]  # reached by the reversal
    assert v["mean_mapd_pct"] <= 2.5 and v["max_mapd_pct"] <= 3.0
    symmetric = df[df["run"] != run]
    by_onsets = model_of(symmetric)
    onsets = by_onsets["axes"]["z"]
    assert onsets["limits_evidence"]["set_by_onsets"]
    assert onsets["accel_limit_mps2"] == pytest.approx(4.5, rel=0.2)
    assert onsets["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.3)
    scores = validate(by_onsets, df)[0]["axes"]["z"]
    assert scores["mean_mapd_pct"] <= 2.5 and scores["max_mapd_pct"] <= 3.0
    monkeypatch.setattr(identify, "ONSET_LIMITS", False)
    without = model_of(symmetric)
    limit = without["axes"]["z"]["accel_limit_mps2"]
    assert limit is None or limit < 0.8 * 4.5
    scores = validate(without, df)[0]["axes"]["z"]
    assert scores["max_mapd_pct"] > 2.5 * v["max_mapd_pct"]


def test_arducopter_sitl_x_limits_fitted_with_the_linear_part_read_the_configured_ones():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=600, PSC_JERK_XY=6 (mass 2.0 kg,
    # 3 m/s wind from 80 deg, turbulence 0.3), quick, its x runs with the campaign's 2, 3 and
    # 4.5 m/s steps. The limits fitted holding the linear part, and the linear part refitted
    # holding them, stopped at tau 0.945 s, 5.29 m/s^2 and 5.3 m/s^3 (-12 %); fitted together
    # (steps_led), tau 1.02 s, 6.14 and 6.1. The tracking loop led by the steps keeps them
    # (its reference lag, 1.02 s, is the first order's tau: the loop has no mean lag).
    e, v = identified("arducopter_sitl_x_high_accel", "x")
    assert e["structure"] == "tracking_loop"
    assert e["accel_limit_mps2"] == pytest.approx(6.0, rel=0.06)  # WPNAV_ACCEL 600 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(6.0, rel=0.1)  # PSC_JERK_XY
    assert e["time_constant_s"] == pytest.approx(1.02, abs=0.04)
    assert v["mean_mapd_pct"] <= 1.0 and v["max_mapd_pct"] <= 1.25  # led first order 1.15 / 1.5


def test_the_led_fits_intervals_are_their_own_and_hold_them():
    # The led first order's intervals were the sines' bootstrap, centred on their own first
    # order: K 1.013 against 0.90-0.99, tau 0.99 s against 0.80-0.94 s on this flight. Now
    # a led fit's own least squares is resampled over the sine and the step runs (here the
    # tracking loop's, led as the first order is).
    import numpy as np

    from cotsuav.identification.entry import fit_params
    from cotsuav.identification.fit import log_response

    df = read_dataset(DATA / "arducopter_sitl_x_high_accel.parquet")
    e = ModelIdentifier(n_bootstrap=100).fit(df).model_["axes"]["x"]
    assert e["structure"] == "tracking_loop" and e["bootstrap_draws"] == 100
    for key in ("gain", "time_constant_s", "delay_s"):
        lo, hi = e["ci95"][key]
        assert lo <= e[key] <= hi and hi - lo > 1e-3 * abs(e[key]), key
    assert e["ci95"]["gain"][1] - e["ci95"]["gain"][0] < 0.03  # the steps pin K to 1-2 %
    band = e["bode_band_95"]
    w = np.array(band["omega"])
    h = log_response(*fit_params(e), w)
    mag, phase = 20 / np.log(10) * h.real, np.degrees(h.imag)
    for key, value in (("gain_db", mag), ("phase_deg", phase)):
        low, high = np.array(band[key])
        assert np.all(low <= value + 1e-6) and np.all(value <= high + 1e-6), key


def test_arducopter_sitl_xy_fast_jerk_limits_are_not_read_as_a_rate_limit():
    # Recorded by `acquire` on ArduCopter SITL with WPNAV_ACCEL=550, PSC_JERK_XY=7
    # (WPNAV_ACCEL_Z=220, PSC_JERK_Z=4, mass 3.2 kg, 5 m/s wind from 300 deg, turbulence
    # 0.6), quick x/y/z, its x and y runs. With the limits held while the led first order was
    # refitted, a rate limit alone explained the steps best: 7.11 m/s^2 (+29 %), no jerk.
    e, v = identified("arducopter_sitl_xy_fast_jerk", "x")
    assert e["structure"] == "tracking_loop"  # led first order 1.16 / 1.45 %
    assert e["accel_limit_mps2"] == pytest.approx(5.5, rel=0.08)  # WPNAV_ACCEL 550 cm/s^2
    assert e["jerk_limit_mps3"] == pytest.approx(7.0, rel=0.2)  # PSC_JERK_XY
    assert v["mean_mapd_pct"] <= 1.0 and v["max_mapd_pct"] <= 1.0


def test_unshared_x_and_y_are_each_refitted_with_their_limits():
    # x and y alone are first fitted with the led first order's limits held (to decide the
    # sharing: 4.59 m/s^2 for x's 5.5 on this flight); told not to share, each is fitted again
    # with them.
    df = read_dataset(DATA / "arducopter_sitl_xy_fast_jerk.parquet")
    model = ModelIdentifier(n_bootstrap=0, share_xy=False).fit(df).model_
    assert model["xy_shared"] is False
    for axis in ("x", "y"):
        e = model["axes"][axis]
        assert e["accel_limit_mps2"] == pytest.approx(5.5, rel=0.08), axis  # WPNAV_ACCEL
        assert e["jerk_limit_mps3"] == pytest.approx(7.0, rel=0.2), axis  # PSC_JERK_XY
        assert "lti" in e and "paper" in e and "separate_fit" not in e


@pytest.mark.xfail(
    strict=True,
    reason="issue 10, open: the ULog's z sines read a faster loop than its steps show",
)
def test_px4_sih_ulog_z_of_a_random_tune_validates_within_the_acceptance():
    # `import` of the ULog of a quick x/z campaign on PX4 SIH (mass_kg=1.26, wind N -1.86 /
    # E -2.48, MPC_XY_VEL_P/I/D_ACC=1.79/0.856/0.289, MPC_Z_VEL_P/I_ACC=4.4/1.21,
    # MPC_TILTMAX_AIR=33, MPC_ACC_HOR=2.04, MC_ROLL_P/PITCH_P=6.59/6.52). Its dataset validates
    # at x 3.36 / 4.38, z 2.80 / 2.92 %; the log's x at 3.71 / 4.56 %, its z at 8.32 / 13.18 %
    # (a first order of tau 0.165 s: the log's steps pin down no slow pair, where the
    # dataset's put one of 3.38 / 3.56 s on the same fast pole, 0.18 s; the dataset's model
    # scores the log's steps at 5.37 / 7.44 %). Strict: it fails the suite once it passes.
    _, v = identified("px4_sih_xz_random_tune_ulog", "z")
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0


def test_px4_sih_ulog_x_of_the_same_random_tune_validates_within_the_acceptance():
    # The same ULog's x: a first order behind its tilt's authority, 3.71 / 4.56 %.
    _, v = identified("px4_sih_xz_random_tune_ulog", "x")
    assert v["mean_mapd_pct"] <= 5.0 and v["max_mapd_pct"] <= 10.0
