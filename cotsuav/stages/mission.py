"""The mission stage: files in (model, controller, scene, pattern), files out (report, figures)."""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from ..control import read_controller
from ..errors import ConfigError
from ..fileio import write_json
from ..identification import read_model
from ..identification.model_file import require_all_axes
from ..mission.fence import fence_options
from ..mission.pattern import read_pattern
from ..mission.runner import PHASES, Mission, MissionConfig
from ..mission.scene import read_scene
from ..vehicles import check_vehicle_name, log_options, make_vehicle
from ..wind import DrydenWind
from .design import design_controller


def mission_stage(
    model_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    controller_file: str | os.PathLike[str] | None = None,
    vehicle: str = "builtin",
    scene_file: str | os.PathLike[str] | None = None,
    pattern_file: str | os.PathLike[str] | None = None,
    layers: int = 1,
    bricks: int | None = None,
    wind_speed_mps: float = 0.0,
    wind_dir_deg: float = 270.0,
    gusts: bool = False,
    laden_profile: str = "laden",
    seed: int = 0,
    gate_hold_s: float = 1.0,
    progress=None,
) -> dict:
    """Fly the mission and write ``DIR/mission.json``, ``DIR/wall.png``, ``DIR/timeline.png``.

    ``progress`` is a label -> progress-bar context factory, opened only once every input
    has been checked.
    """
    if layers not in (1, 2):
        raise ConfigError(f"--layers must be 1 or 2, got {layers}")
    if bricks is not None and bricks < 1:
        raise ConfigError(f"--bricks must be >= 1, got {bricks}")
    check_vehicle_name(vehicle)
    model = read_model(model_path)
    require_all_axes(model, model_path)
    ctrl = (
        read_controller(controller_file)
        if controller_file is not None
        else design_controller(model, tune_pd_on=None)
    )
    if "smc" not in ctrl:
        raise ConfigError(f"{controller_file}: the mission flies the SMC; no 'smc' section")
    source = controller_file or f"controller designed from {model_path}"
    for name in (laden_profile, "unladen"):
        if name not in ctrl["smc"]["profiles"]:
            raise ConfigError(
                f"{source}: no SMC profile {name!r} (have: {', '.join(ctrl['smc']['profiles'])})"
            )
    scene = read_scene(scene_file)
    pattern = read_pattern(pattern_file)
    if layers > len(pattern):
        raise ConfigError(f"--layers {layers}, but the pattern has {len(pattern)} line(s)")
    if not gate_hold_s >= 0:
        raise ConfigError(f"--gate-hold must be >= 0 s, got {gate_hold_s}")
    cfg = MissionConfig(
        layers=layers, max_bricks=bricks, laden_profile=laden_profile, gate_hold_s=gate_hold_s
    )
    # Before anything flies: the mission must fit the vehicle's geofence box; a simulator
    # that cotsuav launches gets a box that fits where the user set none.
    fence = fence_options(vehicle, scene, pattern, cfg)
    bar = progress or (lambda label: nullcontext(None))
    logs = log_options(vehicle, out)  # the onboard log of a simulator cotsuav launches
    with make_vehicle(vehicle, n=1, seed=seed, **fence, **logs) as veh, bar("mission") as update:
        wind = None
        if callable(getattr(veh, "configure", None)):  # an autopilot simulator: its own wind
            from ..simulation.fly import Environment, configure_environment

            gust = 1.0 if gusts else 0.0
            configure_environment(
                veh, Environment(wind_speed_mps, wind_dir_deg, gust), cfg.cruise_height_m
            )
        elif wind_speed_mps > 0:
            wind = DrydenWind(
                wind_speed_mps,
                wind_dir_deg,
                n=1,
                dt=veh.dt,
                altitude_m=cfg.cruise_height_m,
                intensity=1.0 if gusts else 0.0,
                seed=seed + 1,
            )
        mission = Mission(veh, ctrl, scene, pattern, cfg, wind=wind, seed=seed + 2)
        report = mission.run(update)
        report["measurement"] = measurement_notes(veh)
    report["conditions"] = {
        "vehicle": vehicle,
        "wind_speed_mps": wind_speed_mps,
        "wind_dir_deg": wind_dir_deg,
        "gusts": gusts,
        "seed": seed,
        "layers": layers,
        "laden_profile": laden_profile,
        "fence": fence or None,
    }
    out = Path(out)
    write_json(out / "mission.json", report)
    from ..report.mission_figures import timeline_figure, wall_figure

    wall_figure(report, scene, pattern, layers, out / "wall.png")
    timeline_figure(np.array(mission.timeline), PHASES, out / "timeline.png")
    return report


def measurement_notes(veh: object) -> dict[str, str]:
    """What the report's positions come from and how the grip was done, for ``veh``.

    Parameters
    ----------
    veh : Vehicle
        The vehicle flown.

    Returns
    -------
    dict
        ``placements``: the source of the placement errors; ``gripper``: whether the grip
        loads the vehicle.
    """
    if getattr(veh, "true_position", None) is not None:
        placements = "the simulator's true position at release"
    else:
        placements = (
            "the autopilot's telemetry: the measured position (LOCAL_POSITION_NED) at release"
        )
    if not hasattr(veh, "payload"):
        gripper = (
            "simulated in cotsuav: grip and release are decided by the mission (magnet "
            "tolerance, load-acceleration limit); the brick's mass does not load the vehicle "
            "(ArduCopter SITL's gripper simulation loads only a grab made on the ground, "
            "not one hovering on a brick)"
        )
    else:
        gripper = "simulated in cotsuav; the brick's mass is added to the vehicle at the grip"
    return {"placements": placements, "gripper": gripper}
