"""The first order refitted led by the steps, with the limits (cotsuav.identification.steps_led)."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.dataset import Run
from cotsuav.identification.fit import Fit, pack, sine_residual
from cotsuav.identification.hammerstein import simulate_axis
from cotsuav.identification.slow_pair import step_data
from cotsuav.identification.steps_led import refit_led

TRUE = {"gain": 1.0, "tau": 0.9, "delay": 0.12}
ACCEL, JERK = 5.0, 5.0  # the limiter's lag a / j = 1.0 s: 0.98 of the linear part's 1.02 s
HELD = {"accel_limit_mps2": 4.2, "jerk_limit_mps3": 4.6}  # where holding them stops (low)


def _chain_steps(accel: float = ACCEL, jerk: float | None = JERK, seed: int = 3) -> list[Run]:
    """Steps (2, 3, 4.5 m/s, then reversed) simulated through the true first order behind
    the limits ``accel``, ``jerk`` (m/s^2, m/s^3), with 1 cm/s of noise."""
    rng = np.random.default_rng(seed)
    entry = {
        "num": [TRUE["gain"]],
        "den": [TRUE["tau"], 1.0],
        "gain": TRUE["gain"],
        "delay_s": TRUE["delay"],
        "accel_limit_mps2": accel,
        "jerk_limit_mps3": jerk,
    }
    runs = []
    for h in (2.0, 3.0, 4.5):
        t = np.arange(0.0, 15.0, 0.02)
        cmd = np.where(t < 1.0, 0.0, np.where(t < 8.0, h, -h))
        vel = simulate_axis(entry, t, cmd) + rng.normal(0.0, 0.01, len(t))
        runs.append(Run(f"x-step-{h:g}", "step", "x", h, float("nan"), t, cmd, vel))
    return runs


def _sines(seed: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The true first order's log response at eight frequencies, 2 % noise on each part."""
    omega = np.geomspace(0.3, 6.0, 8)
    s = 1j * omega
    h = TRUE["gain"] / (1.0 + TRUE["tau"] * s) * np.exp(-s * TRUE["delay"])
    noise = np.random.default_rng(seed).normal(0.0, 0.02, (2, len(omega)))
    return omega, np.log(h) + noise[0] + 1j * noise[1], np.ones_like(omega)


def _fit(params: dict[str, float]) -> Fit:
    """A first order with ``params`` and its mean squared error on the sines."""
    r = sine_residual("first_order", *_sines())(pack("first_order", params))
    return Fit("first_order", dict(params), float(np.mean(r**2) * 2))


def test_the_limits_fitted_with_the_first_order_leave_the_fixed_point_of_the_held_ones():
    # Started where fitting the limits holding the linear part, and the linear part holding
    # the limits, stop on ArduCopter SITL (the lag and the limit low together), the joint
    # refit returns the chain's own limits and first order.
    start = _fit({"gain": 0.98, "tau": 0.8, "delay": 0.10})
    fit, limits = refit_led(start, step_data(_chain_steps()), _sines(), dict(HELD))
    assert limits["accel_limit_mps2"] == pytest.approx(ACCEL, rel=0.03)
    assert limits["jerk_limit_mps3"] == pytest.approx(JERK, rel=0.05)
    assert fit.params["tau"] == pytest.approx(TRUE["tau"], rel=0.03)
    # the steps are fitted on a 0.04 s grid (simulated on 0.02 s): the delay within half of it
    assert fit.params["delay"] == pytest.approx(TRUE["delay"], abs=0.02)
    assert fit.params["gain"] == pytest.approx(TRUE["gain"], rel=0.01)


def test_without_a_jerk_limit_the_limits_are_held():
    # A rate limit alone has no lag in the linear part: nothing trades with it, it is held.
    held = {"accel_limit_mps2": 4.2, "jerk_limit_mps3": None}
    start = _fit({"gain": 0.98, "tau": 0.8, "delay": 0.10})
    fit, limits = refit_led(start, step_data(_chain_steps(4.2, None)), _sines(), held)
    assert limits == held
    assert fit.params["tau"] == pytest.approx(TRUE["tau"], rel=0.03)


def test_a_refit_that_bends_the_first_order_off_its_sines_is_refused_joint_or_held():
    # The steps through a limiter the first order cannot follow (a second order's overshoot
    # behind it): the joint refit and the one holding the limits both leave the sines by more
    # than SINE_COST, and neither is returned.
    omega, log_h, weight = _sines()
    start = _fit(TRUE)
    runs = _chain_steps()
    for r in runs:  # a 40 % overshoot ringing at 3 rad/s on every step
        edges = np.flatnonzero(np.diff(r.cmd)) + 1
        for i in edges:
            t = r.t[i:] - r.t[i]
            jump = r.cmd[i] - r.cmd[i - 1]
            r.vel[i:] += 0.4 * jump * np.exp(-0.5 * t) * np.sin(3.0 * t)
    assert refit_led(start, step_data(runs), (omega, log_h, weight), dict(HELD)) is None
