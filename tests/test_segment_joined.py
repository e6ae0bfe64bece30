"""Log segmentation: a step from a moving start the vehicle had not settled on is joined to
the run of the step into it, and so is one from a level held too briefly to be a step of its
own (a staircase); from a settled, long level it stays a run of its own."""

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
    # tau 2.2 s: after 4 s at 2 m/s the vehicle is at 2 (1 - exp(-4 / 2.2)) = 1.68 m/s, 0.32
    # short of it (more than 0.15 x the 2 m/s step into it); after 6 s at -2, at -1.76, 0.24
    # short, less than 0.15 x the 2 m/s release from it: the release is a step of its own.
    series, entry = _flight(tau=2.2)
    runs, _ = segment(series)
    names = [r.run.rsplit("-", 1)[0] for r in runs]
    assert names == ["x-step-2-then--2", "x-step--2-to-0"]
    joined = runs[0]
    assert joined.amplitude == pytest.approx(2.0)  # its largest change from its start
    assert joined.cmd[0] == 0.0 and joined.cmd.min() == -2.0 and joined.cmd[-1] == -2.0
    # The true model scores the joined run (it flies the first step too) almost exactly; the
    # reversal alone, from a start the model takes as settled on 2 m/s, far worse.
    assert steps_mapd(entry, [joined])[0][0] < 1.0


def test_a_release_not_settled_for_its_own_size_is_joined_too(monkeypatch):
    # tau 2.5 s: after 6 s at -2 the vehicle is at -1.67, 0.33 short: within 0.15 x the 4 m/s
    # reversal into -2, not within 0.15 x the 2 m/s release, whose MAPD that shortfall enters.
    series, entry = _flight(tau=2.5)
    runs, _ = segment(series)
    assert [r.run.rsplit("-", 1)[0] for r in runs] == ["x-step-2-then--2-then-0"]
    assert runs[0].cmd[-1] == 0.0 and runs[0].amplitude == pytest.approx(2.0)
    assert steps_mapd(entry, runs)[0][0] < 1.0
    # At 0.2 the release (0.38 short on average over the 0.5 s before it, within 0.4) is a
    # run of its own: the true model scores it from its start taken as settled on -2, badly.
    monkeypatch.setattr(segmentation, "SETTLED_FRACTION", 0.2)
    alone = {r.run.rsplit("-", 1)[0]: r for r in segment(series)[0]}["x-step--2-to-0"]
    assert steps_mapd(entry, [alone])[0][0] > 5.0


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


def test_a_staircase_is_one_run_sized_by_its_largest_change():
    # A campaign's z staircase: 1.375 m/s for 1.2 s on the way to 2.5 (1.5 s), then -1.5 for
    # 4 s, then rest, flown by a fast first order (tau 0.3 s: every level reached). The short
    # levels are stairs of one run (STAIR_LEVEL_S), its size the largest change, 2.5 m/s; the
    # release from the 4 s level is a step of its own.
    t = np.arange(0.0, 14.0, DT) + 20.0
    up = np.select([t < 22.0, t < 23.2, t < 24.7, t < 28.7], [0.0, 1.375, 2.5, -1.5], 0.0)
    cmd = np.column_stack([0 * t, 0 * t, up])
    vel = np.column_stack([0 * t, 0 * t, lsim(([1.0], [0.3, 1.0]), up, t - t[0])[1]])
    runs, _ = segment(FlightSeries(t, cmd, vel, "s"))
    found = {r.run.rsplit("-", 1)[0]: r for r in runs}
    assert list(found) == ["z-step-1.38-then-2.5-then--1.5", "z-step--1.5-to-0"]
    stairs = found["z-step-1.38-then-2.5-then--1.5"]
    assert stairs.amplitude == pytest.approx(2.5)
    assert stairs.cmd[0] == 0.0 and stairs.cmd[-1] == -1.5
    entry = {"num": [1.0], "den": [0.3, 1.0], "gain": 1.0, "delay_s": 0.0}
    assert steps_mapd(entry, [stairs])[0][0] < 1.0  # scored as validate scores it


def test_without_the_stair_rule_the_short_levels_are_runs_of_their_own(monkeypatch):
    monkeypatch.setattr(segmentation, "STAIR_LEVEL_S", 0.0)
    t = np.arange(0.0, 14.0, DT) + 20.0
    up = np.select([t < 22.0, t < 23.2, t < 24.7, t < 28.7], [0.0, 1.375, 2.5, -1.5], 0.0)
    cmd = np.column_stack([0 * t, 0 * t, up])
    vel = np.column_stack([0 * t, 0 * t, lsim(([1.0], [0.3, 1.0]), up, t - t[0])[1]])
    names = [r.run.rsplit("-", 1)[0] for r in segment(FlightSeries(t, cmd, vel, "s"))[0]]
    assert names[:2] == ["z-step-1.38", "z-step-1.38-to-2.5"]
