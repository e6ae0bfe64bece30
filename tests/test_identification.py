"""Identification checked on vehicles whose truth we know: the default method and the paper's."""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd
import pytest

from cotsuav.control.design import dominant_first_order
from cotsuav.dataset import iter_runs
from cotsuav.experiments import Campaign
from cotsuav.identification import ModelIdentifier, frequency_response, lti_check, lti_gate
from cotsuav.identification.parameters import cutoff_frequency
from cotsuav.validation import validate
from cotsuav.validation.validate import validate_runs
from cotsuav.vehicles import BuiltinParams

from .conftest import first_order, tf_dataset


def _model(df, **kw):
    return ModelIdentifier(**kw).fit(df).model_


def second_order(k: float, wn: float, zeta: float) -> ct.TransferFunction:
    return ct.tf([k * wn**2], [1.0, 2 * zeta * wn, wn**2])


@pytest.mark.parametrize("tau", [0.2, 0.6, 1.2, 2.0])
def test_default_method_recovers_first_order_within_2_percent(tau):
    k = 1.16
    df = tf_dataset({a: first_order(k, tau) for a in "xyz"}, noise=0.03)
    model = _model(df, n_bootstrap=0)
    for axis, e in model["axes"].items():
        assert e["structure"] == "first_order", axis
        assert e["gain"] == pytest.approx(k, rel=0.02), axis
        assert e["time_constant_s"] == pytest.approx(tau, rel=0.02), axis
        # No dead time but the half sample of the zero-order hold (dt = 0.02 s).
        assert e["delay_s"] < 0.02, axis


@pytest.mark.parametrize("delay", [0.1, 0.2, 0.3])
def test_a_dead_time_is_fitted_on_the_phase_within_20_ms(delay):
    df = tf_dataset({a: first_order(1.0, 0.4) for a in "xyz"}, noise=0.03, delay_s=delay)
    e = _model(df, n_bootstrap=0)["axes"]["x"]
    assert e["delay_s"] == pytest.approx(delay, abs=0.02)
    assert e["time_constant_s"] == pytest.approx(0.4, rel=0.02)
    # The paper's steps fit no delay.
    paper = _model(df, method="paper")["axes"]["x"]
    assert paper["delay_s"] == 0.0


@pytest.mark.parametrize(("wn", "zeta"), [(3.0, 0.4), (6.0, 0.7), (2.0, 1.3)])
def test_second_order_damping_and_natural_frequency_within_5_percent(wn, zeta):
    g = second_order(0.9, wn, zeta)
    df = tf_dataset({a: g for a in "xyz"}, noise=0.03, delay_s=0.1)
    e = _model(df, n_bootstrap=0)["axes"]["x"]
    assert e["structure"] == "second_order"
    assert e["natural_frequency_rad_s"] == pytest.approx(wn, rel=0.05)
    assert e["damping"] == pytest.approx(zeta, rel=0.05)
    assert e["gain"] == pytest.approx(0.9, rel=0.02)
    assert e["delay_s"] == pytest.approx(0.1, abs=0.02)
    # Chosen on held-out runs: the first order does clearly worse there.
    cv = e["held_out_error"]
    assert cv["second_order"] < 0.8 * cv["first_order"]
    assert ct.dcgain(ct.tf(e["num"], e["den"])) == pytest.approx(0.9, rel=0.02)


def test_the_steps_overrule_the_sines_order_when_they_prefer_the_other():
    # The rule alone: the sines' choice handed in as the first order on an under-damped
    # vehicle; both orders are fitted on the sines only, so the steps judge both held out.
    from cotsuav.identification.by_steps import STEP_ORDER_GAIN, structure_by_steps
    from cotsuav.identification.fit import fit_candidates
    from cotsuav.identification.identify import _arrays

    df = tf_dataset({a: second_order(1.0, 4.5, 0.5) for a in "xyz"}, noise=0.03, delay_s=0.1)
    g = frequency_response(df)
    g = g[g["axis"] == "z"]
    steps = [r for r in iter_runs(df) if r.axis == "z" and r.kind == "step"]
    full = fit_candidates(*_arrays(g), dipole=False)
    chosen, errors, authority = structure_by_steps(full["first_order"], full, _arrays(g), steps, {})
    assert authority == {}  # linear: no bound explains its steps better than their lead
    assert chosen.structure == "second_order"
    assert errors["second_order"] < STEP_ORDER_GAIN * errors["first_order"]
    assert chosen.params["zeta"] == pytest.approx(0.5, rel=0.05)
    assert chosen.params["wn"] == pytest.approx(4.5, rel=0.05)
    # On a first-order vehicle the second order gains nothing on the steps: the sines' stays.
    df = tf_dataset({a: first_order(1.0, 0.4) for a in "xyz"}, noise=0.03)
    g = frequency_response(df)
    g = g[g["axis"] == "z"]
    steps = [r for r in iter_runs(df) if r.axis == "z" and r.kind == "step"]
    full = fit_candidates(*_arrays(g), dipole=False)
    chosen, errors, authority = structure_by_steps(full["first_order"], full, _arrays(g), steps, {})
    assert authority == {}  # linear: no bound explains its steps better than their lead
    assert chosen.structure == "first_order"
    assert errors["second_order"] >= STEP_ORDER_GAIN * errors["first_order"]


