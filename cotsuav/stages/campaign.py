"""The campaign stage: model file (+ controller file) in; results, summary and figures out.

Files in ``OUT``:

* ``campaign.json``: what was asked (vehicle, cases, seed, controllers); a resumed campaign
  must ask the same;
* ``cases.parquet``: the case table (:mod:`cotsuav.campaign.cases`);
* ``parts/part-FIRST-LAST.parquet``: result rows streamed as tasks finish
  (:mod:`cotsuav.campaign.distributed`);
* ``results.parquet``: every result row joined with its case's columns (one row per case and
  controller), written once all tasks are done;
* ``summary.json`` (:mod:`cotsuav.campaign.summary`), ``envelope.png``, ``settle_ratio.png``.
"""

from __future__ import annotations

import os
from contextlib import nullcontext
from pathlib import Path
from urllib.parse import parse_qsl

import pandas as pd

from ..campaign.cases import sample_cases
from ..campaign.distributed import PARTS, run_distributed
from ..campaign.fly import VEHICLES
from ..campaign.summary import summarize
from ..control import read_controller
from ..errors import ConfigError
from ..fileio import read_json, write_atomic, write_json
from ..identification import read_model
from ..identification.model_file import require_all_axes
from .design import design_controller


def campaign_stage(
    model_path: str | os.PathLike[str],
    n_cases: int,
    kinds: list[str],
    out: str | os.PathLike[str],
    controller_file: str | os.PathLike[str] | None = None,
    seed: int = 0,
    vehicle: str = "builtin",
    workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    options: dict | None = None,
    duration_s: float = 60.0,
    chunk: int | None = None,
    progress=None,
) -> dict:
    """Run (or resume) a campaign; write the files of the module docstring into ``out``.

    ``progress`` is a label -> progress-bar context factory (its update takes done, total
    cases). Returns the summary.
    """
    if vehicle not in VEHICLES:
        raise ConfigError(f"--vehicle {vehicle}: a campaign flies {', '.join(VEHICLES)}")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    first = int((options or {}).get("instance_base", 1))
    if vehicle == "sitl" and scheduler is None and not 0 <= first <= first + workers - 1 <= 9:
        raise ConfigError(
            f"--workers {workers} from SITL instance {first}: instances run 0-9 "
            f"(at most {10 - first} workers from instance {first})"
        )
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
    out = Path(out)
    asked = {"vehicle": vehicle, "cases": n_cases, "seed": seed, "controllers": kinds}
    _check_resume(out, asked, resume)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "campaign.json", asked)
    cases = sample_cases(n_cases, seed)
    write_atomic(out / "cases.parquet", lambda p: cases.to_parquet(p, index=False))
    bar = progress or (lambda label: nullcontext(None))
    with bar(f"campaign on {vehicle}") as update:
        rows = run_distributed(
            vehicle,
            cases,
            model,
            ctrl,
            kinds,
            out,
            seed,
            workers,
            scheduler,
            options,
            duration_s,
            chunk,
            update,
        )
    results = cases.merge(rows, on="case", how="inner")
    write_atomic(out / "results.parquet", lambda p: results.to_parquet(p, index=False))
    summary = {**summarize(results), "vehicle": vehicle, "seed": seed}
    write_json(out / "summary.json", summary)
    from ..report.campaign_figures import envelope_figure, ratio_figure

    envelope_figure(summary, out / "envelope.png")
    ratio_figure(results, out / "settle_ratio.png")
    return summary


def _check_resume(out: Path, asked: dict, resume: bool) -> None:
    """A folder with results is resumed only when asked to, and only for the same campaign."""
    has_parts = (out / PARTS).is_dir() and any((out / PARTS).glob("part-*.parquet"))
    if not has_parts:
        return
    if not resume:
        raise ConfigError(
            f"{out}: holds a campaign's results already; --resume to fly its missing cases, "
            "or another --out"
        )
    asked_file = out / "campaign.json"
    before = read_json(asked_file, ConfigError) if asked_file.exists() else {}
    differ = [k for k, v in asked.items() if before.get(k) != v]
    if differ:
        raise ConfigError(
            f"{out}: --resume of a different campaign ({', '.join(differ)} differ from "
            f"campaign.json: {', '.join(f'{k}={before.get(k)}' for k in differ)})"
        )


def parse_campaign_vehicle(name: str) -> tuple[str, dict]:
    """``builtin``, ``rotorpy`` or ``sitl?binary=PATH&speedup=N&instance=FIRST``: the backend
    and its options (``instance`` is the first worker's SITL instance; worker k flies on
    FIRST + k)."""
    kind, _, query = name.partition("?")
    if kind not in VEHICLES:
        raise ConfigError(f"--vehicle {name}: a campaign flies {', '.join(VEHICLES)}")
    options: dict = {}
    allowed = {"binary": str, "speedup": float, "instance": int} if kind == "sitl" else {}
    for key, value in parse_qsl(query, keep_blank_values=True):
        if key not in allowed:
            raise ConfigError(f"--vehicle {name}: unknown option {key!r}")
        try:
            options["instance_base" if key == "instance" else key] = allowed[key](value)
        except ValueError:
            raise ConfigError(f"--vehicle {name}: {key}={value!r} is not a number") from None
    if kind == "sitl":
        from ..vehicles.launcher import find_binary

        options["binary"] = str(
            find_binary(options.get("binary"), "COTSUAV_SITL_BINARY", "arducopter", "binary")
        )
    return kind, options


def read_results(out: str | os.PathLike[str]) -> pd.DataFrame:
    """The joined result rows of a finished campaign folder (``results.parquet``)."""
    return pd.read_parquet(Path(out) / "results.parquet")
