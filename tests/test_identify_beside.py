"""z fitted in a forked process beside x and y: the same model, errors where they belong."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import pandas as pd
import pytest
from threadpoolctl import threadpool_info

from cotsuav.dataset import read_dataset
from cotsuav.errors import DataError
from cotsuav.identification import ModelIdentifier
from cotsuav.identification import identify as identify_module
from cotsuav.identification.beside import Beside, can_fork, usable_cores

DATA = Path(__file__).parent / "data"
needs_fork = pytest.mark.skipif(not can_fork(), reason="no safe fork here (one core or threads)")


@pytest.fixture(scope="module")
def x_and_z() -> pd.DataFrame:
    """ArduCopter SITL's x and z campaigns of one tune, as one recording."""
    names = ("arducopter_sitl_x_high_accel.parquet", "arducopter_sitl_z_high_accel.parquet")
    return pd.concat([read_dataset(DATA / f) for f in names], ignore_index=True)


def with_sines_at(df: pd.DataFrame, axis: str, n: int) -> pd.DataFrame:
    """``df`` with ``axis``'s sine runs at its lowest ``n`` frequencies only."""
    sines = (df["axis"] == axis) & (df["kind"] == "sine")
    keep = sorted(df.loc[sines, "omega"].unique())[:n]
    return df[~sines | df["omega"].isin(keep)]


class CountingBeside(Beside):
    started: list[Beside] = []

    def __init__(self, fn):
        super().__init__(fn)
        CountingBeside.started.append(self)


def blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


@needs_fork
def test_z_fitted_beside_gives_the_serial_model_byte_for_byte(x_and_z, monkeypatch):
    monkeypatch.setattr(identify_module, "Beside", CountingBeside)
    CountingBeside.started.clear()
    threads = blas_threads()
    serial = ModelIdentifier(n_jobs=1).fit(x_and_z, source="rec")
    assert CountingBeside.started == []
    forked = ModelIdentifier().fit(x_and_z, source="rec")
    assert len(CountingBeside.started) == 1
    assert json.dumps(forked.model_) == json.dumps(serial.model_)
    assert list(forked.model_["axes"]) == ["x", "z"]
    # the z runs its limits gated (in the child) came back with it
    asks = {
        r: why for r, why in serial.excluded_runs_.items() if r.startswith("z-") and "asks" in why
    }
    assert asks and {r: forked.excluded_runs_.get(r) for r in asks} == asks
    assert forked._to_bootstrap["z"][0].params == serial._to_bootstrap["z"][0].params
    # the child ended on its own and was reaped; the BLAS threads are the caller's again
    (child,) = CountingBeside.started
    assert child._process.exitcode == 0
    assert not Path(f"/proc/{child._process.pid}").exists()
    assert blas_threads() == threads


@needs_fork
def test_a_z_error_from_the_child_is_raised_as_serially(x_and_z):
    # z's sine runs at five frequencies: fewer than identification needs
    z = x_and_z[x_and_z["axis"] == "z"]
    keep = sorted(z.loc[z["kind"] == "sine", "omega"].unique())[:5]
    cut = x_and_z[
        (x_and_z["axis"] != "z") | (x_and_z["kind"] != "sine") | x_and_z["omega"].isin(keep)
    ]
    with pytest.raises(DataError) as serial:
        ModelIdentifier(n_jobs=1).fit(cut, source="cut.parquet")
    with pytest.raises(DataError) as forked:
        ModelIdentifier().fit(cut, source="cut.parquet")
    assert str(forked.value) == str(serial.value)
    assert "axis z has sine runs at 5 frequencies" in str(forked.value)


@needs_fork
def test_an_x_error_stops_the_child_and_wins(x_and_z, monkeypatch):
    monkeypatch.setattr(identify_module, "Beside", CountingBeside)
    CountingBeside.started.clear()
    x = x_and_z[x_and_z["axis"] == "x"]
    keep = sorted(x.loc[x["kind"] == "sine", "omega"].unique())[:4]
    cut = x_and_z[
        (x_and_z["axis"] != "x") | (x_and_z["kind"] != "sine") | x_and_z["omega"].isin(keep)
    ]
    with pytest.raises(DataError, match="axis x has sine runs at 4 frequencies"):
        ModelIdentifier().fit(cut, source="cut.parquet")
    # x's check comes before any fit; the child, still fitting z, was killed and reaped
    (child,) = CountingBeside.started
    assert child._process.exitcode == -signal.SIGKILL
    assert not Path(f"/proc/{child._process.pid}").exists()


def test_a_child_that_dies_is_an_error_naming_its_exit_status():
    if not can_fork():
        pytest.skip("no safe fork here")
    with pytest.raises(RuntimeError, match=r"died \(exit status 3\)"):
        Beside(lambda: os._exit(3)).result()


def test_an_exception_in_the_child_is_raised_in_the_caller():
    if not can_fork():
        pytest.skip("no safe fork here")

    def fail():
        raise DataError("z.parquet: broken")

    with pytest.raises(DataError, match="z.parquet: broken"):
        Beside(fail).result()
    assert Beside(lambda: {"a": [1.5]}).result() == {"a": [1.5]}


def test_no_fork_while_another_thread_runs():
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    try:
        assert not can_fork()
    finally:
        stop.set()
        worker.join()
    if usable_cores() >= 2 and os.uname().sysname == "Linux":
        assert can_fork()


def test_n_jobs_is_validated():
    with pytest.raises(ValueError, match="n_jobs"):
        ModelIdentifier(n_jobs=0)