def test_a_second_order_with_a_zero_is_chosen_by_the_steps_and_recovered():
    # A position loop around a velocity loop: a peak with little lag, which the second order
    # follows only with the wrong damping.
    k, wn, zeta, c = 1.0, 3.5, 0.35, 0.25
    zero = ct.tf([k * c * wn**2, k * wn**2], [1.0, 2 * zeta * wn, wn**2])
    lag = first_order(1.0, 0.5)
    df = tf_dataset({"x": lag, "y": lag, "z": zero}, noise=0.03, delay_s=0.05)
    e = _model(df, n_bootstrap=0)["axes"]["z"]
    err = e["step_error"]
    assert e["structure"] == "second_order_zero"
    assert err["second_order_zero"] < 0.1 * err["second_order"]
    assert e["gain"] == pytest.approx(k, rel=0.02)
    assert e["natural_frequency_rad_s"] == pytest.approx(wn, rel=0.05)
    assert e["damping"] == pytest.approx(zeta, rel=0.05)
    assert e["zero_time_constant_s"] == pytest.approx(c, rel=0.1)
    assert e["delay_s"] == pytest.approx(0.05, abs=0.02)
    assert e["relative_order"] == 1 and e["num"] == pytest.approx([k * c, k], rel=0.1)


def dipole(k: float, tau: float, slow: float, zero: float) -> ct.TransferFunction:
    """``K (1 + zero s) / ((1 + tau s)(1 + slow s))``."""
    return ct.tf([k * zero, k], [tau * slow, tau + slow, 1.0])


def velocity_pid_on_drag(kp: float, ki: float, kd: float, drag: float) -> ct.TransferFunction:
    """A velocity loop as PX4 closes it: ``a = kp e + ki int e - kd dv/dt`` (m/s^2) on a
    vehicle with linear drag ``drag`` (1/s), behind a 0.08 s attitude lag."""
    loop = ct.tf([kp, ki], [1.0 + kd, kp + drag, ki])
    return loop * ct.tf([1.0], [0.08, 1.0])


def test_px4s_velocity_loop_is_a_dipole_on_both_axes_from_the_autopilot_campaign():
    # PX4's defaults (MPC_XY_VEL_P/I/D_ACC 1.8, 0.4, 0.2; MPC_Z_VEL_P/I_ACC 4, 2) on SIH's drag
    # (SIH_KDV 1 N s/m on 1 kg): x is a pair of 0.69 (zero 4.5 s, pole 6.5 s), z one of 0.88
    # (zero 2 s, pole 2.3 s), both of unit gain: the integrator's.
    x = velocity_pid_on_drag(1.8, 0.4, 0.2, 1.0)
    z = velocity_pid_on_drag(4.0, 2.0, 0.0, 1.0)
    camp = Campaign.for_autopilot(axes=("x", "z"), quick=True)
    df = tf_dataset({"x": x, "y": x, "z": z}, camp, noise=0.01, delay_s=0.1)
    model = _model(df, n_bootstrap=0)
    report = validate(model, df)[0]["axes"]
    for axis, zero, slow in (("x", 4.5, 6.54), ("z", 2.0, 2.28)):
        e = model["axes"][axis]
        assert e["structure"] == "first_order_dipole", axis
        assert e["dipole_zero_s"] / e["dipole_pole_s"] == pytest.approx(zero / slow, rel=0.06)
        assert e["gain"] == pytest.approx(1.0, rel=0.06), axis
        err = e["step_error"]
        assert err["first_order_dipole"] < 0.5 * err["first_order"], (axis, err)
        assert report[axis]["mean_mapd_pct"] < 2.5, (axis, report[axis])


