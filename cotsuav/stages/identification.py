"""Each pipeline stage as one function from files to files (the CLI verbs call these).

acquire -> dataset file; identify: dataset -> model JSON (+ figures); validate: model +
dataset -> validation JSON (+ figures).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..dataset import read_dataset, write_dataset
from ..errors import ConfigError
from ..experiments import Campaign, acquire
from ..experiments.runner import Note, Progress, RunStart
from ..fileio import write_json
from ..identification import ModelIdentifier, read_model, write_model
from ..validation import validate


def acquire_stage(
    out: str | os.PathLike[str],
    vehicle: str = "builtin",
    axes: tuple[str, ...] = ("x", "y", "z"),
    seed: int | None = 0,
    quick: bool = False,
    progress: Progress | None = None,
    on_run: RunStart | None = None,
    note: Note | None = None,
) -> Path:
    """Fly the identification campaign and write the dataset (CSV or Parquet by suffix).

    A vehicle that keeps a session (an autopilot) flies :meth:`Campaign.for_autopilot`, the
    others the paper's campaign (``quick``: the shortened versions); ``on_run`` and ``note``
    see :func:`~cotsuav.experiments.acquire`.
    """
    from ..vehicles import keeps_session, log_options

    if keeps_session(vehicle):
        campaign = Campaign.for_autopilot(axes, quick=quick)
    else:
        campaign = Campaign.quick(axes) if quick else Campaign(axes=axes)
    logs = log_options(vehicle, Path(out).parent / "logs")  # the flight's onboard log
    df = acquire(
        campaign, vehicle=vehicle, seed=seed, progress=progress, on_run=on_run, note=note, **logs
    )
    return write_dataset(df, out)


def import_stage(
    log: str | os.PathLike[str],
    out: str | os.PathLike[str],
    frame: str = "enu",
    command: str = "desired",
) -> tuple[Path, int, list[str]]:
    """Import a flight log (ULog, DataFlash, wide CSV) into a dataset file.

    Returns the path written, the number of runs and the notes on what was read / skipped.
    """
    from ..logs import import_log

    result = import_log(log, frame=frame, command=command)
    path = write_dataset(result.frame, out)
    return path, int(result.frame["run"].nunique()), result.notes


def skipped_runs(df) -> dict[str, str]:
    """Run id -> reason, for the runs :func:`read_dataset` set aside."""
    return {str(run): why for run, why in df.attrs.get("skipped_runs", [])}


def identify_stage(
    data: str | os.PathLike[str],
    out: str | os.PathLike[str],
    plots: str | os.PathLike[str] | None = None,
    settle_s: float | None = None,
    gain_method: str = "lowest_frequency",
    method: str = "default",
    strict: bool = False,
) -> dict:
    """Identify a model from a dataset file, write it, and optionally the figures.

    Runs that break the dataset rules are set aside and named in the model's
    ``skipped_runs`` (``strict``: the first one stops it, with its one-line error)."""
    from ..identification.identify import GAIN_METHODS, METHODS

    if method not in METHODS:
        raise ConfigError(f"--method must be one of {', '.join(METHODS)}")
    if gain_method not in GAIN_METHODS:
        raise ConfigError(f"--gain-method must be one of {', '.join(GAIN_METHODS)}")
    df = read_dataset(data, strict=strict)
    kwargs = {} if settle_s is None else {"settle_s": settle_s}
    ident = ModelIdentifier(method=method, gain_method=gain_method, **kwargs).fit(
        df, source=str(data)
    )
    ident.model_["skipped_runs"] = skipped_runs(df)
    write_model(ident.model_, out)
    if plots is not None:
        from ..report import figures

        plots = Path(plots)
        figures.spectral_analysis(ident.frequency_response_, plots / "spectral_analysis.png")
        figures.magnitude_plot(
            ident.frequency_response_, ident.model_, plots / "magnitude_plot.png"
        )
    return ident.model_


def validate_stage(
    model_path: str | os.PathLike[str],
    data: str | os.PathLike[str],
    out: str | os.PathLike[str],
    plots: str | os.PathLike[str] | None = None,
    strict: bool = False,
    floor: bool = False,
) -> dict:
    """Validate a model file on the step runs of a dataset file; write the report JSON
    (bad runs set aside and named in ``skipped_runs`` unless ``strict``; ``floor``: each
    run's MAPD floor too, :mod:`cotsuav.validation.floor`)."""
    model = read_model(model_path)
    df = read_dataset(data, strict=strict)
    report, sims = validate(model, df, source=str(data), floor=floor)
    report["model"] = str(model_path)
    report["skipped_runs"] = skipped_runs(df)
    write_json(out, report)
    if plots is not None:
        from ..report import figures

        plots = Path(plots)
        for axis in sorted({r["axis"] for r in report["runs"]}):
            figures.step_response(df, sims, axis, report, plots / f"step_response_{axis}.png")
    return report
