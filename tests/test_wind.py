from __future__ import annotations

import numpy as np
import pytest

from cotsuav.wind import DrydenWind, dryden_parameters


def test_mean_wind_direction_is_where_it_blows_from():
    # A West wind (from 270 deg) blows towards the East: +x in ENU.
    w = DrydenWind(3.0, 270.0, intensity=0.0)
    np.testing.assert_allclose(w.step()[0], [3.0, 0.0, 0.0], atol=1e-12)
    # A North wind blows towards the South: -y.
    w = DrydenWind(2.0, 0.0, intensity=0.0)
    np.testing.assert_allclose(w.step()[0], [0.0, -2.0, 0.0], atol=1e-12)


def test_gust_intensity_matches_mil_f_8785c_sigmas():
    speed, alt = 5.0, 6.0
    params = dryden_parameters(alt, speed)
    # sigma_w = 0.1 W20; sigma_u = sigma_w / (0.177 + 0.000823 h_ft)^0.4
    h_ft = alt / 0.3048
    assert params["w"][0] == pytest.approx(0.5)
    assert params["u"][0] == pytest.approx(0.5 / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert params["w"][1] == pytest.approx(alt)
    w = DrydenWind(speed, 90.0, n=50, altitude_m=alt, seed=3)
    gust = np.array([w.step() - w.mean for _ in range(6000)])[1000:]  # (t, n, 3)
    # East wind: along-wind is -x, cross-wind is y.
    assert gust[:, :, 0].std() == pytest.approx(params["u"][0], rel=0.08)
    assert gust[:, :, 1].std() == pytest.approx(params["v"][0], rel=0.08)
    assert gust[:, :, 2].std() == pytest.approx(params["w"][0], rel=0.08)
    assert abs(gust.mean()) < 0.05


def test_gusts_are_low_pass_with_the_dryden_time_scale():
    w = DrydenWind(5.0, 270.0, n=20, altitude_m=3.0, seed=1, dt=0.02)
    u = np.array([w.step()[:, 0] - 5.0 for _ in range(20000)])
    tau = dryden_parameters(3.0, 5.0)["u"][1] / 5.0
    lag = int(round(tau / 0.02))
    # First-order filter: autocorrelation exp(-1) at one time constant.
    r = np.mean([np.corrcoef(u[:-lag, i], u[lag:, i])[0, 1] for i in range(20)])
    assert r == pytest.approx(np.exp(-1), abs=0.08)
