"""Step runs simulated and scored the way ``validate`` scores them.

One place for what validation, its floor and identification's shaper check all do with a
step run: simulate the axis entry's response to the run's command from the run's measured
start level (:func:`~cotsuav.dataset.step_levels`), then take the paper's MAPD of every step
in it (:func:`~cotsuav.mapd.step_mapd`). It sits in identification because identification
uses it and may not import validation.
"""

from __future__ import annotations

import numpy as np

from ..dataset import Run, step_levels
from ..mapd import NEAR_ZERO_FRACTION, step_mapd
from .hammerstein import simulate_runs

#: A step run's onset index, measured start level (m/s) and model start level (m/s).
Levels = tuple[int, float, float]


def simulate_steps(
    entry: dict, runs: list[Run], limits: bool = True
) -> list[tuple[np.ndarray, Levels]]:
    """Each step run's simulated velocity (m/s) under ``entry``, started on the model's start
    level, with the run's levels; ``limits=False`` leaves the entry's limiter out."""
    levels = [step_levels(r, float(entry["gain"])) for r in runs]
    sims = simulate_runs(
        entry, [(r.t, r.cmd, lv[2]) for r, lv in zip(runs, levels, strict=True)], limits=limits
    )
    return list(zip(sims, levels, strict=True))


def steps_mapd(
    entry: dict, runs: list[Run], near_zero: float = NEAR_ZERO_FRACTION, limits: bool = True
) -> list[tuple[float, int]]:
    """Each step run's MAPD (%) under ``entry`` and the number of samples it is taken over."""
    return [
        step_mapd(run, sim, levels, near_zero)
        for run, (sim, levels) in zip(runs, simulate_steps(entry, runs, limits), strict=True)
    ]
