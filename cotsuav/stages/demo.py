"""The demo: the paper's whole method on the built-in vehicle, with figures and a comparison.

acquire -> identify -> validate -> design -> fly SMC vs PD -> a shortened mission, into one
output folder::

    OUT/data.parquet  OUT/model.json  OUT/validation.json  OUT/figures/*.png
    OUT/controller.json  OUT/fly/{smc,pd}/metrics.json  OUT/fly/comparison.png
    OUT/mission/mission.json  OUT/mission/wall.png  OUT/mission/timeline.png
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

from rich.console import Console

from ..report.html import write_report
from ..report.tables import (
    field_test_comparison,
    flight_table,
    mission_table,
    model_table,
    paper_comparison,
    validation_table,
)
from ..simulation.fly import Environment
from ..vehicles import BATCHED, check_vehicle_name
from .design import design_stage
from .flight import fly_stage
from .identification import acquire_stage, identify_stage, validate_stage
from .mission import mission_stage

#: The field test of the demo: the issue's acceptance case of the paper's Section 6.
FIELD_TEST = {
    "target": (10.0, 5.0, 3.0),
    "wind_speed_mps": 5 / 3.6,
    "wind_dir_deg": 270.0,
    "payload_kg": 2.0,
}
#: Bricks of the demo's shortened mission.
DEMO_MISSION_BRICKS = 4

ProgressFactory = Callable[[str], AbstractContextManager[Callable[[int, int], None]]]


def run_demo(
    out: str | os.PathLike[str],
    seed: int = 0,
    quick: bool | None = None,
    console: Console | None = None,
    progress: ProgressFactory | None = None,
    vehicle: str = "builtin",
) -> dict:
    """Run the demo into ``out`` on ``vehicle``; return the paths and headline numbers.

    ``quick=None`` flies the full campaign on batched backends (seconds) and the shortened
    one on the others (a 6-DOF campaign takes minutes).
    """
    check_vehicle_name(vehicle)
    if quick is None:
        quick = vehicle not in BATCHED
    out = Path(out)
    console = console or Console(quiet=True)
    figs = out / "figures"
    bar = progress or (lambda label: nullcontext(None))
    with bar(f"acquire ({vehicle}{', shortened' if quick else ''})") as update:
        data = acquire_stage(
            out / "data.parquet", vehicle=vehicle, seed=seed, quick=quick, progress=update
        )
    model = identify_stage(data, out / "model.json", plots=figs)
    console.print(model_table(model))
    report = validate_stage(out / "model.json", data, out / "validation.json", plots=figs)
    console.print(validation_table(report))
    console.print(paper_comparison(model, report))
    # The paper's field test: SMC designed on the identified model against the heuristic PD,
    # same seed and conditions (5 km/h wind with gusts, 2 kg payload unknown to the vehicle).
    design_stage(out / "model.json", out / "controller.json", tune_pd_on=vehicle, progress=progress)
    env = Environment(
        FIELD_TEST["wind_speed_mps"],
        FIELD_TEST["wind_dir_deg"],
        1.0,
        FIELD_TEST["payload_kg"],
        0.0,
        seed=seed,
    )
    flights = fly_stage(
        out / "model.json",
        ["smc", "pd"],
        out / "fly",
        FIELD_TEST["target"],
        controller_file=out / "controller.json",
        vehicle=vehicle,
        env=env,
        seed=seed,
        progress=progress,
    )
    console.print(flight_table(flights))
    console.print(field_test_comparison(flights))
    # A shortened brick-wall mission: the first bricks of the wall, in the same wind.
    mission = mission_stage(
        out / "model.json",
        out / "mission",
        controller_file=out / "controller.json",
        vehicle=vehicle,
        bricks=DEMO_MISSION_BRICKS,
        wind_speed_mps=FIELD_TEST["wind_speed_mps"],
        gusts=True,
        seed=seed,
        progress=progress,
    )
    console.print(mission_table(mission))
    report_path = write_report(out)
    console.print(f"outputs in {out}/ (figures in {figs}/, {out / 'fly'}/, {out / 'mission'}/)")
    console.print(f"report: {report_path}")
    return {
        "report": report_path,
        "out": out,
        "model": model,
        "validation": report,
        "flights": flights,
        "mission": mission,
    }
