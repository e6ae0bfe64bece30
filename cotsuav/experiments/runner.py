"""Fly a list of experiments on a vehicle backend and record them in the dataset schema."""

from __future__ import annotations

import multiprocessing
import os
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
import pandas as pd

from ..dataset import Run, check_run, runs_to_frame
from ..errors import ConfigError, DataError, NotSettled, SafetyStop
from ..vehicles import BATCHED, Vehicle, keeps_session, make_vehicle
from .campaign import Campaign, Experiment
from .fence_guard import fence_brake_mps2, overruns

Progress = Callable[[int, int], None]
#: Called before each run of a session as ``(index, total, label)``: the run's position in
#: the campaign (from 0), the number of runs, and its id (with the retry, if it is one).
RunStart = Callable[[int, int, str], None]
Note = Callable[[str], None]
#: Times a session run refused by the dataset checks is flown again.
RETRIES = 2
#: A run with a start point holds the other two axes where it started with this velocity
#: per metre of drift (1/s), at most :data:`OFF_AXIS_HOLD_MAX_MPS` (:func:`fly_timed`).
OFF_AXIS_HOLD_GAIN = 0.3
OFF_AXIS_HOLD_MAX_MPS = 0.5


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


def fly_timed(
    vehicle: Vehicle,
    experiment: Experiment,
    progress: Progress | None = None,
    note: Note | None = None,
) -> Run:
    """Fly one experiment on a real-time vehicle, recording the measured time base.

    ``vehicle.reset()`` (to the experiment's start point, if it has one) starts the run clock;
    each ``step()`` blocks until the vehicle's next command slot and returns a state stamped
    by the vehicle's own clock (for MAVLink, the autopilot's ``time_boot_ms``); the command
    sent at a slot is the experiment's at the newest state's time.

    A run with a start point (a session vehicle's: an autopilot's) holds the other two axes
    where the reset left them, with a velocity of :data:`OFF_AXIS_HOLD_GAIN` per metre of
    drift (at most :data:`OFF_AXIS_HOLD_MAX_MPS`): a zero command there lets the vehicle drift
    with its velocity estimate (PX4 SIH, mass 1.3 kg in wind: 1.2-7.7 m of height over the x
    runs of one flight, and in another the 10 m fence ceiling was breached during an x sine;
    held, 2.0-7.8 m over a whole x/z campaign). Only the run's axis is recorded; the hold is a
    slow outer loop on the other axes. On a vehicle with a geofence (``fence_box_m``) an x/y
    run ends where its command toward a wall would take the vehicle past where it could stop
    inside it (:mod:`.fence_guard`): it is kept up to there (the dataset checks then judge
    it), the vehicle is held, and ``note`` (default: a warning) says where.

    A vehicle that records its telemetry (a ``recorded()`` method, as the MAVLink backend
    has) gives every sample since the reset up to ``duration_s``, each with the command in
    force at it (the last one sent before it, as sent). Otherwise sample ``k`` is one per
    slot, ``(t_k, cmd_k, vel_k)``: the measured time and velocity, and the command computed
    at ``t_k`` and sent at that slot (after the vehicle's speed limits, as
    ``vehicle.commanded`` reports it); a slot that brought no new telemetry (a lost packet) is
    not recorded, so ``t`` stays strictly increasing.
    """
    e = experiment
    axis = e.axis_index
    state = vehicle.reset() if e.start_m is None else vehicle.reset(np.array(e.start_m))
    recorded = getattr(vehicle, "recorded", None)
    t0 = state.t
    hold = None if e.start_m is None else np.array(state.position[0], dtype=float)
    off_axes = np.arange(3) != axis
    box = getattr(vehicle, "fence_box_m", None)
    guarded = box is not None and hold is not None and e.axis != "z"  # (z: see fence_guard)
    brake = fence_brake_mps2(vehicle) if guarded else None  # read once, before the loop
    cut: tuple[float, float] | None = None  # (t, position) where the run ended at the fence
    full = np.zeros((1, 3))
    ts: list[float] = []
    cmds: list[float] = []
    vels: list[float] = []
    while (tk := state.t - t0) <= e.duration_s + 1e-9:
        full[0] = 0.0
        if hold is not None:
            full[0, off_axes] = _off_axis_hold(state.position[0], hold)[off_axes]
        full[0, axis] = float(e.command(tk))
        if guarded:
            p, v = float(state.position[0, axis]), float(state.velocity[0, axis])
            if overruns(p, v, full[0, axis], box[0][axis], box[1][axis], brake):
                cut = (tk, p)
                break  # it could no longer stop inside the fence: the run ends here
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
    hold = getattr(vehicle, "hold", None)  # a real vehicle flies on while the run is checked
    if hold is not None:
        hold()
    if progress is not None:
        progress(1000, 1000)
    end_s = e.duration_s
    if cut is not None:
        end_s, where = cut
        (note or _warn)(
            f"run {e.run}: ended at {end_s:.1f} s of {e.duration_s:g} s at {e.axis} = "
            f"{where:.1f} m, where the vehicle could no longer stop inside the geofence "
            f"({box[0][axis]:g} to {box[1][axis]:g} m) on its command; kept up to there"
        )
        end_s -= 1e-6  # the samples before the cut, each with the run's own command
    if recorded is not None:
        t, cmd, vel = recorded()
        keep = (t >= t0 - 1e-9) & (t <= t0 + end_s + 1e-9)
        return Run(
            e.run, e.kind, e.axis, e.amplitude, e.omega,
            t[keep] - t0, cmd[keep, axis], vel[keep, axis],
        )  # fmt: skip
    return Run(
        e.run, e.kind, e.axis, e.amplitude, e.omega, np.array(ts), np.array(cmds), np.array(vels)
    )


