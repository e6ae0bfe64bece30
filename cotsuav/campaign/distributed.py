"""Campaign cases as tasks on dask.distributed, results streamed to a Parquet dataset.

The cases are cut into chunks (:data:`~cotsuav.campaign.fly.CHUNK` cases per task: numpy
batches for the simulators, one case for an autopilot simulator), submitted to a Dask
cluster, and each finished chunk is written at once, atomically, as one file of the dataset
folder ``OUT/parts/`` (``part-FIRST-LAST.parquet``). So an interrupted campaign keeps what it
finished, and ``resume`` flies only the cases without a result. A task that raises (a worker
lost, an unexpected error) becomes rows with status "failed" and the reason; the campaign goes
on.

The cluster is a :class:`distributed.LocalCluster` on 127.0.0.1 with ``workers`` processes of
one thread each, or the scheduler at ``scheduler`` (``tcp://HOST:8786``; start its workers
with ``--nthreads 1``). On a local cluster worker ``k`` flies its SITL cases on instance
``instance_base + k``; on another cluster each worker's name must be its index (``dask worker
--name K``).

Every autopilot simulator a task starts writes ``OUT/running-CASE-KIND.json`` with its pid
while it flies; when the campaign is interrupted, the simulators still named there are
stopped by that pid (a worker killed under a simulator cannot stop it itself).
"""

from __future__ import annotations

import json
import logging
import os
import signal
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from ..errors import ConfigError
from ..fileio import write_atomic
from ..vehicles.launcher import wait_gone
from .fly import CHUNK, RESULT_COLUMNS, failed_rows, fly_cases

PARTS = "parts"
#: Wait for a simulator to stop after SIGTERM before SIGKILL (s).
STOP_TIMEOUT_S = 5.0


def finished_cases(out: str | os.PathLike[str], kinds: list[str]) -> set[int]:
    """Cases with a result row for every controller in ``kinds`` in ``OUT/parts/``."""
    folder = Path(out) / PARTS
    files = sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []
    if not files:
        return set()
    done = pd.concat([pd.read_parquet(f, columns=["case", "controller"]) for f in files])
    per_case = done.groupby("case")["controller"].agg(set)
    return {int(c) for c, have in per_case.items() if set(kinds) <= have}


def read_parts(out: str | os.PathLike[str]) -> pd.DataFrame:
    """Every result row streamed so far (the latest row of a case and controller wins)."""
    folder = Path(out) / PARTS
    files = sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []
    if not files:
        return pd.DataFrame(columns=list(RESULT_COLUMNS))
    rows = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return rows.drop_duplicates(["case", "controller"], keep="last").reset_index(drop=True)


def _task(vehicle, cases, model, ctrl, kinds, seed, options, duration_s) -> pd.DataFrame:
    """One chunk, on a worker: its SITL instance from the worker's index."""
    options = dict(options)
    if vehicle == "sitl":
        from distributed import get_worker

        try:
            index = int(get_worker().name)
        except (ValueError, TypeError):
            raise ConfigError(
                f"dask worker {get_worker().name!r}: name SITL workers by index (--name K)"
            ) from None
        options["instance"] = int(options.pop("instance_base", 1)) + index
    options.pop("instance_base", None)
    return fly_cases(vehicle, cases, model, ctrl, kinds, seed, options, duration_s)


def run_distributed(
    vehicle: str,
    cases: pd.DataFrame,
    model: dict,
    ctrl: dict,
    kinds: list[str],
    out: str | os.PathLike[str],
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    options: dict | None = None,
    duration_s: float = 60.0,
    chunk: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Fly the ``cases`` not finished yet in ``OUT/parts/`` (module docstring).

    Returns every result row in ``OUT/parts/`` (this run's and earlier ones').
    """
    from distributed import Client, LocalCluster, as_completed

    out = Path(out)
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    done = finished_cases(out, kinds)
    todo = cases[~cases["case"].isin(done)]
    size = chunk or CHUNK[vehicle]
    chunks = [todo.iloc[i : i + size] for i in range(0, len(todo), size)]
    total, finished = len(cases), len(cases) - len(todo)
    if progress is not None:
        progress(finished, total)
    if not chunks:
        return read_parts(out)
    options = {**(options or {}), "workdir": str(out.resolve())}
    cluster = None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",  # its HTTP server, on loopback, any free port
            silence_logs=logging.ERROR,
        )
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futures = {
                client.submit(
                    _task, vehicle, c, model, ctrl, kinds, seed, options, duration_s, pure=False
                ): c
                for c in chunks
            }
            for future in as_completed(futures):
                part = futures[future]
                try:
                    rows = future.result()
                except Exception as exc:  # noqa: BLE001 (a task's failure is recorded, not fatal)
                    reason = " ".join(str(exc).split()) or type(exc).__name__
                    rows = failed_rows(part, kinds, f"task failed: {reason}")
                first, last = int(part["case"].iloc[0]), int(part["case"].iloc[-1])
                write_atomic(
                    out / PARTS / f"part-{first:06d}-{last:06d}.parquet",
                    lambda p, r=rows: r.to_parquet(p, index=False),
                )
                finished += len(part)
                if progress is not None:
                    progress(finished, total)
    finally:
        try:
            if cluster is not None:
                cluster.close()
        finally:  # also when closing the cluster fails or is interrupted
            stop_orphans(out)
    return read_parts(out)


def stop_orphans(out: str | os.PathLike[str]) -> list[int]:
    """Stop the simulators still named in ``OUT/running-*.json`` (by their pid and process
    group, which a task started) and remove the notes; returns the pids signalled."""
    stopped = []
    for note in Path(out).glob("running-*.json"):
        try:
            pid = int(json.loads(note.read_text())["pid"])
        except (OSError, ValueError, KeyError, TypeError):
            note.unlink(missing_ok=True)
            continue
        try:
            os.killpg(pid, signal.SIGTERM)  # the simulator leads its own process group
            stopped.append(pid)
        except (ProcessLookupError, PermissionError):
            pass
        note.unlink(missing_ok=True)
    for pid in stopped:  # SIGTERM first, as the launcher does; what is left gets SIGKILL
        if not wait_gone(pid, STOP_TIMEOUT_S):
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            wait_gone(pid, 2.0)
    return stopped
