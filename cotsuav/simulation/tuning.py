"""The PD baseline's heuristic tuning: iterated experiments, no model (paper, Section 3).

What a developer without a model does, done exhaustively: fly a test move with every
candidate ``(k_p, k_d)`` on the nominal vehicle without wind, and keep the pair that settles
into the band soonest -- of the pairs within :data:`SETTLE_TIE_FRACTION` of the soonest, the
gentlest (smallest ``k_p``, then ``k_d``): times that close are no real difference, and lower
gains leave more margin for what the nominal vehicle lacks. Horizontal gains are tuned on an x
move and used for x and y; the vertical gains on a z move.

On a batched backend all candidates of one move fly together in one batch (16 x 8 grid).
Any other backend flies a coarser grid (6 x 4): a simulator of one vehicle per instance
(RotorPy) one process per core, an autopilot simulator cotsuav launches (``sitl``,
``px4-sih``) all candidates in one flight, each from the start point ``reset()`` flies back
to, within :data:`SESSION_DURATION_S` (a candidate not settled by then is no candidate).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from ..control.design import DEFAULT_U_MAX
from ..control.pd import PDController

KP_GRID = tuple(np.geomspace(0.2, 4.0, 16).round(4))
KD_GRID = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0)
COARSE_KP_GRID = tuple(np.geomspace(0.3, 3.0, 6).round(4))
COARSE_KD_GRID = (0.0, 0.2, 0.5, 0.8)
TEST_MOVES = {"x": np.array([5.0, 0.0, 0.0]), "z": np.array([0.0, 0.0, 2.0])}
#: Longest test flight (s) of one candidate on an autopilot simulator.
SESSION_DURATION_S = 20.0


#: Settle times within this fraction of the soonest count as a tie (the gentlest pair wins).
SETTLE_TIE_FRACTION = 0.05


def gentlest_of_the_fastest(settle: np.ndarray) -> int:
    """Index of the first candidate (grid order: ``k_p`` then ``k_d`` ascending) whose settle
    time is within :data:`SETTLE_TIE_FRACTION` of the soonest."""
    fastest = float(np.min(settle))
    return int(np.flatnonzero(settle <= fastest * (1.0 + SETTLE_TIE_FRACTION))[0])


def _settle_times(
    vehicle: str, seed: int, grid: np.ndarray, umax: np.ndarray, target: np.ndarray, plan_kw: dict
) -> np.ndarray:
    """Settle time (s; inf if never) of every ``(kp, kd)`` row of ``grid`` on one batch."""
    from ..vehicles import make_vehicle
    from .fly import FlightPlan, fly_batch

    n = len(grid)
    gains = np.repeat(grid[:, :, None], 3, axis=2)  # same gains on all axes
    ctrl = PDController(gains[:, 0], gains[:, 1], umax, n=n)
    with make_vehicle(vehicle, n=n, seed=seed) as veh:
        res = fly_batch(veh, ctrl, FlightPlan(target=target, **plan_kw), record=False)
    return np.array([m["settle_time_s"] if m["landed"] else np.inf for m in res.metrics])


def _settle_times_session(
    vehicle: str,
    grid: np.ndarray,
    umax: np.ndarray,
    target: np.ndarray,
    plan_kw: dict,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Settle times of every candidate flown one after the other in one flight of a
    session vehicle (each from the start point ``reset()`` returns to)."""
    from ..vehicles import make_vehicle
    from .fly import FlightPlan, fly_batch

    plan = FlightPlan(target=target, **{**plan_kw, "duration_s": SESSION_DURATION_S})
    settle = np.full(len(grid), np.inf)
    with make_vehicle(vehicle, n=1) as veh:
        for i, (kp, kd) in enumerate(grid):
            ctrl = PDController(np.full(3, kp), np.full(3, kd), umax, n=1, dt=veh.dt)
            m = fly_batch(veh, ctrl, plan, record=False).metrics[0]
            settle[i] = m["settle_time_s"] if m["landed"] else np.inf
            if progress is not None:
                progress(i + 1)
    return settle


def tune_pd(
    vehicle: str = "builtin",
    seed: int = 0,
    u_max: dict[str, float] | None = None,
    band_m: float = 0.08,
    hold_s: float = 2.0,
    duration_s: float = 40.0,
    takeoff_height_m: float = 1.5,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """The ``pd`` section of a controller file, with the tuning record.

    ``progress(done, total)`` counts candidate flights.
    """
    from ..experiments.runner import available_cpus
    from ..vehicles import BATCHED, keeps_session

    u_max = u_max or dict(DEFAULT_U_MAX)
    umax = np.array([u_max[a] for a in "xyz"])
    batched = vehicle in BATCHED
    kps, kds = (KP_GRID, KD_GRID) if batched else (COARSE_KP_GRID, COARSE_KD_GRID)
    grid = np.array([(kp, kd) for kp in kps for kd in kds])
    plan_kw = {
        "takeoff_height_m": takeoff_height_m,
        "band_m": band_m,
        "hold_s": hold_s,
        "duration_s": duration_s,
    }
    best: dict[str, dict] = {}
    record: dict[str, dict] = {}
    for axis, move in TEST_MOVES.items():
        target = np.array([0.0, 0.0, takeoff_height_m]) + move
        offset = len(grid) * list(TEST_MOVES).index(axis)
        total = len(grid) * len(TEST_MOVES)
        if batched:
            settle = _settle_times(vehicle, seed, grid, umax, target, plan_kw)
        elif keeps_session(vehicle):

            def step(done: int, offset: int = offset, total: int = total) -> None:
                if progress is not None:
                    progress(offset + done, total)

            settle = _settle_times_session(vehicle, grid, umax, target, plan_kw, step)
        else:
            ctx = multiprocessing.get_context("spawn")
            settle = np.empty(len(grid))
            with ProcessPoolExecutor(workers or available_cpus(), mp_context=ctx) as pool:
                futures = {
                    pool.submit(_settle_times, vehicle, seed, grid[[i]], umax, target, plan_kw): i
                    for i in range(len(grid))
                }
                for done, fut in enumerate(as_completed(futures), start=1):
                    settle[futures[fut]] = fut.result()[0]
                    if progress is not None:
                        progress(offset + done, total)
        if progress is not None:
            progress(offset + len(grid), total)
        i = gentlest_of_the_fastest(settle)
        best[axis] = {"kp": float(grid[i, 0]), "kd": float(grid[i, 1])}
        record[axis] = {
            "test_move_m": move.tolist(),
            "settle_time_s": float(settle[i]),
            "candidates": len(grid),
            "settled_candidates": int(np.isfinite(settle).sum()),
        }
    axes = {a: {**best["z" if a == "z" else "x"], "u_max": float(u_max[a])} for a in "xyz"}
    return {
        "axes": axes,
        "tuning": {
            "method": "grid of iterated experiments on the nominal vehicle, no wind",
            "vehicle": vehicle,
            "kp_grid": list(kps),
            "kd_grid": list(kds),
            "band_m": band_m,
            "hold_s": hold_s,
            "moves": record,
        },
    }
