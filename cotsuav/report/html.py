"""The HTML report: the tables and figures of a run folder on one page (jinja2).

It reads what the stages wrote (``model.json``, ``validation.json``, ``fly/``,
``mission/``, the PNG figures) wherever they are in the folder, so it works on the demo's
output and on any folder a user filled stage by stage. Figures are linked relative to the
report, which is written into the folder.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

from ..errors import ConfigError
from ..fileio import write_atomic
from .tables import accel_cell, authority_cell, shape_cell

IDENTIFICATION_FIGURES = (
    "spectral_analysis.png",
    "magnitude_plot.png",
    "step_response_x.png",
    "step_response_y.png",
    "step_response_z.png",
)


def _load(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None


def _first(folder: Path, *names: str) -> Path | None:
    for name in names:
        hits = sorted(folder.rglob(name))
        if hits:
            return hits[0]
    return None


def _fmt(value: float | None, pattern: str = "%.2f", scale: float = 1.0) -> str:
    return "-" if value is None else pattern % (value * scale)


def collect(folder: str | os.PathLike[str]) -> dict:
    """What the report shows, read from ``folder``; raises if there is nothing to show."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: not a folder")
    model_path = _first(folder, "model.json")
    validation_path = _first(folder, "validation.json")
    mission_path = _first(folder, "mission.json")
    # A campaign folder: summary.json beside campaign.json (cotsuav.stages.campaign).
    campaign_path = next(
        (p for p in sorted(folder.rglob("summary.json")) if (p.parent / "campaign.json").is_file()),
        None,
    )
    # Every flight of the folder, side by side (vehicles and conditions may differ: the
    # built-in vehicle next to an autopilot's), labelled by where it was written.
    flights = {}
    for metrics in sorted(folder.rglob("metrics.json")):
        m = _load(metrics)
        if m is not None and "controller" in m:
            where = metrics.parent.relative_to(folder).as_posix()
            flights[where if where != "." else m["controller"]] = m

    def rel(paths: list[Path]) -> list[str]:
        return [str(p.relative_to(folder)) for p in paths]

    ident = [p for name in IDENTIFICATION_FIGURES for p in sorted(folder.rglob(name))]
    fly_figs = sorted(folder.rglob("comparison.png")) + sorted(folder.rglob("position_error.png"))
    mission_figs = sorted(folder.rglob("wall.png")) + sorted(folder.rglob("timeline.png"))
    campaign_figs = (
        [p for name in ("envelope.png", "settle_ratio.png") for p in [campaign_path.parent / name]]
        if campaign_path
        else []
    )
    ctx = {
        "title": folder.resolve().name,
        "folder": str(folder),
        "model": _load(model_path) if model_path else None,
        "validation": _load(validation_path) if validation_path else None,
        "mission": _load(mission_path) if mission_path else None,
        "flights": dict(
            sorted(
                flights.items(),
                key=lambda kv: (kv[0].rsplit("/", 1)[0], kv[1]["controller"] != "smc"),
            )
        ),
        "identification_figures": rel(ident),
        "flight_figures": rel(fly_figs),
        "mission_figures": rel(mission_figs),
        "campaign": _load(campaign_path) if campaign_path else None,
        "campaign_figures": rel([p for p in campaign_figs if p.is_file()]),
    }
    if not any(ctx[k] for k in ("model", "validation", "mission", "flights", "campaign")):
        raise ConfigError(
            f"{folder}: no model.json, validation.json, metrics.json, mission.json or campaign "
            "summary.json to report on"
        )
    return ctx


def render(ctx: dict) -> str:
    env = Environment(
        loader=PackageLoader("cotsuav.report", "templates"),
        autoescape=select_autoescape(["html"]),
        undefined=StrictUndefined,
    )
    env.globals["fmt"] = _fmt
    env.globals["accel_cell"] = accel_cell
    env.globals["authority_cell"] = authority_cell
    env.globals["shape_cell"] = shape_cell
    return env.get_template("report.html.j2").render(**ctx)


def write_report(folder: str | os.PathLike[str], out: str | os.PathLike[str] | None = None) -> Path:
    """Write the HTML report of ``folder`` (default ``folder/report.html``), atomically."""
    html = render(collect(folder))
    target = Path(out) if out is not None else Path(folder) / "report.html"
    return write_atomic(target, lambda p: p.write_text(html, encoding="utf-8"))
