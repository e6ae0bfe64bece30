"""Flight figures: position error per axis against time with the +-band, per controller."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from .figures import plt, save

STYLE = {"smc": ("tab:blue", "SMC"), "pd": ("tab:red", "PD")}


def comparison_figure(
    trajectories: dict[str, pd.DataFrame], plan, path: str | os.PathLike[str]
) -> Path:
    """The paper's "Comparison of PD and SMC performance" (any subset of controllers)."""
    target = np.asarray(plan.target, float)
    fig, axs = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for kind, tr in trajectories.items():
        color, label = STYLE.get(kind, ("k", kind))
        move = tr[tr["phase"] >= 1]
        for i, axis in enumerate("xyz"):
            axs[i].plot(tr["t"], tr[f"p{axis}"] - target[i], color=color, lw=1, alpha=0.35)
            axs[i].plot(
                move["t"],
                move[f"p{axis}"] - target[i],
                color=color,
                lw=1.2,
                label=label if i == 0 else None,
            )
        takeoff_end = move["t"].iloc[0] if len(move) else None
        if takeoff_end is not None:
            for a in axs:
                a.axvline(takeoff_end, color=color, ls=":", lw=1)
    for i, axis in enumerate("xyz"):
        axs[i].axhspan(
            -plan.band_m,
            plan.band_m,
            color="green",
            alpha=0.15,
            label=f"+-{100 * plan.band_m:.0f} cm" if i == 0 else None,
        )
        axs[i].set_ylabel(f"{axis} error (m)")
        axs[i].set_ylim(-0.5, 0.5)
        axs[i].grid(True, alpha=0.3)
    axs[0].legend(loc="upper right")
    axs[-1].set_xlabel("time (s)  (dotted: end of take-off)")
    fig.suptitle(
        "Comparison of PD and SMC performance"
        if len(trajectories) > 1
        else f"Position error - {', '.join(k.upper() for k in trajectories)}"
    )
    fig.tight_layout()
    return save(fig, path)
