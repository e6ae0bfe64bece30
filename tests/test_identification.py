"""The paper's identification framework, checked on vehicles whose truth we know."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from cotsuav.experiments import Campaign
from cotsuav.identification import ModelIdentifier, frequency_response, lti_check
from cotsuav.identification.parameters import cutoff_frequency
from cotsuav.vehicles import BuiltinParams

from .conftest import first_order, tf_dataset


def _model(df, **kw):
    return ModelIdentifier(**kw).fit(df).model_


def test_exact_first_order_with_noise_recovered_within_2_percent():
    # tau = 0.3 s: at w_l = 0.4 rad/s the paper's K reading is biased by
    # 1/sqrt(1 + 0.12^2) - 1 = -0.7 %, well inside 2 %.
    k, tau = 1.5, 0.3
    df = tf_dataset({a: first_order(k, tau) for a in "xyz"}, noise=0.03)
    for axis, e in _model(df)["axes"].items():
        assert e["structure"] == "first_order", axis
        assert e["gain"] == pytest.approx(k, rel=0.02)
        assert e["time_constant_s"] == pytest.approx(tau, rel=0.02)


def test_joint_gain_method_removes_the_low_frequency_bias():
    k, tau = 1.16, 0.75
    df = tf_dataset({a: first_order(k, tau) for a in "xyz"}, noise=0.03)
    paper = _model(df)["axes"]["x"]
    joint = _model(df, gain_method="joint")["axes"]["x"]
    # The paper's K is the magnitude at 0.4 rad/s: K / sqrt(1 + (0.4 * 0.75)^2).
    assert paper["gain"] == pytest.approx(k / np.hypot(1, 0.4 * tau), rel=0.01)
    assert joint["gain"] == pytest.approx(k, rel=0.02)
    assert joint["time_constant_s"] == pytest.approx(tau, rel=0.02)


def test_second_order_vehicle_gives_relative_order_two():
    g = ct.tf([1.0], np.polymul([0.75, 1.0], [0.25, 1.0]))
    df = tf_dataset({"x": g, "y": g, "z": g}, noise=0.01)
    e = _model(df)["axes"]["x"]
    assert e["relative_order"] == 2
    assert e["structure"] == "second_order"
    assert -50 < e["slopes_db_per_decade"]["high"] < -30
    assert e["time_constants_s"][0] == pytest.approx(0.75, rel=0.1)


def test_default_builtin_vehicle_passes_lti_and_shares_xy(quick_builtin):
    model = _model(quick_builtin)
    assert model["xy_shared"] is True
    for axis, e in model["axes"].items():
        assert e["lti"]["passed"], axis
        assert e["relative_order"] == 1
        assert abs(e["slopes_db_per_decade"]["low"]) < 10
        assert e["lti"]["mean_peak_freq_deviation"] < 0.02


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
    model = _model(df)
    assert model["xy_shared"] is False
    assert model["axes"]["y"]["gain"] / model["axes"]["x"]["gain"] == pytest.approx(1.4, rel=0.03)


def test_cutoff_frequency_interpolates_in_log_frequency():
    w = np.array([1.0, 10.0])
    db = np.array([0.0, -6.0])
    # -3 dB is halfway in dB, so halfway in log10(w): sqrt(10).
    assert cutoff_frequency(w, db) == pytest.approx(np.sqrt(10.0))
    assert cutoff_frequency(w, np.array([0.0, -1.0])) is None
