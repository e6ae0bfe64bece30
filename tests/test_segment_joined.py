"""Log segmentation: a step from a moving start the vehicle had not settled on is joined to
the run of the step into it; from a settled one it stays a run of its own."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lsim

import cotsuav.logs.segmentation as segmentation
from cotsuav.identification.step_score import steps_mapd
from cotsuav.logs.segmentation import segment
from cotsuav.logs.series import FlightSeries

DT = 0.02


def _flight(tau: float) -> tuple[FlightSeries, dict]:
    """x: rest, 2 m/s from 2 s, -2 m/s from 6 s, rest from 12 s (a campaign's out and back),
    flown by a first order of gain 1 and ``tau`` (s)."""
    t = np.arange(0.0, 16.0, DT) + 50.0
    east = np.select([t < 52.0, t < 56.0, t < 62.0], [0.0, 2.0, -2.0], 0.0)
    cmd = np.column_stack([east, 0 * t, 0 * t])
    vel = np.column_stack([lsim(([1.0], [tau, 1.0]), east, t - t[0])[1], 0 * t, 0 * t])
    entry = {"num": [1.0], "den": [tau, 1.0], "gain": 1.0, "delay_s": 0.0}
    return FlightSeries(t, cmd, vel, "s"), entry


def test_a_reversal_before_the_level_is_reached_is_one_run_with_the_step_before_it():
    # tau 2.5 s: after 4 s at 2 m/s the vehicle is at 2 (1 - exp(-4 / 2.5)) = 1.60 m/s, 0.40
    # short of it (more than 0.15 x 2); after 6 s at -2, at -1.67, 0.33 short: the release
    # to rest is joined too.
    series, entry = _flight(tau=2.5)
    runs, _ = segment(series)
    names = [r.run.rsplit("-", 1)[0] for r in runs]
    assert names == ["x-step-2-then--2-then-0"]
    joined = runs[0]
    assert joined.amplitude == pytest.approx(2.0)
    assert joined.cmd[0] == 0.0 and joined.cmd.min() == -2.0 and joined.cmd[-1] == 0.0
    # The true model scores the joined run (it flies the first step too) almost exactly; the
    # reversal alone, from a start the model takes as settled on 2 m/s, far worse.
    assert steps_mapd(entry, [joined])[0][0] < 1.0


def test_the_reversal_alone_from_its_unsettled_start_scores_the_true_model_badly(monkeypatch):
    series, entry = _flight(tau=2.5)
    monkeypatch.setattr(segmentation, "SETTLED_FRACTION", np.inf)  # never joined
    runs, _ = segment(series)
    alone = {r.run.rsplit("-", 1)[0]: r for r in runs}["x-step-2-to--2"]
    assert steps_mapd(entry, [alone])[0][0] > 10.0


def test_a_reversal_from_a_settled_level_stays_a_run_of_its_own():
    series, _ = _flight(tau=0.4)
    names = [r.run.rsplit("-", 1)[0] for r in segment(series)[0]]
    assert names[:2] == ["x-step-2", "x-step-2-to--2"]