def test_a_slow_dipole_is_chosen_on_held_out_runs_and_recovered():
    # PX4 SIH's shape: a step rises with 0.25 s to 0.76 of its end value, then creeps 2.5 s.
    k, tau, slow, zero = 1.0, 0.25, 2.5, 1.9
    df = tf_dataset({a: dipole(k, tau, slow, zero) for a in "xyz"}, noise=0.03, delay_s=0.1)
    e = _model(df, n_bootstrap=0)["axes"]["x"]
    assert e["structure"] == "first_order_dipole"
    # Chosen on the step runs, held out of the sine fit: the first order does far worse there.
    err = e["step_error"]
    assert err["first_order_dipole"] < 0.2 * err["first_order"]
    assert e["gain"] == pytest.approx(k, rel=0.03)
    assert e["fast_time_constant_s"] == pytest.approx(tau, rel=0.05)
    assert e["dipole_pole_s"] == pytest.approx(slow, rel=0.15)
    assert e["dipole_zero_s"] / e["dipole_pole_s"] == pytest.approx(zero / slow, rel=0.05)
    assert e["delay_s"] == pytest.approx(0.1, abs=0.02)
    assert e["relative_order"] == 1
    assert ct.dcgain(ct.tf(e["num"], e["den"])) == pytest.approx(k, rel=0.03)
    steps = [r for r in iter_runs(df) if r.axis == "x" and r.kind == "step"]
    mapd = [row["mapd_pct"] for row in validate_runs(e, steps)]
    assert np.mean(mapd) < 3.0 and max(mapd) < 5.0
    # The design sees the loop's band: the first order K a / b with the fast tau.
    assert dominant_first_order(e) == pytest.approx(
        (e["gain"] * e["dipole_zero_s"] / e["dipole_pole_s"], e["fast_time_constant_s"])
    )


def test_without_steps_the_sines_choose_the_dipole_on_held_out_runs():
    k, tau, slow, zero = 1.0, 0.25, 2.5, 1.9
    df = tf_dataset({a: dipole(k, tau, slow, zero) for a in "xyz"}, noise=0.03)
    e = _model(df[df["kind"] == "sine"], n_bootstrap=0)["axes"]["x"]
    assert e["structure"] == "first_order_dipole"
    cv = e["held_out_error"]
    assert cv["first_order_dipole"] < 0.2 * min(cv["first_order"], cv["second_order"])
    assert e["gain"] == pytest.approx(k, rel=0.05)
    assert e["fast_time_constant_s"] == pytest.approx(tau, rel=0.05)


def test_a_pair_far_slower_than_the_steps_are_held_is_not_fitted():
    # b = 40 s against 6 s steps: a ramp, its time constant not in the data; the band's first
    # order (K a / b = 0.75) is what the runs show.
    df = tf_dataset({a: dipole(1.0, 0.3, 40.0, 30.0) for a in "xyz"}, noise=0.03)
    e = _model(df, n_bootstrap=0)["axes"]["x"]
    assert e["structure"] == "first_order"
    assert "first_order_dipole" not in e["step_error"]
    assert e["gain"] == pytest.approx(0.75, rel=0.03)
    assert e["time_constant_s"] == pytest.approx(0.3, rel=0.05)


def test_saturated_steps_are_named_and_kept_out_of_the_dipole():
    # y clips at 1.2 m/s: its 3 and 5 m/s steps fall short and are set aside, not fitted.
    g = first_order(1.0, 0.5)
    df = tf_dataset({a: g for a in "xyz"}, max_cmd_mps=(50.0, 1.2, 50.0))
    e = _model(df, n_bootstrap=0, share_xy=False)["axes"]["y"]
    assert e["structure"] == "first_order"
    assert set(e["step_error"]["steps_out_of_linear_range"]) == {"y-step-3", "y-step-5"}
    assert e["gain"] == pytest.approx(1.0, rel=0.02)


