"""Monte-Carlo robustness campaign: many cases, all of one controller stepped together.

Each case draws (seeded, uniform): mean wind speed 0-6 m/s from any direction, gust
intensity 0-2 (``W20`` over the mean wind), a payload of 0-2 kg attached at 0-10 s, a model
error of +-30 % on ``K`` and on ``tau`` per axis (the SMC is designed on the true model but
computes with the wrong one; the PD has no model), and a target 2-20 m away horizontally in
any direction at 1.5-6 m height. Every controller flies the same cases with the same noise
and gusts on the vectorised built-in vehicle.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pandas as pd

from ..control import build_controller, design_controller, read_controller
from ..control.design import AXES
from ..errors import ConfigError
from ..fileio import write_atomic, write_json
from ..identification import read_model
from ..identification.model_file import require_all_axes
from ..vehicles import BuiltinVehicle
from .bounds import min_time_3d
from .fly import Environment, FlightPlan, fly_batch

TAKEOFF_HEIGHT_M = 1.5


def sample_cases(n: int, seed: int = 0) -> pd.DataFrame:
    """The case table: one row per case (see module docstring)."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0, 2 * np.pi, n)
    dist = rng.uniform(2.0, 20.0, n)
    cases = pd.DataFrame(
        {
            "case": np.arange(n),
            "wind_speed_mps": rng.uniform(0.0, 6.0, n),
            "wind_dir_deg": rng.uniform(0.0, 360.0, n),
            "gust_intensity": rng.uniform(0.0, 2.0, n),
            "payload_kg": rng.uniform(0.0, 2.0, n),
            "payload_at_s": rng.uniform(0.0, 10.0, n),
            "target_x": dist * np.cos(heading),
            "target_y": dist * np.sin(heading),
            "target_z": rng.uniform(1.5, 6.0, n),
        }
    )
    for axis in AXES:
        cases[f"k_error_{axis}"] = rng.uniform(0.7, 1.3, n)
        cases[f"tau_error_{axis}"] = rng.uniform(0.7, 1.3, n)
    return cases


def run_campaign(
    model: dict,
    ctrl: dict,
    cases: pd.DataFrame,
    kinds: list[str],
    seed: int = 0,
    duration_s: float = 60.0,
    progress=None,
) -> pd.DataFrame:
    """Fly every case with each controller; one result row per case and controller."""
    n = len(cases)
    target = cases[["target_x", "target_y", "target_z"]].to_numpy()
    scale = np.stack(
        [
            cases[[f"k_error_{a}" for a in AXES]].to_numpy(),
            cases[[f"tau_error_{a}" for a in AXES]].to_numpy(),
        ],
        axis=1,
    )
    env = Environment(
        cases["wind_speed_mps"].to_numpy(),
        cases["wind_dir_deg"].to_numpy(),
        cases["gust_intensity"].to_numpy(),
        cases["payload_kg"].to_numpy(),
        cases["payload_at_s"].to_numpy(),
        seed=seed,
    )
    plan = FlightPlan(target=target, takeoff_height_m=TAKEOFF_HEIGHT_M, duration_s=duration_s)
    gains = np.array([model["axes"][a]["gain"] for a in AXES])
    taus = np.array([model["axes"][a]["time_constant_s"] for a in AXES])
    bar = progress or (lambda label: nullcontext(None))
    frames = []
    for kind in kinds:
        controller = build_controller(ctrl, kind, n=n, model_scale=scale if kind == "smc" else None)
        u_max = controller.u_max[0]
        with bar(f"campaign {kind}") as update:
            res = fly_batch(
                BuiltinVehicle(n=n, seed=seed), controller, plan, env, record=False, progress=update
            )
        start = np.array([0.0, 0.0, TAKEOFF_HEIGHT_M])
        rows = []
        for i, m in enumerate(res.metrics):
            bound = min_time_3d(target[i] - start, gains, taus, u_max)
            settle = m["settle_time_s"]
            rows.append(
                {
                    "controller": kind,
                    "landed": m["landed"],
                    "settle_time_s": settle,
                    "time_optimal_bound_s": bound,
                    "settle_to_bound_ratio": None if settle is None else settle / bound,
                    **{f"rms_error_{a}_m": m["rms_error_m"][a] for a in AXES},
                    **{f"max_command_{a}_mps": m["max_command_mps"][a] for a in AXES},
                }
            )
        frames.append(pd.concat([cases.reset_index(drop=True), pd.DataFrame(rows)], axis=1))
    return pd.concat(frames, ignore_index=True)


def summarize(results: pd.DataFrame) -> dict:
    """Success rate and settle-time percentiles per controller."""
    out = {"cases": int(results["case"].nunique()), "controllers": {}}
    for kind, g in results.groupby("controller", sort=False):
        settle = g.loc[g["landed"], "settle_time_s"].astype(float)
        ratio = g.loc[g["landed"], "settle_to_bound_ratio"].astype(float)

        def pct(s: pd.Series, q: float) -> float | None:
            return float(np.percentile(s, q)) if len(s) else None

        out["controllers"][kind] = {
            "success_rate": float(g["landed"].mean()),
            "settle_time_s": {f"p{q}": pct(settle, q) for q in (50, 90, 99)},
            "settle_to_bound_p50": pct(ratio, 50),
        }
    return out


def campaign_stage(
    model_path: str | os.PathLike[str],
    n_cases: int,
    kinds: list[str],
    out: str | os.PathLike[str],
    controller_file=None,
    seed: int = 0,
    progress=None,
) -> dict:
    """Run a campaign and write ``results.parquet`` and ``summary.json`` into ``out``."""
    model = read_model(model_path)
    require_all_axes(model, model_path)
    ctrl = (
        read_controller(controller_file)
        if controller_file is not None
        else design_controller(model, tune_pd_on="builtin" if "pd" in kinds else None)
    )
    for kind in kinds:
        if kind not in ctrl:
            raise ConfigError(f"{controller_file}: no '{kind}' section")
    results = run_campaign(model, ctrl, sample_cases(n_cases, seed), kinds, seed, progress=progress)
    out = Path(out)
    write_atomic(out / "results.parquet", lambda p: results.to_parquet(p, index=False))
    summary = summarize(results)
    write_json(out / "summary.json", summary)
    return summary
