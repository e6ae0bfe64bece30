"""The command in force at each sample of a MAVLink run (cotsuav.vehicles.mavlink.recording)."""

from types import SimpleNamespace

import numpy as np

from cotsuav.vehicles.mavlink.recording import ECHO_MAX_GAP_S, echoed_commands, sent_commands


def echo(ms, vn=0.0, ve=0.0, vd=0.0, held=False):
    return SimpleNamespace(time_boot_ms=ms, velocity_ned=(vn, ve, vd), position_held=held)


def test_echoes_time_the_command_on_the_autopilot_clock_and_a_held_position_is_zero():
    echoes = [echo(ms, vn=1.0 if ms >= 1040 else 0.0, vd=-0.5) for ms in range(1000, 1200, 20)]
    echoes[-1] = echo(1180, held=True)
    tb = np.array([1000, 1030, 1040, 1059, 1179, 1185])
    cmd, missing = echoed_commands(echoes, tb)
    assert missing == ""
    # ENU: x East = NED east, y North = NED north, z Up = -NED down.
    np.testing.assert_allclose(cmd[:, 1], [0, 0, 1, 1, 1, 0])
    np.testing.assert_allclose(cmd[:, 2], [0.5, 0.5, 0.5, 0.5, 0.5, 0])


def test_echoes_that_start_late_or_have_a_gap_do_not_time_the_run():
    tb = np.arange(1000, 2000, 10)
    cmd, missing = echoed_commands([echo(ms) for ms in range(1050, 2000, 20)], tb)
    assert cmd is None and missing == "no message in its first 0.05 s"
    gap_ms = int(1e3 * ECHO_MAX_GAP_S) + 20
    times = [ms for ms in range(1000, 2000, 20) if not 1400 < ms < 1400 + gap_ms]
    cmd, missing = echoed_commands([echo(ms) for ms in times], tb)
    assert cmd is None and missing == f"a gap of {gap_ms / 1e3:.2f} s at 0.40 s"
    assert echoed_commands([], tb) == (None, "no message")


def test_sent_setpoints_hold_until_the_next_and_are_zero_before_the_first():
    sent = [(1.05, (0.0, 2.0, 0.0)), (1.10, (1.0, 0.0, 0.0))]
    cmd = sent_commands(sent, np.array([1000, 1050, 1099, 1100, 1500]))
    np.testing.assert_allclose(cmd[:, 0], [0, 2, 2, 0, 0])
    np.testing.assert_allclose(cmd[:, 1], [0, 0, 0, 1, 1])
    assert sent_commands([], np.array([1, 2])).shape == (2, 3)
