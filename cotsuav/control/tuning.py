"""The PD baseline's heuristic tuning: iterated experiments, no model (paper, Section 3).

What a developer without a model does, done exhaustively: fly a test move with every
candidate ``(k_p, k_d)`` on the nominal vehicle without wind, and keep the pair that settles
into the band soonest. Horizontal gains are tuned on an x move and used for x and y; the
vertical gains on a z move. All candidates of one move fly together in one batch.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..vehicles.base import Vehicle
from .design import DEFAULT_U_MAX
from .pd import PDController

KP_GRID = tuple(np.geomspace(0.2, 4.0, 16).round(4))
KD_GRID = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0)
TEST_MOVES = {"x": np.array([5.0, 0.0, 0.0]), "z": np.array([0.0, 0.0, 2.0])}


def tune_pd(
    make_vehicle: Callable[[int], Vehicle],
    u_max: dict[str, float] | None = None,
    band_m: float = 0.08,
    hold_s: float = 2.0,
    duration_s: float = 40.0,
    takeoff_height_m: float = 1.5,
) -> dict:
    """The ``pd`` section of a controller file, with the tuning record.

    ``make_vehicle(n)`` builds ``n`` nominal vehicles (no wind, no payload).
    """
    from ..simulation.fly import FlightPlan, fly_batch

    u_max = u_max or dict(DEFAULT_U_MAX)
    umax = np.array([u_max[a] for a in "xyz"])
    grid = np.array([(kp, kd) for kp in KP_GRID for kd in KD_GRID])
    n = len(grid)
    best: dict[str, dict] = {}
    record: dict[str, dict] = {}
    for axis, move in TEST_MOVES.items():
        gains = np.repeat(grid[:, :, None], 3, axis=2)  # (n, 2, 3): same gains on all axes
        ctrl = PDController(gains[:, 0], gains[:, 1], umax, n=n)
        target = np.array([0.0, 0.0, takeoff_height_m]) + move
        plan = FlightPlan(
            target=target,
            takeoff_height_m=takeoff_height_m,
            band_m=band_m,
            hold_s=hold_s,
            duration_s=duration_s,
        )
        res = fly_batch(make_vehicle(n), ctrl, plan, record=False)
        settle = np.array([m["settle_time_s"] if m["landed"] else np.inf for m in res.metrics])
        i = int(np.argmin(settle))
        best[axis] = {"kp": float(grid[i, 0]), "kd": float(grid[i, 1])}
        record[axis] = {
            "test_move_m": move.tolist(),
            "settle_time_s": float(settle[i]),
            "candidates": n,
            "settled_candidates": int(np.isfinite(settle).sum()),
        }
    axes = {a: {**best["z" if a == "z" else "x"], "u_max": float(u_max[a])} for a in "xyz"}
    return {
        "axes": axes,
        "tuning": {
            "method": "grid of iterated experiments on the nominal vehicle, no wind",
            "kp_grid": list(KP_GRID),
            "kd_grid": list(KD_GRID),
            "band_m": band_m,
            "hold_s": hold_s,
            "moves": record,
        },
    }