def _off_axis_hold(position: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """The velocity (m/s, ENU) back toward ``hold`` (m) from ``position`` (m): zero where
    either is not finite (the vehicle's own guards handle a lost state)."""
    drift = np.asarray(position, dtype=float) - hold
    v = np.clip(-OFF_AXIS_HOLD_GAIN * drift, -OFF_AXIS_HOLD_MAX_MPS, OFF_AXIS_HOLD_MAX_MPS)
    return np.where(np.isfinite(v), v, 0.0)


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


#: The campaign's fields an autopilot's speed limits can change, as a note names them.
SPEED_FIELDS = (
    ("sine_amplitudes_xy", "x/y sines"),
    ("step_heights_xy", "x/y steps"),
    ("sine_amplitudes_z", "z sines"),
    ("step_heights_z", "z steps"),
    ("step_reversal_z", "z reversal up/down"),
)


def _within_autopilot_speeds(vehicle: Vehicle, campaign: Campaign, tell: Note) -> Campaign:
    """``campaign`` within the speed limits the vehicle's autopilot is configured with
    (``autopilot_speeds_mps``, read back; :meth:`~.campaign.Campaign.within_speeds`), with a
    note of what changed; as it is where the vehicle reports none."""
    speeds = getattr(vehicle, "autopilot_speeds_mps", None)
    if speeds is None:
        return campaign
    fitted = campaign.within_speeds(*speeds)
    changed = [
        f"{label} {_listed(getattr(fitted, name))} m/s (asked {_listed(getattr(campaign, name))})"
        for name, label in SPEED_FIELDS
        if getattr(fitted, name) != getattr(campaign, name)
    ]
    if changed:
        xy, up, down = speeds
        tell(
            f"the autopilot's speed limits (horizontal {xy:g}, climb {up:g}, descent {down:g} "
            f"m/s) bound the campaign: {'; '.join(changed)}"
        )
    return fitted


def _listed(values: Sequence[float] | None) -> str:
    return "none" if values is None else ", ".join(f"{v:g}" for v in values)


def _check_fence(vehicle: Vehicle, experiments: Sequence[Experiment]) -> None:
    """Refuse, before anything flies, a campaign whose start points or nominal travel
    (:meth:`~.campaign.Experiment.travel_m`, from the start along the axis) leave the
    vehicle's geofence box: the run would end the flight there (a safety stop)."""
    box = getattr(vehicle, "fence_box_m", None)
    if box is None:
        return
    lo, hi = (np.array(c, dtype=float) for c in box)
    for e in experiments:
        if e.start_m is None:
            continue
        start = np.array(e.start_m, dtype=float)
        far = start.copy()
        far[e.axis_index] += e.travel_m()
        for p in (start, far):
            if np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
                raise ConfigError(
                    f"run {e.run}: it goes to {tuple(np.round(p, 2).tolist())} m, outside the "
                    f"vehicle's geofence (+-{hi[0]:g} m, heights {lo[2]:g}-{hi[2]:g} m): "
                    "widen the fence (fence_xy_m, min_height_m, fence_height_m) or shorten "
                    "the campaign"
                )


def acquire(
    campaign: Campaign | None = None,
    vehicle: str = "builtin",
    seed: int | None = 0,
    progress: Progress | None = None,
    workers: int | None = None,
    on_run: RunStart | None = None,
    note: Note | None = None,
    retries: int = RETRIES,
    **vehicle_options: object,
) -> pd.DataFrame:
    """Run a campaign on a vehicle backend and return the dataset table.

    Batched backends fly every run at once. Session backends (a real aircraft over MAVLink)
    keep one vehicle for the whole campaign: one take-off, each run started at rest from
    ``reset()`` and recorded on the vehicle's clock (:func:`fly_timed`), one landing at the
    end (also on Ctrl-C or an error); one that reports its autopilot's speed limits
    (``autopilot_speeds_mps``) flies the campaign within them
    (:meth:`~.campaign.Campaign.within_speeds`, with a note where that changes it). Each
    session run is checked as ``identify`` would check it
    (:func:`~cotsuav.dataset.check_run`: a hole in the telemetry of more than 5 median
    sample periods, a step not settled, ...); a refused run, or one whose start point the
    vehicle did not come to rest at in time (:class:`~cotsuav.errors.NotSettled`: PX4 SIH's
    position hold wanders), is flown again up to ``retries`` times, then left out (the
    campaign goes on), each time with a note (``note(text)``;
    default: a warning); ``on_run`` is told which run starts. A safety stop (a geofence
    breach, a lost link: the vehicle holds and lands) ends the flight: the runs flown before
    it are returned, and a note names the stop and the runs not flown (with none flown, the
    :class:`~cotsuav.errors.SafetyStop` is raised). The others fly one vehicle
    per run, each seeded ``seed + i`` (run ``i``), in ``workers`` processes (default: the
    CPUs this process may use); the data do not depend on ``workers``. The processes are
    spawned, so a script that calls this with ``workers > 1`` needs the usual
    ``if __name__ == "__main__":`` guard.
    """
    campaign = campaign or Campaign()
    experiments = campaign.experiments()
    if vehicle in BATCHED:
        with make_vehicle(vehicle, n=len(experiments), seed=seed, **vehicle_options) as v:
            return runs_to_frame(fly_batch(v, experiments, progress))
    if keeps_session(vehicle):
        runs = _fly_session(
            vehicle, seed, vehicle_options, campaign, progress, on_run, note, retries
        )
        return runs_to_frame(runs)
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


def _fly_session(
    vehicle: str,
    seed: int | None,
    options: dict,
    campaign: Campaign,
    progress: Progress | None,
    on_run: RunStart | None = None,
    note: Note | None = None,
    retries: int = RETRIES,
) -> list[Run]:
    """Fly every experiment on one vehicle, one after the other, each checked and flown
    again when refused (see :func:`acquire`); the campaign within the autopilot's speed
    limits first (:func:`_within_autopilot_speeds`)."""
    tell = note or _warn
    runs = []
    left_out = []
    with make_vehicle(vehicle, n=1, seed=seed, **options) as v:
        asked = campaign.experiments()
        _check_speed_limits(v, asked)  # before anything is launched
        _check_fence(v, asked)
        experiments = _within_autopilot_speeds(v, campaign, tell).experiments()
        _check_fence(v, experiments)
        total = len(experiments)
        for i, e in enumerate(experiments):

            def sub(k: int, n: int, i: int = i) -> None:
                if progress is not None:
                    progress(i * n + k, total * n)

            try:
                _fly_checked(v, e, sub, i, total, on_run, tell, retries, runs, left_out)
            except SafetyStop as exc:
                # The vehicle held and landed: the runs flown before stand on their own (a
                # soft PX4 z loop left the fence floor on the campaign's 15th run of 16)
                if not runs:
                    raise
                rest = [x.run for x in experiments[i:]]
                tell(
                    f"{exc}; the flight ended there: {len(rest)} of {total} runs not flown "
                    f"({', '.join(rest)}); the {len(runs)} flown are kept"
                )
                break
    if not runs:
        raise DataError(f"acquire: every run was refused or did not start ({total} runs)")
    if left_out:
        tell(f"{len(left_out)} of {total} runs left out: {', '.join(left_out)}")
    return runs


def _fly_checked(
    v: Vehicle,
    e: Experiment,
    sub: Progress,
    i: int,
    total: int,
    on_run: RunStart | None,
    tell: Note,
    retries: int,
    runs: list[Run],
    left_out: list[str],
) -> None:
    """Fly ``e`` (run ``i`` of ``total``) until it is accepted, at most ``retries`` times
    again; into ``runs``, or its name into ``left_out``."""
    for attempt in range(retries + 1):
        if on_run is not None:
            on_run(i, total, e.run + (f" (retry {attempt})" if attempt else ""))
        try:  # a vehicle that did not settle at the start is still flying: again
            run = fly_timed(v, e, sub, tell)
            check_run(run, "acquire")
        except (DataError, NotSettled) as exc:
            if attempt < retries:
                tell(f"{exc}; flying it again (retry {attempt + 1} of {retries})")
                continue
            tell(f"{exc}; run {e.run!r} left out after {retries + 1} attempts")
            left_out.append(e.run)
            return
        runs.append(run)
        return


def _warn(text: str) -> None:
    warnings.warn(text, RuntimeWarning, stacklevel=3)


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
