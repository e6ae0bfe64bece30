"""The demo: the paper's whole method on the built-in vehicle, with figures and a comparison.

acquire -> identify -> validate, into one output folder::

    OUT/data.parquet  OUT/model.json  OUT/validation.json  OUT/figures/*.png
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

from rich.console import Console

from .report.tables import model_table, paper_comparison, validation_table
from .stages import acquire_stage, identify_stage, validate_stage

ProgressFactory = Callable[[str], AbstractContextManager[Callable[[int, int], None]]]


def run_demo(
    out: str | os.PathLike[str],
    seed: int = 0,
    quick: bool = False,
    console: Console | None = None,
    progress: ProgressFactory | None = None,
) -> dict:
    """Run the demo into ``out``; return the paths and headline numbers."""
    out = Path(out)
    console = console or Console(quiet=True)
    figs = out / "figures"
    bar = progress or (lambda label: nullcontext(None))
    with bar("acquire (built-in vehicle)") as update:
        data = acquire_stage(out / "data.parquet", seed=seed, quick=quick, progress=update)
    model = identify_stage(data, out / "model.json", plots=figs)
    console.print(model_table(model))
    report = validate_stage(out / "model.json", data, out / "validation.json", plots=figs)
    console.print(validation_table(report))
    console.print(paper_comparison(model, report))
    console.print(f"outputs in {out}/ (figures in {figs}/)")
    return {"out": out, "model": model, "validation": report}
