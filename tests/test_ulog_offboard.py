"""PX4 ULog: in OFFBOARD velocity setpoints the command is read from the position
controller's setpoint, logged twice as fast as the raw one (nowhere else), each row held from
the midpoint before it; a sine needs six command rows a period."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cotsuav.dataset import iter_runs
from cotsuav.logs import import_log
from cotsuav.logs.series import sampled_from

from .logwriters import write_ulog

DT = 0.01  # the measured velocity's period (s), 100 Hz
STEP_AT = 3.08  # s, a 1 m/s climb held to 8 s
OMEGA, AMP = 8.0, 0.5  # the quick campaign's fastest sine (rad/s, m/s), from 12 s


def _flight(tmp_path, nav_state: int, position_given: bool = False):
    """A z flight, the command as sent at 100 Hz; the raw setpoint logged at 5 Hz (rows at
    0.07 + 0.2 k s), the controller's at 10 Hz (0.03 + 0.1 k s), PX4's default rates, each
    row the value in effect at its stamp; the response a first order of 0.3 s (NED down)."""
    t = np.round(np.arange(0.0, 20.0, DT), 6)
    up = np.where((t >= STEP_AT) & (t < 8.0), 1.0, 0.0)
    sine = (t >= 12.0) & (t < 12.0 + 3 * 2 * np.pi / OMEGA + 1.0)
    up = up + np.where(sine, AMP * np.sin(OMEGA * (t - 12.0)), 0.0)
    vel = np.zeros_like(t)
    for k in range(1, len(t)):
        vel[k] = vel[k - 1] + DT / 0.3 * (up[k - 1] - vel[k - 1])
    us = lambda x: np.round(x * 1e6).astype(np.int64) + 1_000_000  # noqa: E731
    raw, ctl = slice(7, None, 20), slice(3, None, 10)
    zeros = 0 * t
    given = zeros if position_given else np.nan * t
    path = write_ulog(
        tmp_path / f"flight{nav_state}{int(position_given)}.ulg",
        {
            "trajectory_setpoint": {"timestamp": us(t[raw])}
            | {f"position[{i}]": given[raw] for i in range(3)}
            | {"velocity[0]": zeros[raw], "velocity[1]": zeros[raw], "velocity[2]": -up[raw]},
            "vehicle_local_position_setpoint": {"timestamp": us(t[ctl])}
            | {"vx": zeros[ctl], "vy": zeros[ctl], "vz": -up[ctl]},
            "vehicle_local_position": {"timestamp": us(t), "vx": zeros, "vy": zeros, "vz": -vel},
            "vehicle_status": {
                "timestamp": us(np.array([0.0])),
                "arming_state": np.array([2]),
                "nav_state": np.array([nav_state]),
            },
        },
        types={"arming_state": "uint8_t", "nav_state": "uint8_t"},
    )
    result = import_log(path)
    runs = list(iter_runs(result.frame))
    return result, [r for r in runs if r.kind != "sine"], [r for r in runs if r.kind == "sine"]


def _onset_lead(run) -> float:
    """How much later (s) the climb command starts than the velocity answers it."""
    return float(run.t[np.argmax(run.cmd > 0.5)] - run.t[np.argmax(run.vel > 0.01)])


def test_offboard_velocity_comes_from_the_controllers_setpoint_at_10_hz(tmp_path):
    result, steps, sines = _flight(tmp_path, nav_state=14)
    assert any("vehicle_local_position_setpoint" in n and "10 Hz" in n for n in result.notes)
    # The first 10 Hz row of the climb is at 3.13 s, held from the midpoint 3.08 s: the jump's
    # own time, 0.01 s before the velocity's first sample above 0.01 m/s.
    assert len(steps) == 1 and _onset_lead(steps[0]) == pytest.approx(-0.01, abs=0.006)
    # The 8 rad/s sine has 7.9 rows a period at 10 Hz: found, at its frequency and amplitude.
    assert len(sines) == 1
    assert sines[0].omega == pytest.approx(OMEGA, rel=0.01)
    assert sines[0].amplitude == pytest.approx(AMP, rel=0.03)


@pytest.mark.parametrize(
    "nav_state, position_given", [(2, False), (14, True)], ids=["posctl", "with-position"]
)
def test_elsewhere_the_raw_setpoint_is_the_command(tmp_path, nav_state, position_given):
    # POSCTL's controller setpoint is PX4's own smoothing's; with a position, its loop's.
    result, steps, sines = _flight(tmp_path, nav_state, position_given)
    assert not any("vehicle_local_position_setpoint" in n for n in result.notes)
    # The first 5 Hz row of the climb is at 3.27 s, held from 3.17 s: 0.08 s late.
    assert len(steps) == 1 and _onset_lead(steps[0]) == pytest.approx(0.08, abs=0.006)
    assert sines == []  # 3.9 rows a period: below six, no sine, and the note says why
    assert any(
        re.search(r"has [45]\.\d command rows a period \(at least 6", n) for n in result.notes
    )


def test_rows_are_held_from_the_midpoint_before_them_at_most_half_an_interval_early():
    rows = np.array([0.0, 0.2, 0.4, 0.6, 5.0, 5.2])
    assert sampled_from(rows).tolist() == pytest.approx([0.0, 0.1, 0.3, 0.5, 4.9, 5.1])
