"""Validate a model on step runs (paper, Section 4.2): simulate, compare, score.

Each axis is simulated whole (:func:`~cotsuav.identification.hammerstein.simulate_axis`:
gain, the acceleration and jerk limits where the model has them, LTI part, dead time) on
every step run's logged command, the runs of one axis in one batch.

**Rule for the MAPD** (:func:`~.mapd.step_mapd`). A step may start from a non-zero velocity, and
a run may hold more than one step (a pulse and its release, out and back), so every step is
taken relative to its own start level, as the paper's steps from rest are: the first from the
run's (the measured ``g_exp`` minus its mean over the :data:`START_WINDOW_S` before the step,
the simulated ``g_sim``, started in steady state at the run's first command ``K u_0``, minus
``K u_0``), a later one from each response's level where it starts (the simulation's value there,
the measurement's as that plus its mean deviation from the simulation over the
``START_WINDOW_S`` before: a response still moving is read where it is). The paper's MAPD is
taken over the samples of every step whose measured change is at least ``near_zero`` times that
step's height (the size of the command's jump): the ratio is meaningless where the response is
near its start level. Until 2026-12-17 the whole run was taken from the run's start level, so a
reversal's response passed through zero halfway, where the ratio explodes whatever the model;
that score is still in the report (``mapd_from_run_start_pct``). The NRMSE fit compares the
responses relative to the run's start level over the whole run.
"""

from __future__ import annotations

from collections.abc import Mapping

import control as ct
import numpy as np
import pandas as pd

from ..dataset import START_WINDOW_S, Run, iter_runs, step_levels  # noqa: F401 (documented here)
from ..errors import DataError, ModelError
from ..identification.hammerstein import (
    AUTHORITY,
    AUTHORITY_FIELDS,
    DRAG_KEY,
    LIMIT_FROM_KEY,
    SHAPER,
    axis_authority,
    axis_drag,
    axis_limits,
    simulate_runs,
)
from ..identification.step_score import simulate_steps
from ..mapd import NEAR_ZERO_FRACTION, mapd, nrmse_fit, step_mapd
from .floor import run_floor

Model = Mapping[str, dict | ct.TransferFunction]


def axis_entry(g: dict | ct.TransferFunction) -> dict:
    """A model-file axis entry for ``g``: an entry as it is, or a transfer function as the
    linear model it is (gain its DC gain, no dead time, no limits)."""
    if isinstance(g, dict):
        return g
    num, den = (np.ravel(c[0][0]).astype(float) for c in (g.num, g.den))
    gain = float(np.real(ct.dcgain(g)))
    if not np.isfinite(gain) or gain == 0:
        raise ModelError(f"transfer function {g} has no finite non-zero DC gain")
    return {"num": list(num), "den": list(den), "gain": gain, "delay_s": 0.0}


