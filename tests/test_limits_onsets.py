"""A jerk-limited shaper whose acceleration limit the steps do not reach: the onsets set it
(`cotsuav.identification.limits`, "Reached or not"), and it must earn its place
(`cotsuav.identification.shaper_check`)."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.dataset import Run
from cotsuav.identification.hammerstein import AFTER_LIMITER, simulate_axis
from cotsuav.identification.limits import estimate_limits
from cotsuav.identification.shaper_check import shaper_set_aside

TAU_S, DELAY_S = 0.15, 0.1  # the loops behind the shaper: fast, as an autopilot's


def _steps(accel: float, jerk: float, heights=(1.25, 1.375, 1.5), seed: int = 3) -> list[Run]:
    """z steps through a shaper (``accel``, ``jerk``) and a first order of TAU_S with
    DELAY_S, 1 cm/s of noise: ArduCopter SITL's z at PSC_JERK_Z 2.92, WPNAV_ACCEL_Z 4.96."""
    rng = np.random.default_rng(seed)
    truth = {
        "num": [1.0],
        "den": [TAU_S, 1.0],
        "gain": 1.0,
        "delay_s": DELAY_S,
        "linear_part": AFTER_LIMITER,
        "accel_limit_mps2": accel,
        "jerk_limit_mps3": jerk,
    }
    t = np.arange(0.0, 8.0, 0.02)
    runs = []
    for h in heights:
        cmd = np.where(t >= 1.0, h, 0.0)
        vel = simulate_axis(truth, t, cmd) + rng.normal(0.0, 0.01, t.size)
        runs.append(Run(f"z-step-{h:g}", "step", "z", h, float("nan"), t, cmd, vel))
    return runs


def _small_signal(accel: float, jerk: float) -> dict:
    """The linear part the sines give: the shaper's small-signal lag a / j inside it."""
    den = np.polymul([accel / jerk, 1.0], [TAU_S, 1.0])
    return {"num": [1.0], "den": list(den), "gain": 1.0, "delay_s": DELAY_S}


def test_the_onsets_set_a_limit_the_steps_do_not_reach():
    runs, entry = _steps(4.96, 2.92), _small_signal(4.96, 2.92)
    out = estimate_limits(runs, entry, rng=0, onsets=True)
    evidence = out["limits_evidence"]
    assert evidence["max_accel_seen_mps2"] < 0.2 * 4.96  # no step comes near it
    assert evidence["set_by_onsets"] and "onsets" in evidence["note"]
    assert out["accel_limit_mps2"] == pytest.approx(4.96, rel=0.2)
    lo, hi = out["accel_limit_ci95"]
    assert lo <= 4.96 <= hi
    assert out["jerk_limit_mps3"] == pytest.approx(2.92, rel=0.25)
    # Without the rule the same runs give no limit, only the lower bound seen.
    off = estimate_limits(runs, entry, rng=0)
    assert off["accel_limit_mps2"] is None and off["jerk_limit_mps3"] is None
    assert off["accel_limit_lower_bound_mps2"] == pytest.approx(evidence["max_accel_seen_mps2"])


def test_a_limit_beyond_the_grid_is_not_made_up():
    # 8.33 m/s^2 behind 2.2 m/s^3 is 11 x the steps' peak: past the top of the grid (8 x), where
    # a limiter is no limiter; no number is given for it.
    out = estimate_limits(_steps(8.33, 2.2, (2.0, 3.0)), _small_signal(8.33, 2.2), onsets=True)
    assert out["accel_limit_mps2"] is None and not out["limits_evidence"]["set_by_onsets"]


def test_an_onset_limit_is_kept_only_where_it_earns_its_place():
    runs, entry = _steps(4.96, 2.92), _small_signal(4.96, 2.92)
    found = estimate_limits(runs, entry, rng=0, onsets=True)
    assert shaper_set_aside({**entry, **found}, runs) is None  # it lowers the MAPD by far
    # Steps that the linear part alone explains exactly (flown without a shaper): the same
    # limit makes them no better, and is set aside, its note saying why.
    rng = np.random.default_rng(5)
    plain = []
    for r in runs:
        vel = simulate_axis(entry, r.t, r.cmd, limits=False) + rng.normal(0.0, 0.01, r.t.size)
        plain.append(Run(r.run, r.kind, r.axis, r.amplitude, r.omega, r.t, r.cmd, vel))
    aside = shaper_set_aside({**entry, **found}, plain)
    assert aside is not None and aside["accel_limit_mps2"] is None
    assert "not reached: from the onsets" in aside["limits_evidence"]["note"]


