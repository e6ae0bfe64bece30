"""The flight stage: fly a controller file point to point on a model file's vehicle.

``fly_stage`` writes, per controller flown, ``metrics.json`` and ``trajectory.csv``; with
more than one controller each goes to ``DIR/<kind>/`` and ``DIR/comparison.json`` plus the
figure "Comparison of PD and SMC performance" compare them on the same seed and conditions.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from ..control import build_controller, read_controller
from ..control.controller_file import section
from ..control.design import AXES
from ..errors import ConfigError
from ..fileio import write_atomic, write_json
from ..identification import read_model
from ..identification.model_file import accel_bound, require_all_axes
from ..simulation.bounds import move_bound
from ..simulation.fly import Environment, FlightPlan, fly_batch
from ..vehicles import check_vehicle_name, is_sitl_name, keeps_session, log_options, make_vehicle
from .design import design_controller


def accel_limits(model: dict, vehicle: object = None) -> np.ndarray:
    """Per-axis acceleration limits (m/s^2, NaN where unknown) for the time-optimal bound:
    what the vehicle reports (an autopilot's configured limits, read back from it), else the
    least of the model's ``accel_limit_mps2`` and authority up and down
    (:func:`~cotsuav.identification.model_file.accel_bound`), else none.

    The vehicle's own limits come first: the bound is the vehicle's, and an owner may have
    re-tuned the autopilot since the model was identified.
    """
    reported = getattr(vehicle, "accel_limits_mps2", None)
    if reported is not None:
        reported = np.asarray(reported, dtype=float)
        reported = reported[0] if reported.ndim == 2 else reported  # one vehicle of a batch
    out = np.full(3, np.nan)
    for i, a in enumerate(AXES):
        value = accel_bound(model["axes"][a])
        if reported is not None and np.isfinite(reported[i]):
            value = reported[i]
        if value is not None:
            out[i] = float(value)
    return out


def flight_metrics(
    metrics: dict,
    model: dict,
    ctrl_section: dict,
    plan: FlightPlan,
    accel_limits_mps2: np.ndarray | None = None,
    speeds_mps: tuple[float, float, float] | None = None,
) -> dict:
    """Add the velocity limit and the time-optimal bound (under the velocity limit and, where
    known, the acceleration limits) to one vehicle's metrics.

    The velocity limit is the controller's ``u_max``, within the autopilot's speeds where it
    reports them (``speeds_mps``: horizontal, climb, descent; the climb or the descent as the
    move goes), as the controller flew it (:mod:`~cotsuav.control.envelope`)."""
    start = np.array([0.0, 0.0, plan.takeoff_height_m])
    delta = np.asarray(metrics["target_m"]) - start
    ctrl_section = within_speeds(ctrl_section, speeds_mps, climbing=delta[2] >= 0)
    bound = move_bound(model, ctrl_section, delta, accel_limits_mps2)
    settle = metrics["settle_time_s"]
    limits = (
        None
        if accel_limits_mps2 is None
        else [None if not np.isfinite(v) else float(v) for v in accel_limits_mps2]
    )
    return {
        **metrics,
        "velocity_limit_mps": {a: float(ctrl_section[a]["u_max"]) for a in AXES},
        "accel_limit_mps2": None if limits is None else dict(zip(AXES, limits, strict=True)),
        "time_optimal_bound_s": bound,
        "settle_to_bound_ratio": None if settle is None or bound == 0 else settle / bound,
    }


def within_speeds(
    ctrl_section: dict, speeds_mps: tuple[float, float, float] | None, climbing: bool
) -> dict:
    """A controller section whose per-axis ``u_max`` (m/s) is within an autopilot's speeds
    (horizontal, climb, descent; None: unchanged)."""
    if speeds_mps is None:
        return ctrl_section
    horizontal, climb, descent = speeds_mps
    caps = {"x": horizontal, "y": horizontal, "z": climb if climbing else descent}
    return {
        **ctrl_section,
        **{
            a: {**ctrl_section[a], "u_max": min(float(ctrl_section[a]["u_max"]), caps[a])}
            for a in AXES
        },
    }


def fly_stage(
    model_path: str | os.PathLike[str],
    controllers: list[str],
    out: str | os.PathLike[str],
    target: tuple[float, float, float],
    controller_file: str | os.PathLike[str] | None = None,
    profile: str | None = None,
    vehicle: str = "builtin",
    env: Environment | None = None,
    duration_s: float = 60.0,
    takeoff_height_m: float = 1.5,
    band_m: float = 0.08,
    hold_s: float = 5.0,
    seed: int = 0,
    progress=None,
) -> dict[str, dict]:
    """Fly each controller on the same seed and conditions; write metrics and trajectories."""
    check_vehicle_name(vehicle)
    model = read_model(model_path)
    require_all_axes(model, model_path)
    if controller_file is not None:
        ctrl = read_controller(controller_file)
        for kind in controllers:
            if kind not in ctrl:
                raise ConfigError(f"{controller_file}: no '{kind}' section")
        if "smc" in controllers and profile is not None and profile not in ctrl["smc"]["profiles"]:
            raise ConfigError(
                f"{controller_file}: unknown profile {profile!r} (have: "
                f"{', '.join(ctrl['smc']['profiles'])})"
            )
    else:
        # The PD is tuned by experiments on the vehicle it will fly, when that is a simulator
        # (an autopilot simulator included); a real aircraft cannot fly the dozens of tuning
        # flights, so it gets the built-in's.
        tune_on = "builtin" if keeps_session(vehicle) and not is_sitl_name(vehicle) else vehicle
        bar = progress or (lambda label: nullcontext(None))
        with bar(f"tune PD on {tune_on}") if "pd" in controllers else nullcontext(None) as up:
            ctrl = design_controller(
                model, tune_pd_on=tune_on if "pd" in controllers else None, seed=seed, progress=up
            )
    env = env or Environment(seed=seed)
    plan = FlightPlan(
        target=np.asarray(target, float),
        takeoff_height_m=takeoff_height_m,
        band_m=band_m,
        hold_s=hold_s,
        duration_s=duration_s,
    )
    out = Path(out)
    bar = progress or (lambda label: nullcontext(None))
    results: dict[str, dict] = {}
    trajectories = {}
    # Every controller is built (and so checked) before anything flies or is written.
    built = {kind: build_controller(ctrl, kind, profile) for kind in controllers}
    for kind, controller in built.items():
        folder = out if len(controllers) == 1 else out / kind
        # A simulator cotsuav launches leaves its onboard log in the output folder.
        logs = log_options(vehicle, folder)
        with make_vehicle(vehicle, n=1, seed=seed, **logs) as veh, bar(f"fly {kind}") as update:
            res = fly_batch(veh, controller, plan, env, progress=update)
            limits = accel_limits(model, veh)
            speeds = getattr(veh, "autopilot_speeds_mps", None)
        metrics = flight_metrics(
            res.metrics[0], model, section(ctrl, kind, profile), plan, limits, speeds
        )
        metrics |= {
            "controller": kind,
            "profile": profile if kind == "smc" else None,
            "vehicle": vehicle,
            "seed": seed,
            "conditions": _conditions(env),
        }
        write_json(folder / "metrics.json", metrics)
        traj = res.trajectory
        write_atomic(folder / "trajectory.csv", lambda p, tr=traj: tr.to_csv(p, index=False))
        results[kind] = metrics
        trajectories[kind] = traj
    from ..report.flight_figures import comparison_figure

    name = "comparison.png" if len(controllers) > 1 else "position_error.png"
    comparison_figure(trajectories, plan, out / name)
    if len(controllers) > 1:
        write_json(out / "comparison.json", results)
    return results


def _conditions(env: Environment) -> dict:
    return {
        "wind_speed_mps": float(np.mean(env.wind_speed_mps)),
        "wind_dir_deg": float(np.mean(env.wind_dir_deg)),
        "gust_intensity": float(np.mean(env.gust_intensity)),
        "payload_kg": float(np.mean(env.payload_kg)),
        "payload_at_s": float(np.mean(env.payload_at_s)),
    }


def parse_target(text: str) -> tuple[float, float, float]:
    try:
        parts = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise ConfigError(f"--target: expected X,Y,Z in metres, got {text!r}") from None
    if len(parts) != 3 or not all(np.isfinite(parts)):
        raise ConfigError(f"--target: expected X,Y,Z in metres, got {text!r}")
    return parts  # type: ignore[return-value]
