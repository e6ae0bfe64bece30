"""Fly a list of experiments on a vehicle backend and record them in the dataset schema."""

from __future__ import annotations

from collections.abc import Callable, Sequence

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
    **vehicle_options: object,
) -> pd.DataFrame:
    """Run a campaign on a vehicle backend and return the dataset table.

    Batched backends fly every run at once; the others fly the runs one after the other.
    """
    experiments = (campaign or Campaign()).experiments()
    if vehicle in BATCHED:
        with make_vehicle(vehicle, n=len(experiments), seed=seed, **vehicle_options) as v:
            runs = fly_batch(v, experiments, progress)
    else:
        runs = []
        total = len(experiments)
        for i, e in enumerate(experiments):
            run_seed = None if seed is None else seed + i
            with make_vehicle(vehicle, n=1, seed=run_seed, **vehicle_options) as v:

                def sub(k: int, n: int, i: int = i) -> None:
                    if progress is not None:
                        progress(i * n + k, total * n)

                runs += fly_batch(v, [e], sub)
    return runs_to_frame(runs)
