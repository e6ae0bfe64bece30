"""The figures of a robustness campaign: the envelope where the design holds, and the spread
of settle time over its time-optimal bound. Both read the summary (``summary.json``) and the
result rows, never the campaign code."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from .figures import plt, save


def envelope_figure(summary: dict, path: str | os.PathLike[str]) -> Path:
    """Success rate against (dead time, acceleration limit), one panel per controller."""
    kinds = [k for k, s in summary["controllers"].items() if s.get("envelope")]
    width = 5.2 * max(len(kinds), 1)
    fig, axes = plt.subplots(1, max(len(kinds), 1), figsize=(width, 4.2), layout="constrained")
    axes = np.atleast_1d(axes)
    image = None
    for ax, kind in zip(axes, kinds, strict=False):
        env = summary["controllers"][kind]["envelope"]
        d, a = np.asarray(env["delay_edges_s"]), np.asarray(env["accel_edges_mps2"])
        rate = np.array([[np.nan if v is None else v for v in row] for row in env["success_rate"]])
        image = ax.pcolormesh(a, d, 100 * rate, vmin=0, vmax=100, cmap="RdYlGn", shading="flat")
        counts = np.asarray(env["cases"])
        for i in range(len(d) - 1):
            for j in range(len(a) - 1):
                if counts[i, j]:
                    ax.text(
                        (a[j] + a[j + 1]) / 2,
                        (d[i] + d[i + 1]) / 2,
                        f"{100 * rate[i, j]:.0f} %\n{counts[i, j]}",
                        ha="center",
                        va="center",
                        fontsize=7,
                    )
        ax.set_xlabel("acceleration limit (m/s$^2$)")
        ax.set_ylabel("dead time (s)")
        ax.set_title(f"{kind.upper()}: landed (% of cases, count)")
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="landed (%)")
    fig.suptitle(f"Envelope: {summary['cases']} cases")
    return save(fig, path)


def ratio_figure(results: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Distribution of settle time / time-optimal bound per controller (landed cases)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for kind, g in results[results["status"] == "ok"].groupby("controller", sort=False):
        ratio = g.loc[g["landed"].astype(bool), "settle_to_bound_ratio"].astype(float)
        if len(ratio):
            ax.hist(ratio, bins=30, alpha=0.5, label=f"{kind} ({len(ratio)} landed)")
    ax.set_xlabel("settle time / time-optimal bound")
    ax.set_ylabel("cases")
    ax.legend()
    ax.set_title("Settle time over its bound")
    return save(fig, path)
