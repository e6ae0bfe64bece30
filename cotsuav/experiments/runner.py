"""Fly a list of experiments on a vehicle backend and record them in the dataset schema."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
import pandas as pd

from ..dataset import Run, runs_to_frame
from ..vehicles import BATCHED, Vehicle, make_vehicle
from .campaign import Campaign, Experiment

Progress = Callable[[int, int], None]


def fly_batch(
    vehicle: Vehicle,
    experiments: Sequence[Experiment],
    progress: Progress | None = None,
) -> list[Run]:
    """Fly ``experiments`` side by side, one per vehicle of the batch (``vehicle.n`` of them).

    Each vehicle gets its experiment's command on its axis and zero on the others. A sample
    ``k`` is logged as ``(t_k, cmd_k, vel_k)``: the command sent at ``t_k`` and the velocity
    measured at ``t_k``, before that command acts.
    """
    if vehicle.n != len(experiments):
        raise ValueError(f"batch of {vehicle.n} vehicles for {len(experiments)} experiments")
    dt = vehicle.dt
    lengths = np.array([int(round(e.duration_s / dt)) + 1 for e in experiments])
    steps = int(lengths.max())
    t = np.arange(steps) * dt
    axes = np.array([e.axis_index for e in experiments])
    cmds = np.stack([e.command(t) for e in experiments])  # (n, steps)
    vel = np.empty((len(experiments), steps))
    state = vehicle.reset()
    rows = np.arange(len(experiments))
    full = np.zeros((len(experiments), 3))
    for k in range(steps):
        vel[:, k] = state.velocity[rows, axes]
        full[rows, axes] = cmds[:, k]
        vehicle.command(full)
        state = vehicle.step()
        if progress is not None and (k % 50 == 0 or k == steps - 1):
            progress(k + 1, steps)
    return [
        Run(e.run, e.kind, e.axis, e.amplitude, e.omega, t[:n].copy(), cmds[i, :n], vel[i, :n])
        for i, (e, n) in enumerate(zip(experiments, lengths, strict=True))
    ]


def acquire(
    campaign: Campaign | None = None,
    vehicle: str = "builtin",
    seed: int | None = 0,
    progress: Progress | None = None,
    workers: int | None = None,
    **vehicle_options: object,
) -> pd.DataFrame:
    """Run a campaign on a vehicle backend and return the dataset table.

    Batched backends fly every run at once. The others fly one vehicle per run, each seeded
    ``seed + i`` (run ``i``), in ``workers`` processes (default: the CPUs this process may
    use); the data do not depend on ``workers``. The processes are spawned, so a script that
    calls this with ``workers > 1`` needs the usual ``if __name__ == "__main__":`` guard.
    """
    campaign = campaign or Campaign()
    experiments = campaign.experiments()
    if vehicle in BATCHED:
        with make_vehicle(vehicle, n=len(experiments), seed=seed, **vehicle_options) as v:
            return runs_to_frame(fly_batch(v, experiments, progress))
    seeds = [None if seed is None else seed + i for i in range(len(experiments))]
    workers = min(workers or available_cpus(), len(experiments))
    if workers <= 1:
        runs = []
        total = len(experiments)
        for i, e in enumerate(experiments):

            def sub(k: int, n: int, i: int = i) -> None:
                if progress is not None:
                    progress(i * n + k, total * n)

            runs.append(fly_one(vehicle, seeds[i], vehicle_options, e, sub))
        return runs_to_frame(runs)
    return runs_to_frame(
        _fly_in_processes(
            vehicle, seeds, vehicle_options, experiments, workers, progress, campaign.sample_rate_hz
        )
    )


def fly_one(
    vehicle: str,
    seed: int | None,
    options: dict,
    experiment: Experiment,
    progress: Progress | None = None,
) -> Run:
    """Fly one experiment on a fresh single vehicle of backend ``vehicle``."""
    with make_vehicle(vehicle, n=1, seed=seed, **options) as v:
        return fly_batch(v, [experiment], progress)[0]


def available_cpus() -> int:
    """CPUs this process may run on (the affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def _fly_in_processes(
    vehicle: str,
    seeds: list[int | None],
    options: dict,
    experiments: list[Experiment],
    workers: int,
    progress: Progress | None,
    rate_hz: float,
) -> list[Run]:
    """Fly each experiment in a pool of processes; runs come back in campaign order.

    Progress counts the samples of the finished runs. The longest runs go first so that the
    pool does not wait on one long run at the end.
    """
    samples = [int(round(e.duration_s * rate_hz)) + 1 for e in experiments]
    total, done = sum(samples), 0
    order = sorted(range(len(experiments)), key=lambda i: -experiments[i].duration_s)
    runs: list[Run | None] = [None] * len(experiments)
    if progress is not None:
        progress(0, total)
    # spawn, not fork: the caller may hold threads (a progress bar's refresh thread).
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        futures = {
            pool.submit(fly_one, vehicle, seeds[i], options, experiments[i]): i for i in order
        }
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                runs[i] = fut.result()
                done += samples[i]
                if progress is not None:
                    progress(done, total)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [r for r in runs if r is not None]
