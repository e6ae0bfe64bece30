"""z fitted in a forked process beside x and y: the same model, errors where they belong.

The forks are made in a fresh interpreter (tests/beside_probe.py): a pytest worker may hold
threads that earlier tests left, and a process with other threads makes no fork."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cotsuav.identification import ModelIdentifier

PROBE = Path(__file__).parent / "beside_probe.py"


@pytest.fixture(scope="module")
def probe() -> dict:
    done = subprocess.run(
        [sys.executable, str(PROBE)], capture_output=True, text=True, timeout=300, check=True
    )
    seen = json.loads(done.stdout)
    if not seen["can_fork"]:
        pytest.skip(f"no fork on this machine ({seen['cores']} usable core(s))")
    return seen


def test_z_fitted_beside_gives_the_serial_model_byte_for_byte(probe):
    assert probe["serial_forks"] == 0 and probe["forks"] == 1
    assert probe["same_model"] and probe["same_z_fit"]
    assert probe["axes"] == ["x", "z"]
    # the z runs its limits gated (in the child) came back with it
    assert probe["serial_z_asks"] and probe["forked_z_asks"] == probe["serial_z_asks"]
    # the child ended on its own and was reaped; the BLAS threads are the caller's again
    assert probe["child"] == {"exitcode": 0, "reaped": True}
    assert probe["blas_after"] == probe["blas_before"]


def test_a_z_error_from_the_child_is_raised_as_serially(probe):
    assert probe["z_error_forked"] == probe["z_error_serial"]
    assert "axis z has sine runs at 5 frequencies" in probe["z_error_forked"]


def test_an_x_error_stops_the_child_and_wins(probe):
    assert "axis x has sine runs at 4 frequencies" in probe["x_error_forked"]
    # x's check comes before any fit; the child, still fitting z, was killed and reaped
    assert probe["x_error_children"] == [{"exitcode": probe["sigkill"], "reaped": True}]


def test_what_the_child_does_reaches_the_caller(probe):
    assert probe["died"] == "RuntimeError: the forked fit died (exit status 3)"
    assert probe["raised"] == "DataError: z.parquet: broken"
    assert probe["returned"] == {"a": [1.5]}


def test_no_fork_while_another_thread_runs(probe):
    assert probe["can_fork_with_a_thread"] is False and probe["can_fork_after"] is True


def test_n_jobs_is_validated():
    with pytest.raises(ValueError, match="n_jobs"):
        ModelIdentifier(n_jobs=0)
    assert ModelIdentifier(n_jobs=2).n_jobs == 2