def test_a_step_still_ramping_at_its_acceleration_limit_is_kept_a_clipped_one_is_not():
    from scipy.signal import lfilter

    from cotsuav.dataset import Run
    from cotsuav.identification.slow_pair import step_gate
    from cotsuav.kinematics import shape_series

    dt, tau = 0.02, 0.3
    t = np.arange(0.0, 4.0, dt)
    k = dt / (tau + dt)

    def run(name: str, height: float, ref: np.ndarray) -> Run:
        cmd = np.where(t >= 1.0, height, 0.0)
        return Run(name, "step", "z", height, np.nan, t, cmd, lfilter([k], [1.0, k - 1.0], ref))

    small = run("small", 1.0, np.where(t >= 1.0, 1.0, 0.0))
    clipped = run("clipped", 2.5, np.where(t >= 1.0, 1.5, 0.0))  # flat at 0.6 of its step
    cmd = np.where(t >= 1.0, 2.5, 0.0)
    ramping = run("ramping", 2.5, shape_series(cmd, dt, np.array(0.5)))  # 0.5 m/s^2: 1.5 of 2.5
    kept, out = step_gate([small, clipped, ramping])
    assert [r.run for r in kept] == ["small", "ramping"]
    assert list(out) == ["clipped"] and "40% below" in out["clipped"]


def test_paper_method_reads_the_gain_low_and_both_are_reported():
    k, tau = 1.16, 0.75
    df = tf_dataset({a: first_order(k, tau) for a in "xyz"}, noise=0.03)
    default = _model(df, n_bootstrap=0)["axes"]["x"]
    paper = _model(df, method="paper")["axes"]["x"]
    joint = _model(df, method="paper", gain_method="joint")["axes"]["x"]
    # The paper's K is the magnitude at 0.4 rad/s: K / sqrt(1 + (0.4 * 0.75)^2), 4 % low.
    assert paper["gain"] == pytest.approx(k / np.hypot(1, 0.4 * tau), rel=0.01)
    assert default["paper"]["gain"] == pytest.approx(paper["gain"], rel=0.01)
    assert default["gain"] == pytest.approx(k, rel=0.02)
    assert joint["gain"] == pytest.approx(k, rel=0.02)


def test_builtin_vehicle_true_response_is_the_papers_model():
    df = tf_free_builtin()
    model = _model(df, n_bootstrap=0)
    assert model["xy_shared"] is True
    for axis, (k, tau) in {"x": (1.16, 0.75), "y": (1.16, 0.75), "z": (0.98, 0.30)}.items():
        e = model["axes"][axis]
        assert e["structure"] == "first_order", axis
        assert e["gain"] == pytest.approx(k, rel=0.02), axis
        assert e["time_constant_s"] == pytest.approx(tau, rel=0.02), axis
        assert 0.06 < e["delay_s"] < 0.11, axis
        assert e["lti"]["passed"], axis
    # The paper's steps read x's gain low on the same data (by about 1/sqrt(1 + 0.3^2)).
    assert model["axes"]["x"]["paper"]["gain"] < 0.97 * 1.16


def tf_free_builtin():
    from cotsuav.experiments.runner import acquire

    return acquire(Campaign.quick(), vehicle="builtin", seed=3)


def test_default_builtin_vehicle_passes_lti_and_shares_xy(quick_builtin):
    model = _model(quick_builtin, method="paper")
    assert model["xy_shared"] is True
    for axis, e in model["axes"].items():
        assert e["lti"]["passed"], axis
        assert e["relative_order"] == 1
        assert abs(e["slopes_db_per_decade"]["low"]) < 10
        assert e["lti"]["mean_peak_freq_deviation"] < 0.02


def test_intervals_contain_the_truth_and_are_tight():
    k, tau, d = 1.2, 0.5, 0.15
    df = tf_dataset({a: first_order(k, tau) for a in "xyz"}, noise=0.05, delay_s=d, seed=4)
    e = _model(df, n_bootstrap=100, seed=1, share_xy=False)["axes"]["x"]
    ci = e["ci95"]
    for name, truth in (("gain", k), ("time_constant_s", tau)):
        lo, hi = ci[name]
        assert lo < e[name] < hi, name
        assert lo < truth * 1.01 and hi > truth * 0.99, name  # the truth, within the noise
        assert hi - lo < 0.05 * truth, name
    lo, hi = ci["delay_s"]
    assert lo - 0.01 < d + 0.01 and hi + 0.01 > d  # 0.01 s: the zero-order hold's half sample
    band = e["bode_band_95"]
    assert len(band["omega"]) == len(band["gain_db"][0]) == len(band["phase_deg"][1])
    assert all(lo <= hi for lo, hi in zip(*band["gain_db"], strict=True))


def test_coherence_drops_with_noise():
    g = {a: first_order(1.0, 0.5) for a in "xyz"}
    clean = frequency_response(tf_dataset(g, noise=0.01))
    noisy = frequency_response(tf_dataset(g, noise=0.3))
    assert clean["coherence"].median() > 0.99
    assert noisy["coherence"].mean() < clean["coherence"].mean() - 0.05


