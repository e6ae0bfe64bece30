"""Onboard logs kept beside a dataset never replace the logs of an earlier flight."""

from __future__ import annotations

import stat

from cotsuav.vehicles.launcher import ArduCopterSITL, free_name


def _fake_binary(tmp_path):
    binary = tmp_path / "arducopter"
    binary.write_text("#!/bin/sh\n")
    binary.chmod(binary.stat().st_mode | stat.S_IXUSR)
    return binary


def test_a_second_flights_log_is_kept_beside_the_first(tmp_path):
    sitl = ArduCopterSITL(binary=_fake_binary(tmp_path), instance=3)
    sitl.workdir = tmp_path / "work"  # as a started simulator has it (no process here)
    (sitl.workdir / "logs").mkdir(parents=True)
    kept = tmp_path / "kept"
    flown = []
    for flight in (b"first flight", b"second flight", b"third flight"):
        (sitl.workdir / "logs" / "00000001.BIN").write_bytes(flight)  # each boot's first log
        flown += sitl.copy_logs(kept)
    assert [p.name for p in flown] == ["00000001.BIN", "00000001-2.BIN", "00000001-3.BIN"]
    assert [p.read_bytes() for p in flown] == [b"first flight", b"second flight", b"third flight"]


def test_free_name_is_the_path_where_nothing_is_there(tmp_path):
    assert free_name(tmp_path / "12_00_01.ulg") == tmp_path / "12_00_01.ulg"
    (tmp_path / "12_00_01.ulg").write_text("x")
    (tmp_path / "12_00_01-2.ulg").write_text("x")
    assert free_name(tmp_path / "12_00_01.ulg") == tmp_path / "12_00_01-3.ulg"
