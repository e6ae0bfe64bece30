"""The shared command shaping, the whole-model simulation and the limits estimated from data,
on the built-in vehicle with autopilot-style shaping (acceleration and jerk limits, dead time)."""

from __future__ import annotations

from dataclasses import replace

import control as ct
import numpy as np
import pytest

from cotsuav.dataset import Run
from cotsuav.errors import DataError, ModelError
from cotsuav.experiments import fly_batch
from cotsuav.experiments.campaign import Experiment
from cotsuav.identification.hammerstein import AFTER_LIMITER, simulate_axis
from cotsuav.identification.limits import estimate_limits
from cotsuav.identification.model_file import first_order_model
from cotsuav.kinematics import shape_series, shape_step
from cotsuav.validation import mapd
from cotsuav.vehicles.builtin import DEFAULT_PARAMS, BuiltinParams, BuiltinVehicle

DELAY_S = 0.2


def _params(accel: float | None, jerk: float | None, **kw) -> BuiltinParams:
    return replace(
        DEFAULT_PARAMS,
        delay_s=DELAY_S,
        rate_limit_mps2=None if accel is None else (accel,) * 3,
        jerk_limit_mps3=None if jerk is None else (jerk,) * 3,
        **kw,
    )


def _steps(params: BuiltinParams, heights, seed: int = 1, hold_s: float = 10.0) -> list[Run]:
    exps = [
        Experiment(f"x-step-{h:g}", "step", "x", h, float("nan"), 1.0 + hold_s, step_at_s=1.0)
        for h in heights
    ]
    return fly_batch(BuiltinVehicle(n=len(exps), params=params, seed=seed), exps)


def _paper_entry(**limits) -> dict:
    """The built-in vehicle's x model without its shaping: the paper's 1.16/(1+0.75 s) (what
    the identification returns on the unshaped vehicle), with its dead time, given as the
    dynamics after the limiter."""
    entry = first_order_model(1.16, 0.75)
    entry.update(delay_s=DELAY_S, linear_part=AFTER_LIMITER, **limits)
    return entry


def _exact_entry(p: BuiltinParams, **limits) -> dict:
    """The built-in vehicle's own x dynamics after its shaping, exactly."""
    g = ct.minreal(ct.ss2tf(p.linear_model(0)), verbose=False)
    num, den = np.ravel(g.num[0][0]), np.ravel(g.den[0][0])
    return {
        "num": list(num),
        "den": list(den),
        "gain": p.stabilizer_gain[0],
        "time_constant_s": 0.75,
        "delay_s": p.delay_s,
        "linear_part": AFTER_LIMITER,
        **limits,
    }


def test_shaping_ramps_at_the_acceleration_limit_and_brakes_without_overshoot():
    dt = 0.02
    target = np.full(400, 2.0)
    ramp = shape_series(target, dt, 1.0)  # rate limit only: 1 m/s^2 for 2 s, exactly
    assert np.allclose(np.diff(ramp[:99]) / dt, 1.0)
    assert ramp[99] == pytest.approx(2.0) and np.all(ramp[99:] == 2.0)
    ref = shape_series(target, dt, 2.5, 5.0)
    accel = np.diff(np.concatenate([[0.0], ref])) / dt
    assert accel.max() == pytest.approx(2.5, abs=1e-9)  # reaches the limit, never above
    assert np.abs(np.diff(accel)).max() / dt <= 5.0 + 1e-9  # its change at most the jerk
    assert ref.max() <= 2.0 + 1e-12  # no overshoot
    assert ref[-1] == pytest.approx(2.0, abs=1e-3)


def test_simulated_model_is_the_shaped_builtin_vehicle():
    """The whole-model simulation and the built-in vehicle share the shaping: with the
    vehicle's exact dynamics after it, the two agree to rounding error on shaped steps (with
    and without a jerk limit); with the paper's first-order model instead, closely (it lacks
    the built-in's slow PI pole-zero pair: steps settle 7 % below its K, about 4-5 % MAPD)."""
    for jerk in (None, 5.0):
        p = _params(2.5, jerk, vel_noise_mps=0.0)
        limits = {"accel_limit_mps2": 2.5, "jerk_limit_mps3": jerk}
        exact, paper = _exact_entry(p, **limits), _paper_entry(**limits)
        for run in _steps(p, (1.0, 3.0, 5.0)):
            sim = simulate_axis(exact, run.t, run.cmd)
            assert np.abs(sim - run.vel).max() < 1e-6
            after = run.t >= 1.0
            score = mapd(run.vel[after], simulate_axis(paper, run.t, run.cmd)[after], run.amplitude)
            assert score < 6.0, (jerk, run.run, score)
            unlimited = simulate_axis(paper, run.t, run.cmd, limits=False)
            assert mapd(run.vel[after], unlimited[after], run.amplitude) > score


@pytest.mark.parametrize(
    "accel, heights", [(1.0, (1.0, 2.0, 3.0)), (2.5, (1.0, 3.0, 5.0)), (5.0, (2.0, 5.0, 8.0))]
)
def test_acceleration_limit_within_10_percent_of_the_configured_one(accel, heights):
    """Jerk 2 a (ArduCopter's default ratio), 20 ms sensor noise; steps up to ~1.6 s of
    ramp at the limit."""
    runs = _steps(_params(accel, 2.0 * accel), heights, seed=4)
    out = estimate_limits(runs, _paper_entry(), rng=0)
    est = out["accel_limit_mps2"]
    assert est == pytest.approx(accel, rel=0.10), out["limits_evidence"]
    lo, hi = out["accel_limit_ci95"]
    assert lo <= est <= hi
    assert out["limits_evidence"]["limited_runs"]  # which runs were limited, by id
    assert out["accel_limit_lower_bound_mps2"] is None


