"""Mission figures: the wall as built against the pattern (top view), and the timeline."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.patches import Polygon

from .figures import plt, save

FACE = {"red": "#d62728", "green": "#2ca02c", "blue": "#1f77b4", "orange": "#ff7f0e"}


def _rect(cx: float, cy: float, size: list[float], heading_deg: float) -> np.ndarray:
    h = math.radians(heading_deg)
    a, n = np.array([math.cos(h), math.sin(h)]), np.array([-math.sin(h), math.cos(h)])
    c = np.array([cx, cy])
    hl, hw = size[0] / 2, size[1] / 2
    return np.array(
        [c - a * hl - n * hw, c + a * hl - n * hw, c + a * hl + n * hw, c - a * hl + n * hw]
    )


def wall_figure(report: dict, scene, pattern, layers: int, path: str | os.PathLike[str]) -> Path:
    """Per layer: top view of the pattern's slots (outlines) and the bricks as placed (filled),
    and the placement error of every brick against the +-8 cm band (the top view's scale
    cannot show centimetres)."""
    fig, axs = plt.subplots(
        2 * layers,
        1,
        figsize=(12, 4.6 * layers),
        squeeze=False,
        gridspec_kw={"height_ratios": [1, 1.3] * layers},
    )
    for layer in range(layers):
        ax = axs[2 * layer, 0]
        _errors(axs[2 * layer + 1, 0], [b for b in report["bricks"] if b["layer"] == layer])
        for b in report["bricks"]:
            if b["layer"] != layer:
                continue
            x, y = b["slot_xy_m"]
            size = b["size_m"]  # length along the wall, width (m)
            ax.add_patch(
                Polygon(
                    _rect(x, y, size, scene.wall_heading_deg),
                    fill=False,
                    ec=FACE[b["colour"]],
                    lw=1.2,
                    ls="--",
                )
            )
            if b["outcome"] == "placed":
                e = b["placement_error_m"]
                ax.add_patch(
                    Polygon(
                        _rect(
                            x + e["x"],
                            y + e["y"],
                            size,
                            scene.wall_heading_deg + b["placement_yaw_error_deg"],
                        ),
                        fc=FACE[b["colour"]],
                        ec="k",
                        lw=0.5,
                        alpha=0.8,
                    )
                )
            else:
                ax.text(x, y, "x" if b["dropped"] else "-", ha="center", va="center")
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.margins(0.02, 0.6)
        ax.set(
            xlabel="x East (m)",
            ylabel="y North (m)",
            title=f"Layer {layer + 1}: pattern {pattern[layer]} + OO "
            "(dashed: pattern, filled: as placed; x dropped, - skipped)",
        )
    fig.tight_layout()
    return save(fig, path)


def _errors(ax, bricks: list[dict]) -> None:
    labels = [f"{b['segment']}.{b['index'] + 1}" for b in bricks]
    k = np.arange(len(bricks))
    for comp, dx, color in (("x", -0.2, "tab:gray"), ("y", 0.2, "k")):
        vals = [
            100 * b["placement_error_m"][comp] if b["placement_error_m"] else np.nan for b in bricks
        ]
        ax.bar(k + dx, vals, width=0.4, color=color, label=f"{comp} error")
    for i, b in enumerate(bricks):
        if b["outcome"] != "placed":
            ax.text(
                i,
                0,
                "drop" if b["dropped"] else "skip",
                ha="center",
                va="bottom",
                fontsize=7,
                rotation=90,
            )
    ax.axhspan(-8, 8, color="green", alpha=0.12, label="+-8 cm")
    ax.set_xticks(k, labels, fontsize=7)
    ax.set(ylabel="placement error (cm)", xlabel="slot (segment.index)", ylim=(-10, 10))
    ax.legend(fontsize=7, loc="upper right", ncol=3)
    ax.grid(True, axis="y", alpha=0.3)


def timeline_figure(
    timeline: np.ndarray, phases: tuple[str, ...], path: str | os.PathLike[str]
) -> Path:
    """State, speed and payload against time."""
    fig, axs = plt.subplots(3, 1, figsize=(11, 7), sharex=True)
    t = timeline[:, 0]
    axs[0].step(t, timeline[:, 1], where="post", lw=0.8)
    axs[0].set_yticks(range(len(phases)), phases, fontsize=7)
    axs[0].set_title("Mission timeline")
    axs[1].plot(t, timeline[:, 2], lw=0.8)
    axs[1].set_ylabel("speed (m/s)")
    axs[2].plot(t, timeline[:, 3], lw=1.0, color="tab:brown")
    axs[2].set_ylabel("payload (kg)")
    axs[2].set_xlabel("time (s)")
    for a in axs:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    return save(fig, path)
