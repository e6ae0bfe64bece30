"""The vehicle's own acceleration authority: simulated in the whole-axis chain, fitted where
no command shaping is found (cotsuav.identification.authority)."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cotsuav.dataset import iter_runs, read_dataset
from cotsuav.errors import ModelError
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification import ModelIdentifier
from cotsuav.identification.hammerstein import simulate_axis, simulate_runs
from cotsuav.validation import validate

from .flown import campaign_flown_by

DATA = Path(__file__).parent / "data"
FIRST = {"num": [0.95], "den": [0.15, 1.0], "gain": 0.95, "delay_s": 0.05}


def test_a_saturated_first_order_rises_and_falls_at_its_bounds_then_is_the_first_order():
    dt = 0.01
    t = np.arange(0.0, 6.0, dt)
    u = np.where(t >= 1.0, 2.0, 0.0) - np.where(t >= 3.5, 3.0, 0.0)  # 0 -> 2 -> -1 m/s
    free = simulate_axis(FIRST, t, u)
    assert np.array_equal(simulate_axis({**FIRST, "authority_up_mps2": None}, t, u), free)
    y = simulate_axis({**FIRST, "authority_up_mps2": 2.5, "authority_down_mps2": 8.0}, t, u)
    a = np.diff(y) / dt
    assert a.max() == pytest.approx(2.5, rel=1e-9) and a.min() == pytest.approx(-8.0, rel=1e-9)
    # the climb rides its bound until the first order asks less, (1.9 - x) / 0.15 s < 2.5:
    # (1.9 - 2.5 * 0.15) / 2.5 = 0.61 s ...
    rising = (t > 1.0) & (t < 3.5)
    assert np.sum(np.isclose(a[rising[:-1]], 2.5)) * dt == pytest.approx(0.61, abs=0.015)
    # ... then ends on the first order's exponential: the same decay, later
    late = (t > 2.5) & (t < 3.5)
    gap = 1.9 - y[late]
    assert np.allclose(np.diff(np.log(gap)) / dt, -1 / 0.15, rtol=1e-6)
    assert np.all(np.abs(free - y) <= 1.9 + 1e-9) and np.max(np.abs(free - y)) > 0.5


def clipped_recursion(drive, c, x0, rise, fall, spent=0.0):
    """The authority's recursion in numpy, a clip per sample, its bounds less ``spent`` times
    the state (what the loop in Python floats must equal bit for bit)."""
    y, x = np.empty_like(drive), np.array(x0, dtype=float)
    for k in range(len(drive)):
        y[k] = x
        x = x + np.clip(drive[k] - c * x, fall - spent * x, rise - spent * x)
    return y


@pytest.mark.parametrize(
    ("up", "down", "drag"),
    [(2.5, 8.0, None), (None, 1.0, None), (0.7, None, None), (None, None, None), (2.5, 8.0, 0.8)],
)
def test_the_saturated_first_order_is_the_clipped_recursion_bit_for_bit(up, down, drag):
    from cotsuav.identification.hammerstein import _saturated_first_order

    dt, tau, g = 0.02, 0.4, 0.95
    rng = np.random.default_rng(3)
    u = np.cumsum(rng.normal(size=(900, 5)), axis=0) * 0.08
    u[400:, 4] = np.nan  # a NaN carries on in its column alone, as through np.clip
    y0 = rng.normal(size=5)
    first = (np.array([0.0, g]), np.array([tau, 1.0]))
    y = _saturated_first_order(*first, dt, u, y0, up, down, drag)
    pole = np.exp(-dt / tau)
    rise = np.inf if up is None else up * dt
    fall = -np.inf if down is None else -down * dt
    spent = 0.0 if drag is None else drag * dt
    ref = clipped_recursion((1.0 - pole) * g * u, 1.0 - pole, g * y0, rise, fall, spent)
    assert np.array_equal(y, ref, equal_nan=True)
    assert np.isnan(y[401:, 4]).all() and np.isfinite(y[:, :4]).all()
    moves = np.diff(y[:, :4], axis=0)
    if up is not None and drag is None:  # the bound is reached, not only respected
        assert moves.max() == pytest.approx(up * dt, rel=1e-12)


def test_a_drag_levels_a_step_where_it_spends_the_bound_and_brakes_the_reversal():
    # Up 3 and down 7.4 m/s^2 at rest less 0.79 /s of drag: a 5 m/s step (its first order
    # asks 5) levels at up / c = 3.80 m/s, and the reversal to -1 m/s brakes at first at
    # down + c v = 7.4 + 3.0 = 10.4 m/s^2 (the drag helps it), then at 7.4 - 0.79 |v|
    # past rest... bounded by down + c v whatever the sign of v.
    dt = 0.005
    t = np.arange(0.0, 16.0, dt)
    u = np.where(t >= 1.0, 5.0, 0.0) - np.where(t >= 11.0, 6.0, 0.0)
    entry = {"num": [1.0], "den": [0.45, 1.0], "gain": 1.0, "delay_s": 0.0}
    entry.update(authority_up_mps2=3.0, authority_down_mps2=7.4, authority_drag_per_s=0.79)
    y = simulate_axis(entry, t, u)
    assert y[t < 11.0][-1] == pytest.approx(3.0 / 0.79, rel=2e-3)
    assert y.max() <= 3.0 / 0.79 + 1e-9
    a = np.diff(y) / dt
    v = y[:-1]
    assert np.all(a <= 3.0 - 0.79 * v + 1e-9) and np.all(a >= -7.4 - 0.79 * v - 1e-9)
    after = t[:-1] >= 11.0
    assert -a[after].min() == pytest.approx(7.4 + 3.0, rel=2e-3)
    # without the drag the same step rides 3 m/s^2 on to the first order's 5 m/s
    plain = simulate_axis({**entry, "authority_drag_per_s": None}, t, u)
    assert plain[t < 11.0][-1] == pytest.approx(5.0, rel=1e-3)
    assert -np.min(np.diff(plain)) / dt == pytest.approx(7.4, rel=1e-9)


def test_a_dipole_behind_its_authority_creeps_as_the_dipole_and_rises_at_its_bound():
    # K (a s + 1) / ((tau s + 1)(b s + 1)) with a 2 m/s^2 climb bound: its lead-lag acts
    # first and the bound on its fast first order, so the velocity rises at 2 m/s^2 exactly;
    # a step too small to reach the bound is the linear dipole's response.
    from cotsuav.identification.hammerstein import authority_parts

    K, tau, b, a = 1.0, 0.2, 4.0, 3.4
    dip = {"num": [K * a, K], "den": [tau * b, tau + b, 1.0], "gain": K, "delay_s": 0.0}
    g, fast, lead_lag = authority_parts(np.array(dip["num"]), np.array(dip["den"]))
    assert (g, fast, *lead_lag) == pytest.approx((K, tau, a, b))
    assert authority_parts(np.array([1.0]), np.array([0.1, 0.6, 1.0])) is None  # no zero
    assert authority_parts(np.array([0.5, 1.0]), np.array([0.1, 0.2, 1.0])) is None  # complex
    dt = 0.01
    t = np.arange(0.0, 12.0, dt)
    small = np.where(t >= 1.0, 0.2, 0.0)  # the fast part asks at most 0.2 * 0.85 / 0.2 s
    bound = {**dip, "authority_up_mps2": 2.0}
    linear = simulate_axis(dip, t, small)
    # (its two parts are discretized apart: the same to within 1e-4 of a 0.2 m/s step)
    assert np.allclose(simulate_axis(bound, t, small), linear, rtol=0, atol=1e-4)
    # the dipole's step response, its slow residue (b - a) / (b - tau) creeping out over b
    late = t[-1] - 1.0
    assert linear[-1] == pytest.approx(
        0.2 * (1 - (b - a) / (b - tau) * np.exp(-late / b)), rel=1e-3
    )
    big = np.where(t >= 1.0, 3.0, 0.0)
    y = simulate_axis(bound, t, big)
    assert np.max(np.diff(y)) / dt == pytest.approx(2.0, rel=1e-6)
    free = simulate_axis(dip, t, big)
    assert np.max(np.diff(free)) / dt > 10.0  # unbound it jumps to 0.85 of the step at once
    # ... and both end on the creep: a / b of the step first, then K over the slow pole
    assert y[int(3.0 / dt)] == pytest.approx(free[int(3.0 / dt)], rel=0.02)
    assert y[-1] == pytest.approx(15 * linear[-1], rel=0.01)


def test_an_authority_needs_a_first_order_and_positive_bounds():
    t = np.arange(0.0, 2.0, 0.02)
    u = np.ones_like(t)
    second = {"num": [1.0], "den": [0.1, 0.6, 1.0], "gain": 1.0, "authority_up_mps2": 2.0}
    with pytest.raises(ModelError, match="first-order"):
        simulate_axis(second, t, u)  # (a first-order dipole takes one: above)
    with pytest.raises(ModelError, match="positive"):
        simulate_axis({**FIRST, "authority_down_mps2": -1.0}, t, u)
    with pytest.raises(ModelError, match="needs an authority"):
        simulate_axis({**FIRST, "authority_drag_per_s": 0.8}, t, u)
    with pytest.raises(ModelError, match="positive"):
        simulate_axis({**FIRST, "authority_up_mps2": 2.0, "authority_drag_per_s": -0.8}, t, u)
    lagged = {**FIRST, "accel_limit_mps2": 2.0, "jerk_limit_mps3": 5.0, "authority_up_mps2": 3.0}
    with pytest.raises(ModelError, match="jerk"):
        simulate_axis(lagged, t, u)
    up3 = {**FIRST, "authority_up_mps2": 3.0}
    with pytest.raises(ModelError, match="jerk"):  # the same limits given per run
        simulate_runs(up3, [(t, u, 0.0)], accel=np.array([2.0]), jerk=np.array([5.0]))
    # behind a 2 m/s^2 rate limit the first order never asks 3: the bound is idle
    behind = [simulate_runs(e, [(t, u, 0.0)], accel=np.array([2.0]))[0] for e in (up3, FIRST)]
    assert np.allclose(behind[0], behind[1], rtol=0, atol=1e-12)
    # ... and a bound below the limiter's rate is what the velocity rises at
    slow = simulate_runs({**FIRST, "authority_up_mps2": 1.5}, [(t, u, 0.0)], accel=np.array([2.0]))
    assert np.max(np.diff(slow[0])) / 0.02 == pytest.approx(1.5, rel=1e-9)


def _thrust_bound_campaign(seed: int = 3):
    """The autopilot campaign's commands flown by a saturating first order (K 0.95, tau
    0.15 s, dead time 0.05 s, up 2.5 and down 8 m/s^2) with 2 cm/s of noise."""
    truth = {**FIRST, "authority_up_mps2": 2.5, "authority_down_mps2": 8.0}
    return campaign_flown_by(truth, "z", noise_mps=0.02, seed=seed)


def test_a_thrust_bound_vehicle_gets_its_bounds_and_its_first_order_back():
    df = _thrust_bound_campaign()
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    e = model["axes"]["z"]
    assert e["structure"] == "first_order" and e["jerk_limit_mps3"] is None
    assert e["authority_up_mps2"] == pytest.approx(2.5, rel=0.05)
    # no shaper: the axis's limit is the authority's least side, its climb
    assert e["accel_limit_from"] == "authority"
    assert e["accel_limit_mps2"] == e["authority_up_mps2"]
    assert e["authority_down_mps2"] == pytest.approx(8.0, rel=0.1)
    assert e["gain"] == pytest.approx(0.95, rel=0.02)
    assert e["time_constant_s"] == pytest.approx(0.15, rel=0.1)
    assert e.get("authority_drag_per_s") is None  # its bounds do not fall with its speed
    v = validate(model, df)[0]["axes"]["z"]
    assert v["mean_mapd_pct"] <= 1.5
    linear = {**e, "authority_up_mps2": None, "authority_down_mps2": None}
    assert validate({"axes": {"z": linear}}, df)[0]["axes"]["z"]["mean_mapd_pct"] > 3.0


def test_a_tilt_bound_vehicle_in_drag_gets_its_drag_and_its_bounds_at_rest_back():
    # A first order (K 1, tau 0.45 s, dead time 0.15 s) whose tilt gives 3.0 m/s^2 up and
    # 7.4 down at rest, less 0.79 /s of drag (PX4 SIH's SIH_KDV over its 1.27 kg): its
    # largest steps level at 3.8 m/s and its reversals brake at up to 10.4 m/s^2.
    truth = {"num": [1.0], "den": [0.45, 1.0], "gain": 1.0, "delay_s": 0.15}
    truth.update(authority_up_mps2=3.0, authority_down_mps2=7.4, authority_drag_per_s=0.79)
    df = campaign_flown_by(truth, "x", noise_mps=0.02, seed=3)
    model = ModelIdentifier(n_bootstrap=0).fit(df).model_
    e = model["axes"]["x"]
    assert e["structure"] == "first_order" and e["accel_limit_from"] == "authority"
    within = {"gain": 0.02, "time_constant_s": 0.05, "authority_drag_per_s": 0.05}
    within.update(authority_up_mps2=0.05, authority_down_mps2=0.05)
    for key, rel in within.items():
        assert e[key] == pytest.approx(truth[key] if key != "time_constant_s" else 0.45, rel=rel)
    assert e["delay_s"] == pytest.approx(0.15, abs=0.02)
    v = validate(model, df)[0]["axes"]["x"]
    assert v["authority_drag_per_s"] == e["authority_drag_per_s"]
    assert v["mean_mapd_pct"] <= 1.5 and v["max_mapd_pct"] <= 2.0
    # the same model without its drag misses the levels and the brakes (7.2 / 18.7 % here)
    still = {**e, "authority_drag_per_s": None}
    assert validate({"axes": {"x": still}}, df)[0]["axes"]["x"]["max_mapd_pct"] > 10.0
    # a run's own chain fits its drag: the 4.5 m/s step flown with 0.5 /s of drag
    from cotsuav.validation.floor import run_floor

    run = next(r for r in iter_runs(df) if r.run == "x-step-4.5")
    less = {**truth, "authority_drag_per_s": 0.5}
    run = replace(run, vel=simulate_axis(less, run.t, run.cmd, y0=run.cmd[0]))
    floor = run_floor({**truth, "structure": "first_order", "time_constant_s": 0.45}, run)
    assert floor["floor_fit"]["authority_drag_per_s"] == pytest.approx(0.5, rel=0.02)
    assert floor["floor_mapd_pct"] < 0.2


def test_the_linear_built_in_vehicle_takes_no_authority():
    # Steps of 1-5 m/s on a linear vehicle: the first order led by its steps explains them
    # and a bound riding on it (8.9 m/s^2 on x) explains nothing more.
    model = ModelIdentifier(n_bootstrap=0).fit(acquire(Campaign(), seed=0)).model_
    for axis, e in model["axes"].items():
        assert e.get("authority_up_mps2") is None and e.get("authority_down_mps2") is None, axis


def test_px4_sih_thrust_bound_z_validates_with_its_authority_and_its_intervals_hold():
    # Recorded by `acquire` on PX4 SIH with mass_kg=1.5, MPC_Z_VEL_P_ACC=6, quick z (its
    # sines, the 1-1.25 m/s steps out and back and the reversal): it climbs at about 2.5 m/s^2
    # and brakes at 8-9 where its first order asks 7.5 and 15-20; no command shaping is found.
    # Without the authority z validated at 7.2 / 11.4 % (the reversal run 11.4 %).
    import cotsuav.identification.by_steps as by_steps

    df = read_dataset(DATA / "px4_sih_z_thrust_bound.parquet")
    model = ModelIdentifier(n_bootstrap=100).fit(df).model_
    e = model["axes"]["z"]
    assert e["accel_limit_from"] == "authority" and e["jerk_limit_mps3"] is None
    assert 2.0 <= e["authority_up_mps2"] <= 3.3  # its climbs' peaks: 3.2 m/s^2
    assert 6.5 <= e["authority_down_mps2"] <= 10.0  # its brakes' peaks: 9.0 m/s^2
    v = validate(model, df)[0]["axes"]["z"]
    assert v["mean_mapd_pct"] <= 4.0 and v["max_mapd_pct"] <= 5.0
    # Behind the bound, its velocity integrator's creep: a dipole (3.19 / 4.23 % as a first
    # order behind the same bounds; 3.00 / 3.67 % so).
    assert e["structure"] == "first_order_dipole", e["step_error"]
    assert (
        e["step_error"]["dipole_authority"]
        < by_steps.DIPOLE_STEP_GAIN * (e["step_error"]["authority"])
    )
    for key in ("authority_up_mps2", "authority_down_mps2", "fast_time_constant_s"):
        lo, hi = e["ci95"][key]
        assert lo <= e[key] <= hi and hi - lo < 0.5 * e[key], key
    # its gain is the creep's end, past the 4 s holds: a wide interval (0.71-1.35 here) that
    # holds the integrator's unit gain
    lo, hi = e["ci95"]["gain"]
    assert lo <= e["gain"] <= hi and lo < 1.0 < hi


def test_the_design_brakes_within_the_authority_and_the_floor_fits_it():
    from cotsuav.control.design import PROFILES, design_smc
    from cotsuav.identification.model_file import paper_model
    from cotsuav.report.tables import authority_cell
    from cotsuav.validation.floor import run_floor

    model = paper_model()
    plain = design_smc(model)["profiles"]["unladen"]["z"]["a_brake"]
    model["axes"]["z"].update(accel_limit_mps2=4.0, authority_up_mps2=2.5)
    braked = design_smc(model)["profiles"]["unladen"]["z"]["a_brake"]
    assert braked == pytest.approx(PROFILES["unladen"].f_brake * 2.5) and braked != plain
    assert authority_cell(model["axes"]["z"]) == "2.50 / -"
    # a drag only helps the brakes (down + c v, up + c |v|): the bound at rest stands, and
    # 2.5 m/s^2 spent on 0.8 /s of drag at 3.1 m/s is above z's 1.5 m/s saturation: no word
    model["axes"]["z"]["authority_drag_per_s"] = 0.8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert design_smc(model)["profiles"]["unladen"]["z"]["a_brake"] == braked
    model["axes"]["z"]["authority_drag_per_s"] = 2.0  # spent at 1.25 m/s: said
    with pytest.warns(UserWarning, match=r"z: .* spent on its drag at 1\.25 m/s"):
        design_smc(model)
    model["axes"]["z"]["authority_drag_per_s"] = 0.8
    assert authority_cell(model["axes"]["z"]) == "2.50 / -, less 0.80 1/s x v"
    del model["axes"]["z"]["authority_drag_per_s"]
    # a run's own chain fits the authority too: a run flown with a lower climb bound
    df = _thrust_bound_campaign()
    run = next(r for r in iter_runs(df) if r.run == "z-step-1.25")
    slower = {**FIRST, "authority_up_mps2": 2.0, "authority_down_mps2": 8.0}
    run = replace(run, vel=simulate_axis(slower, run.t, run.cmd, y0=0.95 * run.cmd[0]))
    given = {**FIRST, "structure": "first_order", "time_constant_s": 0.15}
    given.update(authority_up_mps2=2.5, authority_down_mps2=8.0)
    floor = run_floor(given, run)
    assert floor["floor_fit"]["authority_up_mps2"] == pytest.approx(2.0, rel=0.02)
    assert floor["floor_mapd_pct"] < 0.2
