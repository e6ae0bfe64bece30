"""The bootstrap over runs of a fit on the sines and the steps together (linearized)."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.identification.bootstrap import Linearized, _one_step
from cotsuav.identification.fit import Fit, pack, unpack


def test_one_gauss_newton_step_is_the_refit_of_a_linear_least_squares_on_the_draw():
    # Residuals linear in the packed parameters: one step from the full solution is the exact
    # weighted refit on the runs drawn, sine runs among sines and step runs among steps.
    rng = np.random.default_rng(3)
    sines, steps = 6, 4
    groups = np.concatenate([np.tile(np.arange(sines), 2), np.repeat(sines + np.arange(steps), 30)])
    jac = rng.normal(size=(groups.size, 3))
    y = jac @ np.array([0.02, np.log(0.5), 0.1]) + 0.05 * rng.normal(size=groups.size)
    x_hat = np.linalg.lstsq(jac, y, rcond=None)[0]
    inf = np.full(3, np.inf)
    lin = Linearized(x_hat, 3, jac @ x_hat - y, jac, groups, sines, -inf, inf)
    fit = Fit("first_order", unpack("first_order", x_hat), 0.0)
    spread = []
    for seed in range(20):  # the same draw twice: one for the step, one for the refit
        mirror = np.random.default_rng(seed)
        got = pack("first_order", _one_step(fit, lin, np.random.default_rng(seed))[0].params)
        pick = np.concatenate(
            [mirror.integers(0, sines, sines), sines + mirror.integers(0, steps, steps)]
        )
        w = np.sqrt(np.bincount(pick, minlength=sines + steps)[groups])
        exact = np.linalg.lstsq(jac * w[:, None], y * w, rcond=None)[0]
        assert got == pytest.approx(exact, abs=1e-9)
        spread.append(exact)
    assert np.ptp(np.array(spread), axis=0).min() > 1e-3  # the draws differ


def test_a_linearized_fit_without_step_runs_draws_its_sine_runs_alone():
    groups = np.tile(np.arange(5), 2)
    rng = np.random.default_rng(0)
    jac, y = rng.normal(size=(10, 3)), rng.normal(size=10)
    x_hat = np.linalg.lstsq(jac, y, rcond=None)[0]
    inf = np.full(3, np.inf)
    lin = Linearized(x_hat, 3, jac @ x_hat - y, jac, groups, 5, -inf, inf)
    fit = Fit("first_order", unpack("first_order", x_hat), 0.0)
    draws = [_one_step(fit, lin, np.random.default_rng(s))[0].params["delay"] for s in range(5)]
    assert np.all(np.isfinite(draws)) and np.ptp(draws) > 1e-3


def test_a_linearized_draw_stays_inside_the_bounds():
    groups = np.array([0, 1, 0, 1, 2, 2, 3, 3])
    jac = np.eye(8, 3)
    lin = Linearized(
        np.array([0.0, 0.0, 0.0]), 3, -np.arange(8.0), jac, groups, 2,
        np.array([-np.inf, -np.inf, 0.0]), np.array([np.inf, np.inf, 0.0]),
    )  # fmt: skip
    fit = Fit("first_order", unpack("first_order", lin.x), 0.0)
    for seed in range(5):
        assert _one_step(fit, lin, np.random.default_rng(seed))[0].params["delay"] == 0.0
