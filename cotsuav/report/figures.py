"""The figures an engineer shows for identification and validation (matplotlib, PNG).

Titles follow the paper's figures: "Spectral analysis", "Magnitude plot",
"Step response - X axis", "Step response - Z axis".
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

from ..dataset import iter_runs  # noqa: E402
from ..fileio import write_atomic  # noqa: E402
from ..identification.parameters import model_magnitude_db  # noqa: E402

AXIS_COLORS = {"x": "tab:blue", "y": "tab:orange", "z": "tab:green"}


def save(fig: plt.Figure, path: str | os.PathLike[str]) -> Path:
    """Save a figure atomically as PNG and close it."""
    out = write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=120))
    plt.close(fig)
    return out


def spectral_analysis(fr: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Output peak frequency against input frequency, per axis (LTI check)."""
    fig, ax = plt.subplots(figsize=(6, 5))
    lim = [fr["omega"].min() * 0.8, fr["omega"].max() * 1.2]
    ax.plot(lim, lim, "k--", lw=1, label="output = input")
    # The axes sit on top of each other when the vehicle is LTI: a marker each that shows
    # through the others.
    marker = {"x": ("o", 9, "none"), "y": ("s", 6, "none"), "z": (".", 5, None)}
    for axis, g in fr.groupby("axis"):
        shape, size, face = marker[axis]
        ax.plot(
            g["omega"],
            g["peak_omega"],
            shape,
            ms=size,
            color=AXIS_COLORS[axis],
            mfc=face if face else AXIS_COLORS[axis],
            label=f"{axis} axis",
        )
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="input frequency (rad/s)",
        ylabel="output peak frequency (rad/s)",
        title="Spectral analysis",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return save(fig, path)


def model_curve(entry: dict, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude (dB) and phase (deg, continuous) of a model-file axis, delay included."""
    if "num" in entry and "den" in entry:
        s = 1j * omega
        g = np.polyval(entry["num"], s) / np.polyval(entry["den"], s)
        ph = np.unwrap(np.angle(g)) - omega * entry.get("delay_s", 0.0)
        return 20 * np.log10(np.abs(g)), np.degrees(ph)
    taus = np.array(entry["time_constants_s"])
    ph = -np.degrees(sum(np.arctan(omega * t) for t in taus) + omega * entry.get("delay_s", 0.0))
    return model_magnitude_db(omega, entry["gain"], taus), ph


def magnitude_plot(fr: pd.DataFrame, model: dict, path: str | os.PathLike[str]) -> Path:
    """Magnitude (dB) and phase per axis, one curve per amplitude, with the fitted model."""
    axes_present = [a for a in ("x", "y", "z") if a in set(fr["axis"])]
    fig, axs = plt.subplots(
        2, len(axes_present), figsize=(4.5 * len(axes_present), 7), squeeze=False, sharex=True
    )
    w_fine = np.geomspace(fr["omega"].min(), fr["omega"].max(), 200)
    for j, axis in enumerate(axes_present):
        g = fr[fr["axis"] == axis]
        for amp, ga in g.groupby("amplitude"):
            axs[0, j].semilogx(ga["omega"], ga["gain_db"], "o-", ms=3, lw=0.8, label=f"{amp:g} m/s")
            axs[1, j].semilogx(ga["omega"], ga["phase_deg"], "o-", ms=3, lw=0.8)
        entry = model["axes"].get(axis)
        if entry:
            mag, ph = model_curve(entry, w_fine)
            axs[0, j].semilogx(w_fine, mag, "k", lw=2, label="model")
            axs[1, j].semilogx(w_fine, ph, "k", lw=2)
            band = entry.get("bode_band_95")
            if band:
                axs[0, j].fill_between(
                    band["omega"], *band["gain_db"], color="k", alpha=0.2, label="95 % (bootstrap)"
                )
                axs[1, j].fill_between(band["omega"], *band["phase_deg"], color="k", alpha=0.2)
            paper = entry.get("paper")
            if paper:
                pm, pp = model_curve({**paper, "delay_s": 0.0}, w_fine)
                axs[0, j].semilogx(w_fine, pm, "k:", lw=1.2, label="paper's steps")
                axs[1, j].semilogx(w_fine, pp, "k:", lw=1.2)
            delay = entry.get("delay_s", 0.0)
            extra = ""
            tau = entry["time_constant_s"]
            if entry.get("structure") == "first_order_dipole":
                tau = entry["fast_time_constant_s"]
                extra = (
                    f", pair b {entry['dipole_pole_s']:.2f} s / a {entry['dipole_zero_s']:.2f} s"
                )
            if entry.get("structure") == "tracking_loop":
                extra = (
                    f", loop kv {entry['velocity_gain_1_s']:.2f} / kp "
                    f"{entry['position_gain_1_s']:.2f} 1/s, T {entry['accel_lag_s']:.3f} s"
                )
            axs[0, j].set_title(
                f"{axis} axis ({entry['structure'].replace('_', ' ')}): K={entry['gain']:.3f}, "
                f"tau={tau:.3f} s\ndelay {delay:.3f} s{extra}"
            )
        axs[0, j].set_ylabel("magnitude (dB)")
        axs[1, j].set_ylabel("phase (deg)")
        axs[1, j].set_xlabel("frequency (rad/s)")
        axs[0, j].legend(fontsize=7)
        for a in axs[:, j]:
            a.grid(True, which="both", alpha=0.3)
            a.xaxis.set_minor_formatter(NullFormatter())  # decades only: minor labels overlap
    fig.suptitle("Magnitude plot")
    fig.tight_layout()
    return save(fig, path)


def step_response(
    df: pd.DataFrame,
    sims: dict[str, np.ndarray],
    axis: str,
    report: dict,
    path: str | os.PathLike[str],
) -> Path:
    """Measured against simulated step responses on one axis."""
    fig, ax = plt.subplots(figsize=(7, 5))
    mapd_by_run = {r["run"]: r["mapd_pct"] for r in report["runs"]}
    for run in iter_runs(df):
        if run.kind != "step" or run.axis != axis or run.run not in sims:
            continue
        (line,) = ax.plot(
            run.t,
            run.vel,
            lw=1,
            alpha=0.8,
            label=f"{run.amplitude:g} m/s exp. (MAPD {mapd_by_run[run.run]:.1f} %)",
        )
        ax.plot(run.t, sims[run.run], "--", color=line.get_color(), lw=1.5)
    ax.plot([], [], "k--", label="model")
    ax.set(xlabel="time (s)", ylabel="velocity (m/s)", title=f"Step response - {axis.upper()} axis")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return save(fig, path)
