"""The PD baseline tuned by iterated experiments on ArduCopter SITL itself, in one flight."""

from __future__ import annotations

import numpy as np

from cotsuav.simulation import tuning

from .sitl_common import needs_arducopter, sitl_name


@needs_arducopter
def test_pd_tuning_flies_every_candidate_in_one_flight_and_keeps_the_fastest(monkeypatch):
    # A 2 x 2 grid keeps the test short: a weak P that cannot settle within the 20 s test
    # flight from 5 m away with 0.08 m band and a usable one, each with and without D.
    monkeypatch.setattr(tuning, "COARSE_KP_GRID", (0.15, 1.2))
    monkeypatch.setattr(tuning, "COARSE_KD_GRID", (0.0, 0.5))
    seen: list[tuple[int, int]] = []
    pd = tuning.tune_pd(sitl_name(7), progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (8, 8)  # 4 candidates per test move, 2 moves, counted one by one
    x = pd["tuning"]["moves"]["x"]
    assert x["candidates"] == 4
    assert 1 <= x["settled_candidates"] <= 3  # kp 0.15 takes > 20 s for 5 m: not settled
    assert pd["axes"]["x"]["kp"] == 1.2
    assert np.isfinite(x["settle_time_s"]) and x["settle_time_s"] < tuning.SESSION_DURATION_S
    assert pd["tuning"]["vehicle"].startswith("sitl?")
