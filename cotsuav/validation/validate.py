"""Validate a model on step runs (paper, Section 4.2): simulate, compare, score."""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd

from ..dataset import Run, iter_runs, step_onset
from ..errors import DataError
from .mapd import NEAR_ZERO_FRACTION, mapd, nrmse_fit


def simulate(g: ct.TransferFunction, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Response of ``g`` to the logged command ``u`` at times ``t`` (zero initial state).

    Non-uniform time bases are resampled onto a uniform grid and back.
    """
    dts = np.diff(t)
    if np.allclose(dts, dts[0], rtol=1e-6, atol=1e-9):
        return ct.forced_response(g, T=t - t[0], U=u).outputs.ravel()
    grid = np.arange(t[0], t[-1] + 0.5 * dts.min(), dts.min())
    y = ct.forced_response(g, T=grid - grid[0], U=np.interp(grid, t, u)).outputs.ravel()
    return np.interp(t, grid, y)


def validate_run(g: ct.TransferFunction, run: Run, near_zero: float = NEAR_ZERO_FRACTION) -> dict:
    """MAPD and NRMSE fit of one step run; ``sim`` holds the simulated velocity."""
    sim = simulate(g, run.t, run.cmd)
    onset = max(step_onset(run.cmd, run.amplitude), 0)
    exp_part, sim_part = run.vel[onset:], sim[onset:]
    return {
        "run": run.run,
        "axis": run.axis,
        "amplitude": run.amplitude,
        "mapd_pct": mapd(exp_part, sim_part, scale=run.amplitude, near_zero=near_zero),
        "nrmse_fit_pct": nrmse_fit(run.vel, sim),
        "samples": int(np.sum(np.abs(exp_part) >= near_zero * run.amplitude)),
        "sim": sim,
    }


def validate(
    models: dict[str, ct.TransferFunction],
    df: pd.DataFrame,
    source: str = "<data>",
    near_zero: float = NEAR_ZERO_FRACTION,
) -> tuple[dict, dict[str, np.ndarray]]:
    """Score every step run against its axis model.

    Returns
    -------
    report : dict
        ``runs`` (per run), ``axes`` (per axis mean/max MAPD and mean fit), ``overall``.
    sims : dict
        Simulated velocity per run id, for plotting.
    """
    rows, sims = [], {}
    for run in iter_runs(df):
        if run.kind != "step":
            continue
        if run.axis not in models:
            raise DataError(f"{source}: run {run.run!r} is on axis {run.axis}, not in the model")
        r = validate_run(models[run.axis], run, near_zero)
        sims[run.run] = r.pop("sim")
        rows.append(r)
    if not rows:
        raise DataError(f"{source}: no step runs to validate on")
    table = pd.DataFrame(rows)
    axes = {
        str(a): {
            "mean_mapd_pct": float(g["mapd_pct"].mean()),
            "max_mapd_pct": float(g["mapd_pct"].max()),
            "mean_nrmse_fit_pct": float(g["nrmse_fit_pct"].mean()),
            "runs": int(len(g)),
        }
        for a, g in table.groupby("axis")
    }
    report = {
        "schema": "cotsuav.validation/1",
        "source": source,
        "near_zero_fraction": near_zero,
        "runs": rows,
        "axes": axes,
        "overall": {
            "mean_mapd_pct": float(table["mapd_pct"].mean()),
            "max_mapd_pct": float(table["mapd_pct"].max()),
            "mean_nrmse_fit_pct": float(table["nrmse_fit_pct"].mean()),
        },
    }
    return report, sims
