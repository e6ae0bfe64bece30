"""DataFlash with GUIP: a finer time base than PSC's 10 Hz, so each setpoint keeps its own
time; a hole in PSC stays a hole."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.logs import read_series

from .logwriters import DataFlashWriter
from .test_import_logs import _psc_log

STEP_AT = 25.037  # s since boot: between PSC's rows (0.013 + 0.1 k) and GUIP's (0.05 k)


def _log(tmp_path, hole: tuple[float, float] | None = None, sine_w: float | None = None):
    """GUIP at 20 Hz (rows at 0.05 k s and one at the step's own time) with a 1.5 m/s x step
    at STEP_AT; PSC at 10 Hz, its VE a first order of 0.4 s to it, without rows in ``hole``
    (with ``sine_w``: VE a 1 m/s sine of that frequency, rad/s, instead)."""
    t_sp = np.sort(np.append(np.arange(20.0, 40.0, 0.05), STEP_AT))
    east = np.where(t_sp >= STEP_AT, 1.5, 0.0)
    w = DataFlashWriter()
    w.define("GUIP", "QBfffBffffff", "TimeUS,Type,pX,pY,pZ,Terrain,vX,vY,vZ,aX,aY,aZ")
    for k in range(len(t_sp)):
        w.add(
            "GUIP",
            **{"TimeUS": t_sp[k] * 1e6, "Type": 4, "vY": east[k]}
            | dict.fromkeys(("pX", "pY", "pZ", "Terrain", "vX", "vZ", "aX", "aY", "aZ"), 0),
        )
    tp = np.arange(20.0, 40.0, 0.1) + 0.013
    vel = np.where(tp >= STEP_AT, 1.5 * (1 - np.exp(-(tp - STEP_AT) / 0.4)), 0.0)
    if sine_w is not None:
        vel = np.sin(sine_w * tp + 0.3)
    if hole is not None:
        keep = (tp < hole[0]) | (tp > hole[1])
        tp, vel = tp[keep], vel[keep]
    zero = np.zeros_like(tp)
    _psc_log(tp, np.column_stack([zero, vel, zero]), np.column_stack([zero, vel, zero]), w)
    return read_series(w.write(tmp_path / "f.bin"))[0]


def test_the_setpoint_keeps_its_own_time_and_the_velocity_is_interpolated(tmp_path):
    s = _log(tmp_path)
    assert np.median(np.diff(s.t)) == pytest.approx(0.02)
    # The step is on at the first sample after 25.037 s (within 0.02 s), not at PSC's next
    # row, 25.113 s; the velocity at the fine samples lies on the line between PSC's.
    onset = s.t[np.argmax(s.cmd[:, 0] > 0.5)]
    assert STEP_AT <= onset < STEP_AT + 0.02 + 1e-9
    at = (s.t > 26.0) & (s.t < 26.1)
    exact = 1.5 * (1 - np.exp(-(s.t[at] - STEP_AT) / 0.4))
    assert s.vel[at, 0] == pytest.approx(exact, abs=0.002)  # a spline between rows 0.1 s apart
    assert any("interpolated onto 50 Hz" in n for n in s.notes)


def test_a_hole_in_psc_is_not_filled_in(tmp_path):
    s = _log(tmp_path, hole=(30.0, 31.5))
    # PSC's rows either side of the hole are at 29.913 and 31.513 s: nothing between them.
    assert np.diff(s.t).max() == pytest.approx(1.6, abs=0.021)
    assert not np.any((s.t > 29.914) & (s.t < 31.512))


@pytest.mark.parametrize("w", [4.0, 7.9])
def test_a_fast_sine_keeps_its_amplitude_on_the_finer_time_base(tmp_path, w):
    # A straight line between PSC's rows would pass it at sinc^2(w T / 2): 0.987 at 4 rad/s,
    # 0.951 at 7.9 (the fastest a 10 Hz log can give 8 samples a period).
    s = _log(tmp_path, sine_w=w)
    basis = np.column_stack([np.sin(w * s.t), np.cos(w * s.t), np.ones_like(s.t)])
    c = np.linalg.lstsq(basis, s.vel[:, 0], rcond=None)[0]
    assert np.hypot(c[0], c[1]) == pytest.approx(1.0, abs=0.002)
