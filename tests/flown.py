"""The autopilot campaign's commands flown by a known axis model, for the identification tests."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cotsuav.dataset import iter_runs
from cotsuav.experiments import Campaign, acquire
from cotsuav.identification.hammerstein import simulate_axis


def campaign_flown_by(
    truth: dict, axis: str, noise_mps: float, seed: int, every: int = 1
) -> pd.DataFrame:
    """``Campaign.for_autopilot``'s ``axis`` runs with their velocity simulated by the axis
    entry ``truth`` (started in steady state at each run's first command), plus white noise of
    ``noise_mps`` (m/s, seeded), keeping every ``every``-th sample of each run."""
    df = acquire(Campaign.for_autopilot(axes=(axis,)), vehicle="builtin", seed=0)
    if every > 1:
        df = df[df.groupby("run").cumcount() % every == 0].reset_index(drop=True)
    rng = np.random.default_rng(seed)
    for r in iter_runs(df):
        rows = df["run"] == r.run
        y = simulate_axis(truth, r.t, r.cmd, y0=float(truth["gain"]) * r.cmd[0])
        df.loc[rows, "vel"] = y + noise_mps * rng.standard_normal(len(y))
    return df