def simulate(g: dict | ct.TransferFunction, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Response (m/s) of the axis model ``g`` to the command ``u`` (m/s) at times ``t`` (s),
    from the zero initial state; non-uniform time bases are resampled (see
    :mod:`~cotsuav.identification.hammerstein`)."""
    return simulate_runs(axis_entry(g), [(t, u, 0.0)])[0]


def validate_runs(
    entry: dict, runs: list[Run], near_zero: float = NEAR_ZERO_FRACTION, limits: bool = True
) -> list[dict]:
    """MAPD and NRMSE fit of step runs of one axis; each row's ``sim`` holds the simulated
    velocity (m/s) on the run's measured start level (what is compared)."""
    simulated = simulate_steps(entry if limits else _linear(entry), runs, limits)
    rows = []
    for run, (sim, levels) in zip(runs, simulated, strict=True):
        onset, exp_start, sim_start = levels
        exp_rel, sim_rel = run.vel - exp_start, sim - sim_start
        score, kept = step_mapd(run, sim, levels, near_zero)
        rows.append(
            {
                "run": run.run,
                "axis": run.axis,
                "amplitude": run.amplitude,
                "start_level_mps": exp_start,
                "mapd_pct": score,
                # the rule before 2026-12-17: the whole run from the run's start level
                "mapd_from_run_start_pct": mapd(
                    exp_rel[onset:], sim_rel[onset:], scale=run.amplitude, near_zero=near_zero
                ),
                "nrmse_fit_pct": nrmse_fit(exp_rel, sim_rel),
                "samples": kept,
                "sim": sim_rel + exp_start,
            }
        )
    return rows


def validate(
    models: Model,
    df: pd.DataFrame,
    source: str = "<data>",
    near_zero: float = NEAR_ZERO_FRACTION,
    limits: bool = True,
    floor: bool = False,
) -> tuple[dict, dict[str, np.ndarray]]:
    """Score every step run against its axis model.

    Parameters
    ----------
    models : dict
        A model dict (``{"axes": {...}}``, as :func:`~cotsuav.identification.read_model`
        gives), or a mapping axis -> model-file axis entry or ``control.TransferFunction``.
    df : DataFrame
        Dataset table; its step runs are scored.
    source : str
        Name of the data in error messages and the report.
    near_zero : float
        Near-zero cut of the MAPD, as a fraction of the step height (module docstring).
    limits : bool
        False leaves the models' acceleration and jerk limits and authority out (the linear
        models).
    floor : bool
        Also fit each run's own chain (:mod:`~cotsuav.validation.floor`): per run
        ``floor_mapd_pct`` and ``floor_fit``, per axis ``mean_floor_mapd_pct`` and
        ``max_floor_mapd_pct`` (about 3 s a run).

    Returns
    -------
    report : dict
        ``runs`` (per run), ``axes`` (per axis mean/max MAPD, mean fit and the limits
        simulated), ``overall``.
    sims : dict
        Simulated velocity (m/s) per run id on the run's start level, for plotting.
    """
    axes_in = models["axes"] if "axes" in models and isinstance(models["axes"], dict) else models
    entries = {str(a): axis_entry(g) for a, g in axes_in.items()}
    by_axis: dict[str, list[Run]] = {}
    for run in iter_runs(df):
        if run.kind != "step":
            continue
        if run.axis not in entries:
            raise DataError(f"{source}: run {run.run!r} is on axis {run.axis}, not in the model")
        by_axis.setdefault(run.axis, []).append(run)
    if not by_axis:
        raise DataError(f"{source}: no step runs to validate on")
    rows, sims = [], {}
    for axis, runs in by_axis.items():
        scored = validate_runs(entries[axis], runs, near_zero, limits)
        for run, r in zip(runs, scored, strict=True):
            sims[r["run"]] = r.pop("sim")
            if floor:
                entry = entries[axis] if limits else _linear(entries[axis])
                r.update(run_floor(entry, run, near_zero))
            rows.append(r)
    table = pd.DataFrame(rows)
    axes = {}
    for a, g in table.groupby("axis"):
        accel, jerk = axis_limits(entries[str(a)]) if limits else (None, None)
        source = entries[str(a)].get(LIMIT_FROM_KEY) if limits else None
        if source == AUTHORITY:  # simulated through the authority, not as a shaper
            accel = entries[str(a)].get("accel_limit_mps2")
        elif accel is not None:
            source = SHAPER  # (a file from before accel_limit_from: a shaper's)
        up, down = axis_authority(entries[str(a)]) if limits else (None, None)
        drag = axis_drag(entries[str(a)]) if limits else None
        axes[str(a)] = {
            "mean_mapd_pct": float(g["mapd_pct"].mean()),
            "max_mapd_pct": float(g["mapd_pct"].max()),
            "mean_mapd_from_run_start_pct": float(g["mapd_from_run_start_pct"].mean()),
            "mean_nrmse_fit_pct": float(g["nrmse_fit_pct"].mean()),
            "runs": int(len(g)),
            "accel_limit_mps2": accel,
            LIMIT_FROM_KEY: source,
            "jerk_limit_mps3": jerk,
            "authority_up_mps2": up,
            "authority_down_mps2": down,
            DRAG_KEY: drag,
            "delay_s": float(entries[str(a)].get("delay_s") or 0.0),
        }
        if floor:
            axes[str(a)]["mean_floor_mapd_pct"] = float(g["floor_mapd_pct"].mean())
            axes[str(a)]["max_floor_mapd_pct"] = float(g["floor_mapd_pct"].max())
    report = {
        "schema": "cotsuav.validation/1",
        "source": source,
        "near_zero_fraction": near_zero,
        "limits_simulated": bool(limits),
        "runs": rows,
        "axes": axes,
        "overall": {
            "mean_mapd_pct": float(table["mapd_pct"].mean()),
            "max_mapd_pct": float(table["mapd_pct"].max()),
            "mean_nrmse_fit_pct": float(table["nrmse_fit_pct"].mean()),
        },
    }
    return report, sims


def _linear(entry: dict) -> dict:
    """The entry without its limits and authority (what ``limits=False`` simulates)."""
    drop = ("accel_limit_mps2", "jerk_limit_mps3", LIMIT_FROM_KEY, *AUTHORITY_FIELDS)
    return {k: v for k, v in entry.items() if k not in drop}
