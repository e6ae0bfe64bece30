"""A run is a single-axis experiment unless another axis moves with it, at a size judged
against the run's own: an autopilot campaign's off-axis hold is a correction, a diagonal is not
an x step."""

from __future__ import annotations

import numpy as np

from cotsuav.logs.segmentation import segment
from cotsuav.logs.series import FlightSeries

RATE_HZ = 50.0


def _series(axis: int, height: float, beside: dict[int, np.ndarray]) -> FlightSeries:
    """A pulse of ``height`` on ``axis`` from rest at 2 s, held 6 s, with other axes' commands
    ``beside`` (one value per sample); the vehicle follows with a 0.3 s lag."""
    t = np.arange(0.0, 10.0, 1.0 / RATE_HZ)
    cmd = np.zeros((len(t), 3))
    cmd[(t >= 2.0) & (t < 8.0), axis] = height
    for other, values in beside.items():
        cmd[:, other] = values
    vel = np.zeros_like(cmd)
    for k in range(1, len(t)):  # first order, tau 0.3 s
        vel[k] = vel[k - 1] + (cmd[k - 1] - vel[k - 1]) / (0.3 * RATE_HZ)
    return FlightSeries(t, cmd, vel, "<test>")


def _wander(n: int, size: float, seed: int) -> np.ndarray:
    """A position hold's corrections: a slow random wander of up to ``size`` m/s."""
    walk = np.cumsum(np.random.default_rng(seed).normal(0.0, 1.0, n))
    return size * walk / np.max(np.abs(walk))


def _runs(series: FlightSeries) -> tuple[list[str], list[str]]:
    runs, notes = segment(series)
    return [r.run.rsplit("-", 1)[0] for r in runs], notes


def test_a_z_step_beside_an_off_axis_hold_is_a_z_step():
    n = int(10.0 * RATE_HZ)
    # the campaign's hold: up to 0.5 m/s on x and y (0.17 m/s typical on PX4 SIH)
    beside = {0: _wander(n, 0.5, 1), 1: _wander(n, 0.4, 2)}
    names, notes = _runs(_series(2, 1.25, beside))
    assert "z-pulse-1.25" in names, notes
    assert not any("moves with another axis" in n for n in notes), notes
    # the hold's own stretches on x and y: one note each, not one per stretch
    for axis in "xy":
        (said,) = [n for n in notes if f"of {axis} commands beside a larger move" in n]
        assert said.startswith("1 stretch"), said


def test_an_x_step_beside_a_y_move_of_more_than_half_its_size_is_not_one():
    n = int(10.0 * RATE_HZ)
    y = np.where((np.arange(n) >= 2 * RATE_HZ) & (np.arange(n) < 8 * RATE_HZ), 1.2, 0.0)
    names, notes = _runs(_series(0, 2.0, {1: y}))
    assert not any(name.startswith("x-") for name in names), names
    assert any("x moves with another axis" in n for n in notes), notes
    # the same y move at 0.8 m/s, below half of 2: a correction beside the step
    names, _ = _runs(_series(0, 2.0, {1: np.where(y > 0, 0.8, 0.0)}))
    assert "x-pulse-2" in names


def test_z_beside_an_x_step_counts_only_at_the_steps_size():
    n = int(10.0 * RATE_HZ)
    on = (np.arange(n) >= 2 * RATE_HZ) & (np.arange(n) < 8 * RATE_HZ)
    names, _ = _runs(_series(0, 2.0, {2: np.where(on, 1.5, 0.0)}))
    assert "x-pulse-2" in names  # z at 1.5 m/s beside a 2 m/s x step: apart
    names, notes = _runs(_series(0, 2.0, {2: np.where(on, 2.5, 0.0)}))
    assert not any(name.startswith("x-") for name in names), names
