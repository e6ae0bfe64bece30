"""The tracking loop: an autopilot's position controller following its shaped reference with
the reference's acceleration fed forward (cotsuav.identification.fit, ``tracking_loop``)."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest

from cotsuav.dataset import read_dataset
from cotsuav.identification import ModelIdentifier
from cotsuav.identification.fit import PACKED, _jacobian, pack, response, sine_residual
from cotsuav.identification.transfer import (
    denominator,
    equivalent_time_constant,
    numerator,
    tracking_stable,
)
from cotsuav.validation import validate

from .flown import campaign_flown_by

DATA = Path(__file__).parent / "data"
LOOP = {"gain": 1.0, "accel_lag": 0.12, "kv": 2.0, "kp": 1.0, "lag": 0.5, "delay": 0.05}


def test_the_loop_is_its_feedback_law_and_tracks_with_no_mean_lag():
    # s (1 + T s) v = s r + (kv + kv kp / s)(r - v), built from python-control's blocks
    p = LOOP
    s = control.tf("s")
    plant = 1 / (s * (1 + p["accel_lag"] * s))
    pi = p["kv"] + p["kv"] * p["kp"] / s
    loop = control.minreal((s + pi) * plant / (1 + pi * plant), verbose=False)
    lagged = loop / (1 + p["lag"] * s)
    w = np.logspace(-1, 1.3, 9)
    ours = response("tracking_loop", p, w) * np.exp(1j * w * p["delay"])
    assert np.allclose(ours, lagged(1j * w), rtol=1e-9)
    tf = control.tf(numerator("tracking_loop", p), denominator("tracking_loop", p))
    assert np.allclose(tf(1j * w), ours, rtol=1e-9)
    assert control.dcgain(tf) == pytest.approx(1.0, rel=1e-12)
    # no mean lag of its own: the first moment is the reference lag's
    assert equivalent_time_constant("tracking_loop", p) == pytest.approx(0.5)
    # stable exactly while T kp < 1 (Routh on T s^3 + s^2 + kv s + kv kp)
    for kp, stable in ((8.0, True), (8.4, False)):
        q = {**p, "kp": kp}
        poles = np.roots(denominator("tracking_loop", q))
        assert tracking_stable(q) is stable and bool(np.all(poles.real < 0)) is stable


def test_the_loops_jacobian_is_the_residuals_derivative():
    w = np.logspace(-0.5, 1.2, 8)
    log_h = np.log(response("tracking_loop", LOOP, w)) + 0.02 - 0.01j
    weight = np.linspace(0.5, 1.0, len(w))
    f = sine_residual("tracking_loop", w, log_h, weight)
    x = pack("tracking_loop", LOOP)
    step = 1e-6
    numeric = np.stack(
        [(f(x + step * e) - f(x - step * e)) / (2 * step) for e in np.eye(len(x))], 1
    )
    assert len(x) == len(PACKED["tracking_loop"])
    assert np.allclose(_jacobian("tracking_loop", w, weight)(x), numeric, atol=1e-6)


def _tracking_campaign(seed: int = 5):
    """The autopilot campaign's x commands flown by the loop behind a 2 m/s^2, 4 m/s^3 shaper
    (its small-signal lag a / j the loop's 0.5 s), with 1 cm/s of noise, sampled at 25 Hz."""
    truth = {
        "num": numerator("tracking_loop", LOOP),
        "den": denominator("tracking_loop", LOOP),
        "gain": 1.0,
        "delay_s": LOOP["delay"],
        "accel_limit_mps2": 2.0,
        "jerk_limit_mps3": 4.0,
    }
    # on the step fits' own 0.04 s grid (STEP_FIT_DT_S): the shaper simulated on a coarser
    # grid than the data's leads it (by 0.03 s at 90 % of a 1 m/s step here)
    return campaign_flown_by(truth, "x", noise_mps=0.01, seed=seed, every=2)


def test_a_tracking_loop_behind_a_shaper_is_identified_back():
    df = _tracking_campaign()
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    e = model["axes"]["x"]
    assert e["structure"] == "tracking_loop"
    assert e["gain"] == pytest.approx(1.0, rel=0.02)
    assert e["velocity_gain_1_s"] == pytest.approx(2.0, rel=0.1)
    assert e["position_gain_1_s"] == pytest.approx(1.0, rel=0.1)
    assert e["accel_lag_s"] == pytest.approx(0.12, rel=0.25)
    assert e["reference_lag_s"] == pytest.approx(0.5, rel=0.1)
    assert e["delay_s"] == pytest.approx(0.05, abs=0.02)
    assert e["accel_limit_mps2"] == pytest.approx(2.0, rel=0.1)
    assert e["jerk_limit_mps3"] == pytest.approx(4.0, rel=0.2)
    err = e["step_error"]
    kept_before = min(v for k, v in err.items() if k != "tracking_loop" and isinstance(v, float))
    assert err["tracking_loop"] < 0.5 * kept_before
    assert validate(model, df)[0]["axes"]["x"]["mean_mapd_pct"] <= 1.0


def test_arducopter_sitl_slow_z_velocity_loop_is_a_tracking_loop_and_reads_its_limit():
    # Recorded by `acquire` on ArduCopter SITL with a random tune (WPNAV_ACCEL=355,
    # WPNAV_ACCEL_Z=496, PSC_JERK_XY=2.8, PSC_JERK_Z=10.1, PSC_VELXY_P=1.91, PSC_VELZ_P=3.82,
    # mass 4.65 kg, 3.2 m/s wind from 220 deg, turbulence 0.29), quick x/y/z; its z runs.
    # The sines' second order (K 1.04, wn 4.0, zeta 1.19) and the limits fitted on it, 6.98
    # m/s^2 (+41 %), validated at 5.2 / 6.0 %; the first order led by the steps at 4.35 / 4.4 %
    # with 3.55 m/s^2 (-28 %). The tracking loop led by the steps cuts their error 20 x.
    df = read_dataset(DATA / "arducopter_sitl_z_slow_velocity_loop.parquet")
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    e = model["axes"]["z"]
    assert e["structure"] == "tracking_loop"
    assert e["step_error"]["tracking_loop"] < 0.1 * e["step_error"]["second_order"]
    assert e["accel_limit_mps2"] == pytest.approx(4.96, rel=0.2)  # WPNAV_ACCEL_Z
    assert e["jerk_limit_mps3"] == pytest.approx(10.1, rel=0.2)  # PSC_JERK_Z
    assert e["gain"] == pytest.approx(1.0, abs=0.02)  # the position loop's integral
    v = validate(model, df)[0]["axes"]["z"]
    assert v["mean_mapd_pct"] <= 2.0 and v["max_mapd_pct"] <= 2.5


def test_the_design_takes_the_loops_rise_not_its_first_moment():
    from cotsuav.control.design import dominant_first_order, model_summary, rise_time_constant
    from cotsuav.identification.fit import Fit
    from cotsuav.identification.identify import axis_entry

    first = axis_entry(Fit("first_order", {"gain": 0.9, "tau": 0.4, "delay": 0.1}, 0.0), {}, None)
    assert rise_time_constant(first) == pytest.approx(0.4, abs=1e-3)
    # ArduCopter SITL z, random tune 107: a weak position loop (kp at its bound) whose slow
    # pole-zero pair hides the velocity loop's lag from the first moment (its reference lag)
    weak = {"gain": 0.938, "accel_lag": 0.277, "kv": 1.19, "kp": 0.05, "lag": 0.063, "delay": 0.0}
    entry = axis_entry(Fit("tracking_loop", weak, 0.0), {}, None)
    assert entry["time_constant_s"] == pytest.approx(0.063)
    with pytest.warns(UserWarning, match="63% rise"):
        gain, tau = dominant_first_order(entry, "z")
    assert gain == pytest.approx(0.938) and tau == pytest.approx(0.30, abs=0.01)
    model = {"axes": {a: entry for a in "xyz"}}
    assert model_summary(model)["z"] == {"gain": gain, "time_constant_s": tau}


def test_the_report_shows_the_loops_own_parameters(tmp_path):
    import json

    from rich.console import Console

    from cotsuav.report.html import write_report
    from cotsuav.report.tables import model_table

    entry = {"structure": "tracking_loop", "gain": 1.0, "time_constant_s": 0.5, "delay_s": 0.05}
    entry.update(
        {"velocity_gain_1_s": 2.0, "position_gain_1_s": 1.0, "accel_lag_s": 0.12},
        num=numerator("tracking_loop", LOOP),
        den=denominator("tracking_loop", LOOP),
        lti={"passed": True, "mean_peak_freq_deviation": 0.0, "gain_spread": 0.0},
    )
    model = {"schema": "cotsuav.model/2", "method": "default", "axes": {"x": entry}}
    console = Console(record=True, width=200)
    console.print(model_table(model))
    assert "kv 2.00 / kp 1.00 1/s, T 0.120 s" in console.export_text()
    (tmp_path / "model.json").write_text(json.dumps(model))
    html = write_report(tmp_path).read_text()
    assert "kv 2.00 / kp 1.00 1/s, T 0.120 s" in html
