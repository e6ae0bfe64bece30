"""Fly a chunk of campaign cases on one vehicle backend: one result row per case and controller.

How each backend realises a case's columns (:mod:`cotsuav.campaign.cases`):

* ``builtin``: everything in its own dynamics, all cases of a chunk stepped together
  (numpy): the case's dead time on top of the vehicle's 0.04 s, its acceleration and jerk
  limits as the vehicle's command shaping (which it reports, as an autopilot does), Dryden
  gusts, the payload attached at ``payload_at_s``.
* ``rotorpy``: the 6-DOF vehicle, a chunk stepped together; the dead time in front of it
  (:class:`~cotsuav.vehicles.delay.DelayedVehicle`), the limits in its command shaping.
* ``sitl``: ArduCopter SITL, one case per task, one launch per controller: the limits are
  the autopilot's own parameters (``WPNAV_ACCEL``, ``WPNAV_ACCEL_Z`` in cm/s^2,
  ``PSC_JERK_XY``, ``PSC_JERK_Z`` in m/s^3), the payload frame mass from take-off, wind and
  gusts ``SIM_WIND_*``, the dead time in front of the MAVLink link.

A case that fails (the vehicle raises: a lost link, a killed simulator, a refused command)
gives rows with ``status`` "failed" and a one-line ``reason``; the others are "ok".
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..control import build_controller
from ..control.controller_file import section
from ..control.design import AXES
from ..errors import CotsuavError
from ..fileio import write_json
from ..simulation.bounds import move_bound
from ..simulation.fly import Environment, FlightPlan, fly_batch
from . import cases as C

VEHICLES = ("builtin", "rotorpy", "sitl")
TAKEOFF_HEIGHT_M = 1.5
DURATION_S = 60.0
#: Cases per task: the built-in vehicle steps a chunk in one numpy batch, RotorPy too; a
#: SITL case is one task (one simulator per worker at a time).
CHUNK = {"builtin": 250, "rotorpy": 25, "sitl": 1}
RESULT_COLUMNS = (
    "case",
    "controller",
    "status",
    "reason",
    "landed",
    "settle_time_s",
    "time_optimal_bound_s",
    "settle_to_bound_ratio",
    *(f"rms_error_{a}_m" for a in AXES),
    *(f"max_command_{a}_mps" for a in AXES),
    "wall_s",
)


def fly_cases(
    vehicle: str,
    cases: pd.DataFrame,
    model: dict,
    ctrl: dict,
    kinds: list[str],
    seed: int = 0,
    options: dict | None = None,
    duration_s: float = DURATION_S,
) -> pd.DataFrame:
    """Fly ``cases`` with each controller in ``kinds`` on backend ``vehicle``.

    Parameters
    ----------
    vehicle : {"builtin", "rotorpy", "sitl"}
    cases : DataFrame
        Rows of :func:`~cotsuav.campaign.cases.sample_cases`.
    model, ctrl : dict
        The model file the bound is computed on, and the controller file flown.
    kinds : list of str
        Controllers ("smc", "pd").
    seed : int
        Seed of the noise and gusts (mixed with the chunk's first case number).
    options : dict, optional
        ``sitl``: ``binary`` (path), ``instance`` (0-9), ``speedup``, ``workdir`` (folder for
        the onboard logs and the ``running-*.json`` note of the simulator's pid).
    duration_s : float
        Longest flight (s of vehicle time).

    Returns
    -------
    DataFrame
        :data:`RESULT_COLUMNS`, one row per case and controller.
    """
    if vehicle not in VEHICLES:
        raise CotsuavError(f"campaign: unknown vehicle {vehicle!r} ({', '.join(VEHICLES)})")
    options = dict(options or {})
    first = int(cases["case"].iloc[0])
    chunk_seed = int(np.random.SeedSequence([seed, first]).generate_state(1)[0])
    frames = []
    for kind in kinds:
        if vehicle == "sitl":
            frames.extend(
                _fly_sitl(row, model, ctrl, kind, chunk_seed, options, duration_s)
                for _, row in cases.iterrows()
            )
        else:
            frames.append(_fly_batch(vehicle, cases, model, ctrl, kind, chunk_seed, duration_s))
    return pd.concat(frames, ignore_index=True)


def _plan(cases: pd.DataFrame, duration_s: float) -> FlightPlan:
    target = cases[["target_x", "target_y", "target_z"]].to_numpy()
    return FlightPlan(target=target, takeoff_height_m=TAKEOFF_HEIGHT_M, duration_s=duration_s)


def _env(cases: pd.DataFrame, seed: int, payload_from_takeoff: bool = False) -> Environment:
    return Environment(
        cases["wind_speed_mps"].to_numpy(),
        cases["wind_dir_deg"].to_numpy(),
        cases["gust_intensity"].to_numpy(),
        cases["payload_kg"].to_numpy(),
        np.zeros(len(cases)) if payload_from_takeoff else cases["payload_at_s"].to_numpy(),
        seed=seed,
    )


def _fly_batch(vehicle, cases, model, ctrl, kind, seed, duration_s) -> pd.DataFrame:
    n = len(cases)
    scale = C.model_scale(cases) if kind == "smc" else None
    controller = build_controller(ctrl, kind, n=n, model_scale=scale)
    started = time.perf_counter()
    if vehicle == "builtin":
        from ..vehicles import DEFAULT_PARAMS, BuiltinVehicle

        veh = BuiltinVehicle(
            n=n,
            seed=seed,
            delay_s=DEFAULT_PARAMS.delay_s + cases["delay_s"].to_numpy(),
            accel_limit_mps2=C.accel_limits(cases),
            jerk_limit_mps3=C.jerk_limits(cases),
        )
    else:
        veh = _rotorpy_batch(cases, seed)
    res = fly_batch(veh, controller, _plan(cases, duration_s), _env(cases, seed), record=False)
    wall = (time.perf_counter() - started) / n
    return _rows(cases, model, ctrl, kind, res.metrics, C.accel_limits(cases), wall)


def _rotorpy_batch(cases: pd.DataFrame, seed: int):
    from ..vehicles.delay import DelayedVehicle
    from ..vehicles.rotorpy_batch import RotorPyBatchVehicle

    veh = RotorPyBatchVehicle(n=len(cases), seed=seed)
    if hasattr(veh, "set_shaping"):
        veh.set_shaping(C.accel_limits(cases), C.jerk_limits(cases))
    return DelayedVehicle(veh, cases["delay_s"].to_numpy())


def _fly_sitl(row, model, ctrl, kind, seed, options, duration_s) -> pd.DataFrame:
    from ..vehicles import make_vehicle
    from ..vehicles.delay import DelayedVehicle

    case = row.to_frame().T.reset_index(drop=True)
    case = case.astype({c: float for c in case.columns if c != "case"}).astype({"case": int})
    i = int(row["case"])
    workdir = Path(options.get("workdir", "."))
    folder = workdir / f"case-{i:06d}" / kind
    query = {
        "binary": options.get("binary"),
        "instance": int(options.get("instance", 0)),
        "speedup": options.get("speedup", 5),
        "WPNAV_ACCEL": round(100 * float(row["accel_limit_mps2"]), 1),
        "WPNAV_ACCEL_Z": round(100 * float(row["accel_limit_z_mps2"]), 1),
        "PSC_JERK_XY": round(float(row["jerk_limit_mps3"]), 2),
        "PSC_JERK_Z": round(float(row["jerk_limit_mps3"]), 2),
    }
    name = "sitl?" + "&".join(f"{k}={v}" for k, v in query.items() if v is not None)
    scale = C.model_scale(case) if kind == "smc" else None
    controller = build_controller(ctrl, kind, n=1, model_scale=scale)
    running = workdir / f"running-{i:06d}-{kind}.json"
    started = time.perf_counter()
    stop_watch = threading.Event()
    try:
        inner = make_vehicle(name, n=1, seed=seed, keep_logs=str(folder))
        with DelayedVehicle(inner, float(row["delay_s"])) as veh:
            # The simulator starts inside the flight (after its frame mass is set): a watcher
            # names its pid as soon as it exists, so an interrupted campaign can stop it.
            watcher = threading.Thread(
                target=_note_pid, args=(inner, running, i, stop_watch), daemon=True
            )
            watcher.start()
            res = fly_batch(
                veh, controller, _plan(case, duration_s), _env(case, seed, True), record=False
            )
            limits = C.accel_limits(case)
        failed = None
    except (CotsuavError, OSError, TimeoutError) as exc:
        failed = " ".join(str(exc).split()) or type(exc).__name__
    finally:
        stop_watch.set()
        running.unlink(missing_ok=True)
    wall = time.perf_counter() - started
    if failed is not None:
        return _failed(case, kind, failed, wall)
    return _rows(case, model, ctrl, kind, res.metrics, limits, wall)


def _note_pid(vehicle, running: Path, case: int, stop: threading.Event) -> None:
    """Write ``running`` with the simulator's pid once it has one (until ``stop``)."""
    while not stop.wait(0.05):
        pid = getattr(getattr(vehicle, "process", None), "pid", None)
        if pid is not None:
            running.parent.mkdir(parents=True, exist_ok=True)
            # Atomically: an interrupted campaign (or a test) may read it at any moment.
            write_json(running, {"case": case, "pid": pid})
            if stop.is_set():  # the flight ended while this was being written
                running.unlink(missing_ok=True)
            return


def _rows(cases, model, ctrl, kind, metrics, limits, wall) -> pd.DataFrame:
    gains = section(ctrl, kind)
    start = np.array([0.0, 0.0, TAKEOFF_HEIGHT_M])
    target = cases[["target_x", "target_y", "target_z"]].to_numpy()
    rows = []
    for i, m in enumerate(metrics):
        bound = move_bound(model, gains, target[i] - start, limits[i])
        settle = m["settle_time_s"]
        rows.append(
            {
                "case": int(cases["case"].iloc[i]),
                "controller": kind,
                "status": "ok",
                "reason": None,
                "landed": bool(m["landed"]),
                "settle_time_s": settle,
                "time_optimal_bound_s": bound,
                "settle_to_bound_ratio": None if settle is None else settle / bound,
                **{f"rms_error_{a}_m": m["rms_error_m"][a] for a in AXES},
                **{f"max_command_{a}_mps": m["max_command_mps"][a] for a in AXES},
                "wall_s": wall,
            }
        )
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


def _failed(cases: pd.DataFrame, kind: str, reason: str, wall: float) -> pd.DataFrame:
    rows = [
        {
            "case": int(c),
            "controller": kind,
            "status": "failed",
            "reason": reason,
            "landed": False,
            "wall_s": wall,
        }
        for c in cases["case"]
    ]
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


def failed_rows(cases: pd.DataFrame, kinds: list[str], reason: str) -> pd.DataFrame:
    """Rows for cases whose whole task failed (a worker lost, an unexpected error)."""
    return pd.concat([_failed(cases, k, reason, float("nan")) for k in kinds], ignore_index=True)
