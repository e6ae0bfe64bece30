"""Point-to-point flight (paper, Section 6) for a batch of vehicles on one clock.

Each vehicle starts at the origin, climbs to ``takeoff_height_m`` (an SDK-style take-off:
a vertical velocity command), then its position controller flies it to its target. It
"lands" once the measured position error has stayed within ``+-band_m`` on every axis for
``hold_s`` seconds without a break; it then commands zero velocity and is done.

Times in the metrics: ``settle_time_s`` runs from the start of the move to the start of the
successful hold; ``land_time_s`` is the absolute time (from the start of the flight) at which
the hold completed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import ConfigError
from ..vehicles.base import Vehicle
from ..wind import DrydenWind

TAKEOFF, MOVE, LANDED = 0, 1, 2
TAKEOFF_SPEED_MPS = 1.0
TAKEOFF_GAIN = 1.5
TAKEOFF_BAND_M = 0.15
WIND_STREAM = 0x57494E44  # "WIND": spawns the gusts' stream from the flight's seed


@dataclass
class FlightPlan:
    """The move and the landing rule (SI units). ``target`` is ``(3,)`` or ``(n, 3)``."""

    target: np.ndarray
    takeoff_height_m: float = 1.5
    band_m: float = 0.08
    hold_s: float = 5.0
    duration_s: float = 60.0


@dataclass
class Environment:
    """Wind and payload per vehicle (arrays broadcast to ``(n,)``)."""

    wind_speed_mps: float | np.ndarray = 0.0
    wind_dir_deg: float | np.ndarray = 0.0
    gust_intensity: float | np.ndarray = 0.0
    payload_kg: float | np.ndarray = 0.0
    payload_at_s: float | np.ndarray = 0.0
    seed: int | None = None


@dataclass
class FlightResult:
    """Per-vehicle metrics and (if recorded) the trajectory of vehicle 0..n-1."""

    metrics: list[dict]
    trajectory: pd.DataFrame | None = None


class _Streams:
    """Running per-vehicle statistics, so big batches need no stored trajectory."""

    def __init__(self, n: int) -> None:
        self.sq_err = np.zeros((n, 3))
        self.count = np.zeros(n)
        self.max_cmd = np.zeros((n, 3))
        self.max_err_hold = np.zeros((n, 3))


def fly_batch(
    vehicle: Vehicle,
    controller: object,
    plan: FlightPlan,
    env: Environment | None = None,
    record: bool = True,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
) -> FlightResult:
    """Fly every vehicle of the batch to its target; see the module docstring.

    ``controller`` is any object with ``command(position, velocity, target) -> (n, 3)``.
    """
    env = env or Environment()
    for name, value, strict in (
        ("duration_s", plan.duration_s, True),
        ("band_m", plan.band_m, True),
        ("hold_s", plan.hold_s, False),
    ):
        if not np.isfinite(value) or value < 0 or (strict and value == 0):
            raise ConfigError(
                f"flight plan: {name} must be a finite number "
                f"{'>' if strict else '>='} 0, got {value}"
            )
    n, dt = vehicle.n, vehicle.dt
    target = np.broadcast_to(np.asarray(plan.target, float), (n, 3)).copy()
    steps = int(round(plan.duration_s / dt))
    wind = _make_wind(vehicle, env, n, dt, plan)
    payload = np.broadcast_to(np.asarray(env.payload_kg, float), (n,)).copy()
    payload_at = np.broadcast_to(np.asarray(env.payload_at_s, float), (n,)).copy()
    if _configures(vehicle):
        payload[:] = 0.0  # the vehicle carries it from take-off (configure_environment)
    attached = np.zeros(n, dtype=bool)
    if np.any(payload > 0) and not _supports(vehicle, "set_payload"):
        raise ConfigError(f"vehicle {type(vehicle).__name__} does not simulate payload")

    phase = np.full(n, TAKEOFF)
    move_start = np.full(n, np.nan)
    streak = np.zeros(n, dtype=int)
    settle_at = np.full(n, np.nan)
    land_at = np.full(n, np.nan)
    stats = _Streams(n)
    rows: list[np.ndarray] = []
    state = vehicle.reset()
    # An autopilot that reports its acceleration limits (read back from its parameters) gets
    # a braking surface it can follow, whatever the design assumed.
    limits = getattr(vehicle, "accel_limits_mps2", None)
    if limits is not None and hasattr(controller, "limit_braking"):
        controller.limit_braking(np.asarray(limits, float))
    # And one that reports its speed limits gets commands within them (ArduCopter flies past
    # WPNAV_SPEED_UP/_DN, faster than its model, where they are not).
    speeds = getattr(vehicle, "autopilot_speeds_mps", None)
    if hasattr(controller, "limit_speeds"):
        controller.limit_speeds(speeds)
    climb_cap = TAKEOFF_SPEED_MPS if speeds is None else min(TAKEOFF_SPEED_MPS, speeds[1])
    hover = np.zeros((n, 3))
    hover[:, 2] = plan.takeoff_height_m
    for k in range(steps):
        t = state.t
        due = (~attached) & (payload > 0) & (t >= payload_at)
        if due.any():
            attached |= due
            vehicle.set_payload(np.where(attached, payload, 0.0))
        if wind is not None:
            vehicle.set_wind(wind.step())
        pos, vel = state.position, state.velocity
        # Take-off: climb until near the operating height, then hand over to the controller.
        climbing = phase == TAKEOFF
        reached = climbing & (np.abs(pos[:, 2] - plan.takeoff_height_m) < TAKEOFF_BAND_M)
        phase[reached] = MOVE
        move_start[reached] = t
        moving = phase == MOVE
        cmd = np.zeros((n, 3))
        if moving.any():
            cmd = controller.command(pos, vel, target)
            cmd[~moving] = 0.0
            # Vehicles not yet handed over start from rest: keep the controller's memory of
            # the last command (its rate bound) at zero for them.
            if hasattr(controller, "u"):
                controller.u[~moving] = 0.0
        climb = np.clip(TAKEOFF_GAIN * (hover[:, 2] - pos[:, 2]), -climb_cap, climb_cap)
        cmd[phase == TAKEOFF] = 0.0
        cmd[phase == TAKEOFF, 2] = climb[phase == TAKEOFF]
        # Landing rule on the measured error.
        err = pos - target
        inside = moving & np.all(np.abs(err) <= plan.band_m, axis=1)
        streak = np.where(inside, streak + 1, 0)
        started = inside & (streak == 1)
        settle_at[started] = t
        stats.max_err_hold = np.where(
            started[:, None],
            np.abs(err),
            np.where(
                inside[:, None], np.maximum(stats.max_err_hold, np.abs(err)), stats.max_err_hold
            ),
        )
        # Landed once the streak has lasted hold_s (the first sample inside counts as 0 s).
        done = inside & (t - settle_at >= plan.hold_s - 1e-9)
        phase[done] = LANDED
        land_at[done] = t
        stats.sq_err[moving] += err[moving] ** 2
        stats.count[moving] += 1
        stats.max_cmd = np.maximum(stats.max_cmd, np.abs(cmd))
        vehicle.command(cmd)
        if record:
            rows.append(
                np.concatenate([[t], pos[0], vel[0], cmd[0], [phase[0]]])
                if n == 1
                else np.column_stack([np.full(n, t), np.arange(n), pos, vel, cmd, phase])
            )
        if on_step is not None:
            on_step(t, pos, cmd)
        if progress is not None and (k % 50 == 0 or k == steps - 1):
            progress(k + 1, steps)
        if np.all(phase == LANDED):
            break
        state = vehicle.step()
    if progress is not None:
        progress(steps, steps)
    metrics = _metrics(plan, target, move_start, settle_at, land_at, phase, stats)
    traj = _trajectory(rows, n) if record else None
    return FlightResult(metrics, traj)


def _supports(vehicle: Vehicle, method: str) -> bool:
    return getattr(type(vehicle), method) is not getattr(Vehicle, method)


def _configures(vehicle: Vehicle) -> bool:
    """Whether the vehicle simulates its environment itself (an autopilot simulator):
    ``configure(wind_speed_mps, wind_dir_deg, turbulence_mps, payload_kg)`` before take-off."""
    return callable(getattr(vehicle, "configure", None))


def configure_environment(vehicle: Vehicle, env: Environment, height_m: float) -> None:
    """Hand ``env`` to a vehicle that simulates it itself (one vehicle): mean wind, the
    turbulence of the same Dryden gusts at ``height_m`` (their horizontal sigma, m/s) and the
    payload, carried from take-off.

    Raises
    ------
    ConfigError
        A payload attached later than take-off (``payload_at_s`` > 0): the simulator carries
        it as frame mass from launch.
    """
    from ..vehicles.sitl import turbulence_mps

    def one(value) -> float:
        return float(np.mean(np.asarray(value, float)))

    speed, payload, at = one(env.wind_speed_mps), one(env.payload_kg), one(env.payload_at_s)
    if payload > 0 and at > 0:
        raise ConfigError(
            f"vehicle {type(vehicle).__name__}: a payload attached at {at:g} s cannot be "
            "simulated (it is frame mass from take-off); use --payload-at 0"
        )
    turb = turbulence_mps(speed, one(env.gust_intensity), max(height_m, 1.0))
    vehicle.configure(  # type: ignore[attr-defined]
        wind_speed_mps=speed,
        wind_dir_deg=one(env.wind_dir_deg),
        turbulence_mps=turb,
        payload_kg=payload,
    )


def _make_wind(
    vehicle: Vehicle, env: Environment, n: int, dt: float, plan: FlightPlan
) -> DrydenWind | None:
    speed = np.broadcast_to(np.asarray(env.wind_speed_mps, float), (n,))
    gust = np.broadcast_to(np.asarray(env.gust_intensity, float), (n,))
    if _configures(vehicle):
        height = float(np.mean(np.broadcast_to(np.asarray(plan.target, float), (n, 3))[:, 2]))
        configure_environment(vehicle, env, height)
        return None
    if not np.any(speed > 0):
        return None
    if not _supports(vehicle, "set_wind"):
        raise ConfigError(f"vehicle {type(vehicle).__name__} does not simulate wind")
    height = float(np.mean(np.broadcast_to(np.asarray(plan.target, float), (n, 3))[:, 2]))
    # Its own random stream: the vehicle's sensor noise is seeded with the same number.
    seed = None if env.seed is None else np.random.SeedSequence([env.seed, WIND_STREAM])
    return DrydenWind(
        speed, env.wind_dir_deg, n=n, dt=dt, altitude_m=max(height, 1.0), intensity=gust, seed=seed
    )


def _metrics(plan, target, move_start, settle_at, land_at, phase, stats) -> list[dict]:
    out = []
    rms = np.sqrt(stats.sq_err / np.maximum(stats.count, 1)[:, None])
    for i in range(len(phase)):
        landed = bool(phase[i] == LANDED)
        settle = float(settle_at[i] - move_start[i]) if landed else None
        out.append(
            {
                "landed": landed,
                "settle_time_s": settle,
                "land_time_s": float(land_at[i]) if landed else None,
                "move_start_s": None if np.isnan(move_start[i]) else float(move_start[i]),
                "band_m": plan.band_m,
                "hold_s": plan.hold_s,
                "target_m": target[i].tolist(),
                "rms_error_m": dict(zip("xyz", rms[i].tolist(), strict=True)),
                "max_abs_error_after_settle_m": (
                    dict(zip("xyz", stats.max_err_hold[i].tolist(), strict=True))
                    if landed
                    else None
                ),
                "max_command_mps": dict(zip("xyz", stats.max_cmd[i].tolist(), strict=True)),
            }
        )
    return out


def _trajectory(rows: list[np.ndarray], n: int) -> pd.DataFrame:
    cols = ["t", "px", "py", "pz", "vx", "vy", "vz", "cmd_x", "cmd_y", "cmd_z", "phase"]
    if n == 1:
        return pd.DataFrame(np.array(rows), columns=cols)
    arr = np.concatenate(rows)
    return pd.DataFrame(arr, columns=["t", "vehicle", *cols[1:]])
