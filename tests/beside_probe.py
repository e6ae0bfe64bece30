"""Run by tests/test_identify_beside.py in a fresh interpreter, where no other thread runs
(a pytest worker may hold threads earlier tests left, and then no fork is made): fits the same
recording serially and with z beside x, and prints what it saw as one JSON object."""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_info

from cotsuav.dataset import read_dataset
from cotsuav.errors import DataError
from cotsuav.identification import ModelIdentifier
from cotsuav.identification import identify as identify_module
from cotsuav.identification.beside import Beside, can_fork, usable_cores

DATA = Path(__file__).parent / "data"


class CountingBeside(Beside):
    started: list[Beside] = []

    def __init__(self, fn):
        super().__init__(fn)
        CountingBeside.started.append(self)


def blas_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def with_sines_at(df: pd.DataFrame, axis: str, n: int) -> pd.DataFrame:
    """``df`` with ``axis``'s sine runs at its lowest ``n`` frequencies only."""
    sines = (df["axis"] == axis) & (df["kind"] == "sine")
    keep = sorted(df.loc[sines, "omega"].unique())[:n]
    return df[~sines | df["omega"].isin(keep)]


def error_of(fn) -> str | None:
    try:
        fn()
    except (DataError, RuntimeError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def child_state(child: Beside) -> dict:
    pid = child._process.pid
    return {"exitcode": child._process.exitcode, "reaped": not Path(f"/proc/{pid}").exists()}


def main() -> dict:
    out: dict = {"can_fork": can_fork(), "cores": usable_cores()}
    if not out["can_fork"]:
        return out
    identify_module.Beside = CountingBeside
    names = ("arducopter_sitl_x_high_accel.parquet", "arducopter_sitl_z_high_accel.parquet")
    df = pd.concat([read_dataset(DATA / f) for f in names], ignore_index=True)

    blas = blas_threads()
    serial = ModelIdentifier(n_jobs=1).fit(df, source="rec")
    out["serial_forks"] = len(CountingBeside.started)
    forked = ModelIdentifier().fit(df, source="rec")
    out["forks"] = len(CountingBeside.started)
    out["same_model"] = json.dumps(forked.model_) == json.dumps(serial.model_)
    out["axes"] = list(forked.model_["axes"])
    out["serial_z_asks"] = {
        r: why for r, why in serial.excluded_runs_.items() if r.startswith("z-") and "asks" in why
    }
    out["forked_z_asks"] = {r: forked.excluded_runs_.get(r) for r in out["serial_z_asks"]}
    out["same_z_fit"] = forked._to_bootstrap["z"][0].params == serial._to_bootstrap["z"][0].params
    out["child"] = child_state(CountingBeside.started[-1])
    out["blas_before"], out["blas_after"] = blas, blas_threads()

    cut_z = with_sines_at(df, "z", 5)
    out["z_error_serial"] = error_of(lambda: ModelIdentifier(n_jobs=1).fit(cut_z, source="cut"))
    out["z_error_forked"] = error_of(lambda: ModelIdentifier().fit(cut_z, source="cut"))

    CountingBeside.started.clear()
    cut_x = with_sines_at(df, "x", 4)
    out["x_error_forked"] = error_of(lambda: ModelIdentifier().fit(cut_x, source="cut"))
    out["x_error_children"] = [child_state(c) for c in CountingBeside.started]

    out["died"] = error_of(lambda: Beside(lambda: os._exit(3)).result())

    def fail():
        raise DataError("z.parquet: broken")

    out["raised"] = error_of(lambda: Beside(fail).result())
    out["returned"] = Beside(lambda: {"a": [1.5]}).result()

    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    out["can_fork_with_a_thread"] = can_fork()
    stop.set()
    worker.join()
    out["can_fork_after"] = can_fork()
    out["sigkill"] = -signal.SIGKILL
    return out


if __name__ == "__main__":
    json.dump(main(), sys.stdout)