@pytest.mark.parametrize("tilt_s", [0.06, 0.08])
def test_the_tilts_rounding_of_the_onsets_is_not_a_shaper(monkeypatch, tilt_s):
    # No shaper: a first order of 0.5 s behind a tilt lag of 60-80 ms that the linear part
    # does not hold (as the built-in vehicle, RotorPy and PX4 SIH have). The rounded onsets
    # alone made "limits" of 12-16 m/s^2, 3-4 x the steps' peaks; built that fast, a jerk is
    # the tilt's, and no limit is given.
    import cotsuav.identification.limits as limits

    rng = np.random.default_rng(3)
    truth = {"num": [1.0], "den": list(np.polymul([0.5, 1.0], [tilt_s, 1.0])), "gain": 1.0}
    t = np.arange(0.0, 6.0, 0.02)
    runs = []
    for h in (1.0, 2.0, 3.0):
        cmd = np.where(t >= 1.0, h, 0.0)
        vel = simulate_axis(truth, t, cmd, limits=False) + rng.normal(0.0, 0.01, t.size)
        runs.append(Run(f"x-step-{h:g}", "step", "x", h, float("nan"), t, cmd, vel))
    entry = {"num": [1.0], "den": [0.5, 1.0], "gain": 1.0, "delay_s": 0.0}
    out = estimate_limits(runs, entry, rng=0, onsets=True)
    assert out["accel_limit_mps2"] is None and not out["limits_evidence"]["set_by_onsets"]
    seen = out["limits_evidence"]["max_accel_seen_mps2"]
    monkeypatch.setattr(limits, "ONSET_RAMP_S", 0.0)  # without the rule
    made_up = estimate_limits(runs, entry, rng=0, onsets=True)
    assert made_up["limits_evidence"]["set_by_onsets"]
    assert made_up["accel_limit_mps2"] > 2.5 * seen


def _horizontal_steps() -> list[Run]:
    """x steps of 2, 3 and 4.5 m/s and their reversals through ArduCopter SITL's slow
    horizontal shaper at ``WPNAV_ACCEL=763``, ``PSC_JERK_XY=2.18`` (``a / j`` 3.5 s), its
    loops a first order of 0.15 s and 0.13 s of delay; 1 cm/s of noise."""
    rng = np.random.default_rng(3)
    truth = {
        "num": [1.0],
        "den": [0.15, 1.0],
        "gain": 1.0,
        "delay_s": 0.13,
        "linear_part": AFTER_LIMITER,
        "accel_limit_mps2": 7.63,
        "jerk_limit_mps3": 2.18,
    }
    t = np.arange(0.0, 21.0, 0.02)
    runs = []
    for h in (2.0, 3.0, 4.5):
        cmd = np.where(t >= 11.0, -h, np.where(t >= 1.0, h, 0.0))
        vel = simulate_axis(truth, t, cmd) + rng.normal(0.0, 0.01, t.size)
        runs.append(Run(f"x-step-{h:g}", "step", "x", h, float("nan"), t, cmd, vel))
    return runs


def test_a_slow_horizontal_shaper_is_found_from_its_onsets():
    # The linear part with the whole small-signal lag (a / j + 0.15 + 0.13 = 3.78 s): a 4.5 m/s
    # step would need 26.7 m/s to reach 7.63 m/s^2; the onsets place it within 20 %.
    runs = _horizontal_steps()
    entry = {"num": [1.0], "den": [3.78, 1.0], "gain": 1.0, "delay_s": 0.13}
    out = estimate_limits(runs, entry, rng=0, onsets=True)
    evidence = out["limits_evidence"]
    assert evidence["set_by_onsets"] and evidence["max_accel_seen_mps2"] < 0.3 * 7.63
    assert out["accel_limit_mps2"] == pytest.approx(7.63, rel=0.2)
    assert out["jerk_limit_mps3"] == pytest.approx(2.18, rel=0.25)


def test_the_least_error_at_the_seam_is_the_onsets_too():
    # A first estimate's linear part that holds less lag than the shaper (3.3 s): the least
    # error sits just above 2 x the peak, no unreached candidate is better than the best
    # reached one (the error ratio above 1), and the onsets still set a limit above the
    # peaks, for the structures to be weighed with (identify's final estimate refines it).
    runs = _horizontal_steps()
    entry = {"num": [1.0], "den": [3.3, 1.0], "gain": 1.0, "delay_s": 0.13}
    out = estimate_limits(runs, entry, rng=0, onsets=True)
    evidence = out["limits_evidence"]
    assert evidence["unreached_error_ratio"] > 1.0
    assert evidence["set_by_onsets"]
    assert out["accel_limit_mps2"] > 2.0 * evidence["max_accel_seen_mps2"]
    assert estimate_limits(runs, entry, rng=0)["accel_limit_mps2"] is None  # onsets off
