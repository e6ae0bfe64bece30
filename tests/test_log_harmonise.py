"""Shared amplitudes and frequencies of a log's runs (`cotsuav.logs.harmonise`)."""

import numpy as np
import pytest

from cotsuav.dataset import Run
from cotsuav.logs import harmonise


def _run(rid: str, kind: str, amplitude: float, omega: float = float("nan")) -> Run:
    t = np.arange(0.0, 5.0, 0.02)
    return Run(rid, kind, "x", amplitude, omega, t, np.zeros_like(t), np.zeros_like(t))


def test_a_step_keeps_its_height_beside_a_sine_of_nearly_its_amplitude():
    # float32 in a DataFlash log: 1.4 - 0.6 reads 0.79999995
    runs = [
        _run("x-sine-000", "sine", 0.8007, 1.2),
        _run("x-sine-001", "sine", 0.8001, 1.21),
        _run("x-step-0.6-to-1.4-002", "step", 0.79999995),
        _run("x-step-0.8-003", "step", 0.8000001),
    ]
    out = harmonise(runs)
    assert [r.amplitude for r in out] == [0.8004, 0.8004, 0.8, 0.8]
    assert out[0].omega == out[1].omega == pytest.approx(1.205)  # within 1 %: one frequency


def test_runs_apart_by_more_than_the_tolerance_keep_their_own_values():
    runs = [_run("x-step-1-000", "step", 1.0), _run("x-step-1.05-001", "step", 1.05)]
    assert [r.amplitude for r in harmonise(runs)] == [1.0, 1.05]
