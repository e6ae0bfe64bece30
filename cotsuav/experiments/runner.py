"""Fly a list of experiments on a vehicle backend and record them in the dataset schema."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from ..dataset import Run, runs_to_frame
from ..errors import ConfigError
from ..vehicles import BATCHED, Vehicle, keeps_session, make_vehicle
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


def fly_timed(vehicle: Vehicle, experiment: Experiment, progress: Progress | None = None) -> Run:
    """Fly one experiment on a real-time vehicle, recording the measured time base.

    ``vehicle.reset()`` starts the run clock; each ``step()`` blocks until the vehicle's next
    command slot and returns a state stamped by the vehicle's own clock (for MAVLink, the
    autopilot's ``time_boot_ms``). Sample ``k`` is ``(t_k, cmd_k, vel_k)``: the measured time
    and velocity, and the command computed at ``t_k`` and sent at that slot (after the
    vehicle's speed limits, as ``vehicle.commanded`` reports it). A slot that brought no new
    telemetry (a lost packet) is not recorded, so ``t`` stays strictly increasing.
    """
    e = experiment
    axis = e.axis_index
    state = vehicle.reset()
    t0 = state.t
    full = np.zeros((1, 3))
    ts: list[float] = []
    cmds: list[float] = []
    vels: list[float] = []
    while (tk := state.t - t0) <= e.duration_s + 1e-9:
        full[0, axis] = float(e.command(tk))
        vehicle.command(full)
        sent = np.asarray(getattr(vehicle, "commanded", full))[0, axis]
        if not ts or tk > ts[-1]:
            ts.append(tk)
            cmds.append(float(sent))
            vels.append(float(state.velocity[0, axis]))
        state = vehicle.step()
        if progress is not None and len(ts) % 20 == 0:
            progress(int(round(1000 * min(tk / e.duration_s, 1.0))), 1000)
    vehicle.command(np.zeros(3))
    if progress is not None:
        progress(1000, 1000)
    return Run(
        e.run, e.kind, e.axis, e.amplitude, e.omega, np.array(ts), np.array(cmds), np.array(vels)
    )


def _check_speed_limits(vehicle: Vehicle, experiments: Sequence[Experiment]) -> None:
    """Refuse a campaign whose commands exceed the vehicle's speed limits (they would be
    clipped, and the clipped runs would not be the experiments asked for)."""
    limits = getattr(vehicle, "max_speed_mps", None)
    if limits is None:
        return
    for e in experiments:
        limit = limits[e.axis_index]
        if e.amplitude > limit + 1e-9:
            raise ConfigError(
                f"run {e.run}: {e.amplitude:g} m/s exceeds the vehicle's speed limit "
                f"{limit:g} m/s on {e.axis} (lower the campaign's amplitudes or raise the limit)"
            )


def acquire(
    campaign: Campaign | None = None,
    vehicle: str = "builtin",
    seed: int | None = 0,
    progress: Progress | None = None,
    **vehicle_options: object,
) -> pd.DataFrame:
    """Run a campaign on a vehicle backend and return the dataset table.

    Batched backends fly every run at once; the others fly the runs one after the other.
    Session backends (a real aircraft over MAVLink) keep one vehicle for the whole campaign:
    one take-off, each run started at rest from ``reset()``, one landing at the end (also on
    Ctrl-C or an error).
    """
    experiments = (campaign or Campaign()).experiments()
    if vehicle in BATCHED:
        with make_vehicle(vehicle, n=len(experiments), seed=seed, **vehicle_options) as v:
            runs = fly_batch(v, experiments, progress)
    elif keeps_session(vehicle):
        runs = []
        total = len(experiments)
        with make_vehicle(vehicle, n=1, seed=seed, **vehicle_options) as v:
            _check_speed_limits(v, experiments)
            for i, e in enumerate(experiments):

                def sub(k: int, n: int, i: int = i) -> None:
                    if progress is not None:
                        progress(i * n + k, total * n)

                runs.append(fly_timed(v, e, sub))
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
