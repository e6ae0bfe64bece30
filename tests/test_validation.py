from __future__ import annotations

import numpy as np
import pytest

from cotsuav.identification import paper_model, transfer_functions
from cotsuav.validation import mapd, nrmse_fit, validate

from .conftest import first_order, tf_dataset


def test_mapd_matches_hand_calculation():
    g_exp = np.array([1.0, 2.0, 4.0, 0.01])
    g_sim = np.array([1.1, 1.8, 4.0, 3.0])
    # scale 4 m/s, cut 10 %: 0.01 is dropped; |0.1/1| + |0.2/2| + 0 over 3 samples.
    assert mapd(g_exp, g_sim, scale=4.0) == pytest.approx(100 * (0.1 + 0.1 + 0.0) / 3)
    # With no cut every non-zero sample counts: the 0.01 sample adds 29900 %.
    assert mapd(g_exp, g_sim, scale=4.0, near_zero=0.0) == pytest.approx(
        100 * (0.1 + 0.1 + 0.0 + 2.99 / 0.01) / 4
    )


def test_nrmse_fit_perfect_and_mean():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit(y, y) == pytest.approx(100.0)
    assert nrmse_fit(y, np.full(4, y.mean())) == pytest.approx(0.0)


def test_validate_true_model_scores_near_zero_and_wrong_model_does_not():
    truth = {a: first_order(1.16, 0.75) for a in "xy"} | {"z": first_order(0.98, 0.3)}
    df = tf_dataset(truth, noise=0.0)
    report, sims = validate(truth, df)
    assert report["overall"]["max_mapd_pct"] < 0.5
    wrong = {a: first_order(1.0, 0.75) for a in "xyz"}
    worse, _ = validate(wrong, df)
    # A 16 % gain error on x shows as ~14 % deviation once the step has settled.
    assert worse["axes"]["x"]["mean_mapd_pct"] > 10


def test_paper_model_on_default_vehicle(quick_builtin):
    report, _ = validate(transfer_functions(paper_model()), quick_builtin)
    assert 0 < report["overall"]["mean_mapd_pct"] < 12
    assert set(report["axes"]) == {"x", "y", "z"}