def test_lti_gate_names_the_saturated_runs_and_keeps_them_out():
    # Saturation at 1.2 m/s clips the larger sines; the fit must use only the others.
    df = tf_dataset({a: first_order(1.0, 0.3) for a in "xyz"}, max_cmd_mps=1.2)
    fr = frequency_response(df)
    gate = lti_gate(fr)
    big = set(fr.loc[(fr["axis"] == "x") & (fr["amplitude"] > 1.5), "run"])
    small = set(fr.loc[(fr["axis"] == "x") & (fr["amplitude"] < 1.2), "run"])
    assert big and big <= set(gate)
    assert not small & set(gate)
    assert all(isinstance(why, str) and why for why in gate.values())
    model = _model(df, n_bootstrap=0, limits=False)  # the LTI gate alone
    assert set(model["excluded_runs"]) == set(gate)
    assert model["axes"]["x"]["gain"] == pytest.approx(1.0, rel=0.02)
    assert model["axes"]["x"]["time_constant_s"] == pytest.approx(0.3, rel=0.03)


def test_lti_check_flags_a_saturating_vehicle():
    df = tf_dataset({a: first_order(1.0, 0.3) for a in "xyz"}, max_cmd_mps=1.2)
    lti = lti_check(frequency_response(df))
    assert not lti["x"]["passed"]
    assert not lti["x"]["checks"]["gain_linearity"]
    assert lti["x"]["gain_spread"] > 0.3


def test_lti_check_flags_a_rate_limited_vehicle():
    params = BuiltinParams(rate_limit_mps2=(2.5, 2.5, 1.0))
    from cotsuav.experiments import acquire

    df = acquire(Campaign.quick(axes=("x",)), vehicle="builtin", params=params, seed=0)
    lti = lti_check(frequency_response(df))
    assert not lti["x"]["passed"]
    assert lti["x"]["gain_spread"] > 0.15


def test_x_and_y_differ_so_not_shared():
    df = tf_dataset(
        {"x": first_order(1.0, 0.5), "y": first_order(1.4, 0.5), "z": first_order(1.0, 0.3)}
    )
    model = _model(df, n_bootstrap=0)
    assert model["xy_shared"] is False
    assert model["axes"]["y"]["gain"] / model["axes"]["x"]["gain"] == pytest.approx(1.4, rel=0.03)
    assert model["xy_comparison"]["gain_rel_diff"] > 0.3


def test_symmetric_vehicle_shares_even_with_a_clipped_axis_run():
    # y clips at 1.2 m/s (its large sines fail the gate); x does not. Gated, they agree.
    g = first_order(1.0, 0.5)
    df = tf_dataset({a: g for a in "xyz"}, max_cmd_mps=(50.0, 1.2, 50.0))
    model = _model(df, n_bootstrap=0)
    assert model["excluded_runs"]
    assert all(r.startswith("y-") for r in model["excluded_runs"])
    assert model["xy_shared"] is True
    assert model["axes"]["x"]["gain"] == pytest.approx(1.0, rel=0.02)


def _second_order_entry(t1: float, t2: float, delay_s: float) -> dict:
    den = list(np.polymul([t1, 1.0], [t2, 1.0]))
    return {
        "structure": "second_order",
        "gain": 1.0,
        "time_constant_s": t1 + t2,
        "delay_s": delay_s,
        "num": [1.0],
        "den": den,
    }


def test_xy_sharing_compares_what_the_fits_predict_not_their_parameters():
    from cotsuav.identification.sharing import compare_xy

    # Both axes measured alike at four frequencies (the data agree).
    fr = pd.DataFrame(
        [
            {"run": f"{a}-{w}", "axis": a, "omega": w, "gain_db": -w, "phase_deg": -20 * w}
            for a in "xy"
            for w in (0.5, 1.0, 2.0, 4.0)
        ]
    )
    # Two real poles and a dead time trade along a ridge: 40 ms apart in delay, the steps
    # within 3 % of each other.
    x = _second_order_entry(0.30, 0.12, 0.10)
    y = _second_order_entry(0.37, 0.03, 0.14)
    c = compare_xy(fr, {"x": x, "y": y}, set())
    assert c["delay_diff_s"] == pytest.approx(0.04)
    assert c["step_rel_diff"] < 0.03
    assert c["data_say_shared"] is True
    # The same lag 60 ms later: its step is 18 % behind at the steepest point (0.06 / 0.3 e^0).
    late = {**y, "den": [0.3, 1.0], "delay_s": 0.16}
    c = compare_xy(fr, {"x": {**y, "den": [0.3, 1.0], "delay_s": 0.10}, "y": late}, set())
    assert c["step_rel_diff"] == pytest.approx(1 - np.exp(-0.06 / 0.3), abs=0.005)
    assert c["data_say_shared"] is False