@pytest.mark.parametrize("jerk", [None, 10.0])
def test_limit_never_reached_is_none_with_the_highest_acceleration_seen(jerk):
    """5 m/s^2 configured, steps of 0.5 and 1 m/s ask for at most ~1.5 m/s^2: not reached
    (with the jerk limit the steps are limited, by the jerk, but do not pin the limit)."""
    out = estimate_limits(_steps(_params(5.0, jerk), (0.5, 1.0)), _paper_entry(), rng=0)
    assert out["accel_limit_mps2"] is None and out["accel_limit_ci95"] is None
    bound = out["accel_limit_lower_bound_mps2"]
    assert 0.5 < bound < 2.0
    assert "not reached" in out["limits_evidence"]["note"]


def test_rate_limited_sines_give_the_limit_from_their_triangles():
    p = _params(2.5, None)
    exps = [
        Experiment(f"x-sine-{w:g}-{a:g}", "sine", "x", a, w, 12.0)
        for w in (1.0, 2.0, 4.0)
        for a in (1.0, 3.0)
    ]
    sines = fly_batch(BuiltinVehicle(n=len(exps), params=p, seed=2), exps)
    out = estimate_limits([], _paper_entry(), sine_runs=sines, rng=0)
    assert out["accel_limit_mps2"] == pytest.approx(2.5, rel=0.10)
    fitted = out["limits_evidence"]["fitted_runs"]
    assert "x-sine-4-3" in fitted and "x-sine-1-1" not in fitted  # 1 m/s at 1 rad/s: linear


def test_estimate_is_seeded():
    # Its cost is in benchmarks/bench_identify.py (the identification includes it).
    runs = _steps(_params(2.5, 5.0), (1.0, 2.0, 3.0, 4.0, 5.0), hold_s=14.0)
    first = estimate_limits(runs, _paper_entry(), rng=7)
    again = estimate_limits(runs, _paper_entry(), rng=7)
    assert first["accel_limit_ci95"] == again["accel_limit_ci95"]
    assert first["jerk_limit_mps3"] == pytest.approx(5.0, rel=0.25)


def test_no_runs_is_a_data_error():
    with pytest.raises(DataError, match="no step or sine runs"):
        estimate_limits([], _paper_entry())


def test_bad_limits_and_mixed_axes_are_one_line_errors():
    t = np.arange(100) * 0.02
    u = np.where(t >= 0.5, 1.0, 0.0)
    for bad, needle in [
        ({"accel_limit_mps2": -1.0}, "accel_limit_mps2 must be a positive number"),
        ({"accel_limit_mps2": 2.0, "jerk_limit_mps3": float("nan")}, "jerk_limit_mps3"),
        ({"linear_part": "whatever"}, "linear_part must be"),
    ]:
        with pytest.raises(ModelError, match=needle) as err:
            simulate_axis({**_paper_entry(), **bad}, t, u)
        assert "\n" not in str(err.value)
    x = Run("x-s", "step", "x", 1.0, float("nan"), t, u, u)
    z = Run("z-s", "step", "z", 1.0, float("nan"), t, u, u)
    with pytest.raises(DataError, match="runs on axes x, z"):
        estimate_limits([x, z], _paper_entry())


@pytest.mark.parametrize("jerk", [None, (5.0, 2.0, 40.0), (5.0, np.inf, 1.0), (np.inf,) * 3])
def test_a_shaped_series_is_the_shaper_stepped_sample_by_sample(jerk):
    """shape_series takes shape_step's constants out of its loop: the numbers must not move."""
    rng = np.random.default_rng(3)
    dt = 0.02
    target = np.repeat(rng.uniform(-3.0, 3.0, size=(12, 3)), 40, axis=0)  # steps every 0.8 s
    target += 0.05 * rng.standard_normal(target.shape)
    accel = np.array([2.5, 1.0, 6.0])
    ref0 = np.array([0.3, -1.0, 0.0])
    jerk_arr = None if jerk is None else np.array(jerk)
    ref, ref_accel = ref0.copy(), np.zeros(3)
    stepped = []
    for row in target:
        ref, ref_accel = shape_step(ref, ref_accel, row, dt, accel, jerk_arr)
        stepped.append(ref)
    assert np.array_equal(shape_series(target, dt, accel, jerk_arr, ref0=ref0), np.array(stepped))
    for c in range(3):  # one series alone takes shape_series's Python-float path
        one = shape_series(target[:, c], dt, accel[c], None if jerk is None else jerk[c], ref0[c])
        assert np.array_equal(one, np.array(stepped)[:, c])
        column = shape_series(target[:, c : c + 1], dt, accel[c : c + 1], None, ref0[c : c + 1])
        if jerk is None:
            assert np.array_equal(column[:, 0], np.array(stepped)[:, c])
    # a NaN in a series stays NaN after it, alone as in a batch (the safety edge's guard)
    bad = target[:, 0].copy()
    bad[100] = np.nan
    j0 = None if jerk is None else jerk[0]
    alone = shape_series(bad, dt, accel[0], j0, ref0[0])
    two = np.full(2, accel[0]), None if j0 is None else np.full(2, j0)
    batch = shape_series(np.column_stack([bad, bad]), dt, *two, ref0=np.full(2, ref0[0]))
    assert np.isnan(alone[100:]).all() and np.array_equal(alone[:100], batch[:100, 0])