def test_second_order_vehicle_gives_relative_order_two_the_papers_way():
    g = ct.tf([1.0], np.polymul([0.75, 1.0], [0.25, 1.0]))
    df = tf_dataset({"x": g, "y": g, "z": g}, noise=0.01)
    e = _model(df, method="paper")["axes"]["x"]
    assert e["relative_order"] == 2
    assert e["structure"] == "second_order"
    assert -50 < e["slopes_db_per_decade"]["high"] < -30
    assert e["time_constants_s"][0] == pytest.approx(0.75, rel=0.1)
    # The default method's two real poles (zeta > 1).
    d = _model(df, n_bootstrap=0)["axes"]["x"]
    assert d["structure"] == "second_order"
    assert d["time_constants_s"] == pytest.approx([0.75, 0.25], rel=0.05)


def test_cutoff_frequency_interpolates_in_log_frequency():
    w = np.array([1.0, 10.0])
    db = np.array([0.0, -6.0])
    # -3 dB is halfway in dB, so halfway in log10(w): sqrt(10).
    assert cutoff_frequency(w, db) == pytest.approx(np.sqrt(10.0))
    assert cutoff_frequency(w, np.array([0.0, -1.0])) is None


def test_model_file_round_trip_gives_the_linear_part_and_the_limits_beside_it(tmp_path):
    from cotsuav.experiments import acquire
    from cotsuav.identification import load_axes, load_model, write_model

    params = BuiltinParams(rate_limit_mps2=(2.0, 2.0, 1.0), jerk_limit_mps3=(6.0, 6.0, 4.0))
    df = acquire(
        Campaign.for_autopilot(axes=("x",), quick=True), vehicle="builtin", params=params, seed=2
    )
    model = _model(df, n_bootstrap=20)
    path = write_model(model, tmp_path / "m.json")
    axes = load_axes(path)
    e = model["axes"]["x"]
    assert ct.dcgain(axes["x"].tf) == pytest.approx(e["gain"], rel=1e-9)
    assert ct.dcgain(load_model(path)["x"]) == pytest.approx(e["gain"], rel=1e-9)
    assert axes["x"].delay_s == pytest.approx(e["delay_s"])
    assert axes["x"].accel_limit_mps2 == pytest.approx(2.0, rel=0.2)
    assert e["gain"] == pytest.approx(1.16, rel=0.05)


@pytest.mark.parametrize(
    "structure, params",
    [
        ("first_order", {"gain": 0.9, "tau": 0.4, "delay": 0.1}),
        ("second_order", {"gain": 1.1, "wn": 4.0, "zeta": 0.5, "delay": 0.05}),
        ("second_order_zero", {"gain": 1.0, "wn": 4.5, "zeta": 0.4, "zero": 0.1, "delay": 0.2}),
        ("first_order_dipole", {"gain": 1.0, "tau": 0.4, "slow": 6.5, "zero": 4.5, "delay": 0.0}),
    ],
)
def test_model_file_fields_give_back_the_fit(structure, params):
    from cotsuav.identification.entry import fit_params, linear_entry, named
    from cotsuav.identification.fit import Fit, response

    fit = Fit(structure, params, 0.0)
    entry = {"structure": structure, **named(fit)}
    own = {
        "first_order": set(),
        "second_order": {"natural_frequency_rad_s", "damping"},
        "second_order_zero": {"natural_frequency_rad_s", "damping", "zero_time_constant_s"},
        "first_order_dipole": {"fast_time_constant_s", "dipole_pole_s", "dipole_zero_s"},
    }[structure]
    assert set(entry) == {"structure", "gain", "time_constant_s", "delay_s"} | own
    back = fit_params(entry)
    assert back is not None and back[0] == structure
    assert back[1] == pytest.approx(params, rel=1e-12)
    # the simulation's transfer function is the fit's response
    lin = linear_entry(fit)
    w = np.array([0.3, 1.0, 3.0])
    g = ct.tf(lin["num"], lin["den"])(1j * w) * np.exp(-1j * w * lin["delay_s"])
    assert g == pytest.approx(response(structure, params, w), rel=1e-9)
    assert fit_params({"gain": 1.0, "num": [1.0], "den": [1.0, 1.0]}) is None  # hand-made
