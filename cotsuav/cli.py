"""The ``cotsuav`` command line: small verbs over the library (Typer + Rich)."""

from __future__ import annotations

import functools
import math
import signal
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from .errors import CotsuavError

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Model-based control of COTS multirotors."
)
console = Console()
err_console = Console(stderr=True)


def friendly(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn user-input errors into one line on stderr and exit status 2, and every warning
    into one ``warning:`` line (no source path, no code line)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _raise_terminated)
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _warning_line
                return fn(*args, **kwargs)
        except CotsuavError as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except Terminated:
            err_console.print("[bold red]terminated[/]")
            raise typer.Exit(143) from None
        except KeyboardInterrupt:
            err_console.print("[bold red]interrupted[/]")
            raise typer.Exit(130) from None
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    return wrapper


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is: its ``finally`` blocks and the launchers'
    ``atexit`` stops then run, so an autopilot the command started stops with it (Python's
    default for SIGTERM is to die at once and leave it running)."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated


def _warning_line(message: Warning | str, *_: object, **__: object) -> None:
    err_console.print(f"[yellow]warning:[/] {message}", highlight=False, soft_wrap=True)


@contextmanager
def progress_bar(label: str) -> Iterator[Callable[..., None]]:
    """A Rich progress bar; yields a ``(done, total, text=None)`` callback (``text``, when
    given, is shown after the label)."""
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    ) as bar:
        task = bar.add_task(label, total=1)

        def update(done: int, total: int, text: str | None = None) -> None:
            described = {} if text is None else {"description": f"{label} {text}"}
            bar.update(task, completed=done, total=total, **described)

        yield update


def check_option(name: str, value: float, minimum: float = 0.0, strict: bool = False) -> None:
    """Refuse a non-finite option value, or one below ``minimum`` (or equal, if ``strict``)."""
    ok = math.isfinite(value) and (value > minimum if strict else value >= minimum)
    if not ok:
        raise CotsuavError(
            f"{name} must be a finite number {'>' if strict else '>='} {minimum:g}, got {value}"
        )


def parse_kinds(controller: str) -> list[str]:
    kinds = [k.strip().lower() for k in controller.split(",") if k.strip()]
    if not kinds or any(k not in ("smc", "pd") for k in kinds) or len(set(kinds)) != len(kinds):
        raise CotsuavError(f"--controller: expected smc, pd or smc,pd, got {controller!r}")
    return kinds


def parse_axes(axes: str) -> tuple[str, ...]:
    out = tuple(a.strip().lower() for a in axes.split(",") if a.strip())
    bad = [a for a in out if a not in ("x", "y", "z")]
    if bad or not out:
        raise CotsuavError(f"--axes: expected a comma list of x, y, z, got {axes!r}")
    return out


@app.command("acquire")
@friendly
def acquire_cmd(
    out: Path = typer.Option(..., "--out", help="Dataset file to write (.parquet or .csv)."),
    vehicle: str = typer.Option(
        "builtin",
        help="Vehicle backend: builtin, rotorpy, sitl[?...], px4-sih[?...] or mavlink:URL.",
    ),
    axes: str = typer.Option("x,y,z", help="Axes to excite, comma separated."),
    seed: int = typer.Option(0, help="Random seed (sensor noise)."),
    quick: bool = typer.Option(False, help="Shortened campaign (fewer, shorter runs)."),
) -> None:
    """Fly the sine-sweep and step campaign and record it in the dataset schema.

    On an autopilot (mavlink:URL) the campaign is sized for it (Campaign.for_autopilot: one
    flight inside the default geofence), every telemetry sample is recorded, and a run with a
    hole is flown again (twice at most), then left out with a note."""
    from .stages import acquire_stage
    from .vehicles import check_vehicle_name

    check_vehicle_name(vehicle)
    check_option("--seed", seed)
    if out.suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise CotsuavError(f"{out}: unknown file type '{out.suffix}' (use .csv or .parquet)")
    axes_t = parse_axes(axes)

    def note(text: str) -> None:
        err_console.print(f"note: {text}", highlight=False, soft_wrap=True)

    with progress_bar("acquire") as update:

        def on_run(i: int, total: int, name: str) -> None:
            update(i, total, f"run {i + 1}/{total} {name}")

        def progress(done: int, total: int) -> None:
            update(done, total)

        path = acquire_stage(out, vehicle, axes_t, seed, quick, progress, on_run, note)
    console.print(f"wrote {path}")


@app.command("import")
@friendly
def import_cmd(
    log: Path = typer.Argument(..., help="Flight log: PX4 .ulg, ArduPilot .bin or wide .csv."),
    out: Path = typer.Option(..., "--out", help="Dataset file to write (.parquet or .csv)."),
    frame: str = typer.Option("enu", help="Frame of a CSV log: enu or ned."),
    command: str = typer.Option(
        "desired",
        help="ArduPilot: desired (the GUIP setpoints; DV*, shaped, if none) or target (TV*).",
    ),
) -> None:
    """Import a flight log: sine, step and pulse runs detected from the command while armed
    and airborne, in the dataset schema (ENU). A truncated or partly corrupt log is imported
    with a note (exit 0); an unreadable one, or a bad option, is one line (exit 2)."""
    from .stages import import_stage

    path, n, notes = import_stage(log, out, frame.lower(), command.lower())
    for note in notes:
        err_console.print(f"note: {note}", highlight=False, soft_wrap=True)
    console.print(f"wrote {path} ({n} runs)")


@app.command("identify")
@friendly
def identify_cmd(
    data: Path = typer.Argument(..., help="Dataset file (.parquet or .csv)."),
    out: Path = typer.Option(..., "--out", help="Model file to write (JSON)."),
    plots: Path | None = typer.Option(None, help="Folder for the figures."),
    settle_s: float | None = typer.Option(None, help="Seconds skipped at each sine run's start."),
    method: str = typer.Option(
        "default",
        help="default (complex fit with delay, LTI gate, limits, intervals) or paper "
        "(the paper's exact steps).",
    ),
    gain_method: str = typer.Option(
        "lowest_frequency",
        help="--method paper only: lowest_frequency (the paper) or joint (K and tau by LS).",
    ),
    strict: bool = typer.Option(
        False, help="Refuse the file at its first bad run (default: set bad runs aside)."
    ),
) -> None:
    """Identify a per-axis model (the paper's framework, or the default beyond it)."""
    from .report.tables import model_table
    from .stages import identify_stage

    if settle_s is not None:
        check_option("--settle-s", settle_s)
    model = identify_stage(data, out, plots, settle_s, gain_method, method.lower(), strict)
    warn_skipped(data, model["skipped_runs"])
    excluded = model.get("excluded_runs") or {}
    if excluded:
        err_console.print(
            f"note: {len(excluded)} sine run(s) kept out of the linear fit (LTI gate, "
            f"limits); reasons in {out} under excluded_runs",
            highlight=False,
            soft_wrap=True,
        )
    console.print(model_table(model))
    console.print(f"wrote {out}")


def warn_skipped(data: Path, skipped: dict[str, str]) -> None:
    """One warning line per run the dataset checks set aside."""
    for run, why in skipped.items():
        err_console.print(
            f"warning: {data}: run {run!r} set aside: {why}", highlight=False, soft_wrap=True
        )


@app.command("validate")
@friendly
def validate_cmd(
    model: Path = typer.Argument(..., help="Model file (JSON)."),
    data: Path = typer.Argument(..., help="Dataset file with step runs."),
    out: Path = typer.Option(..., "--out", help="Validation report to write (JSON)."),
    plots: Path | None = typer.Option(None, help="Folder for the figures."),
    strict: bool = typer.Option(
        False, help="Refuse the file at its first bad run (default: set bad runs aside)."
    ),
    floor: bool = typer.Option(
        False,
        help="Also fit the model's chain to each run alone: how low its MAPD can go "
        "(about 3 s a run).",
    ),
) -> None:
    """Simulate the whole model (limits and dead time too) on every step run; score it."""
    from .report.tables import validation_table
    from .stages import validate_stage

    report = validate_stage(model, data, out, plots, strict, floor)
    warn_skipped(data, report["skipped_runs"])
    console.print(validation_table(report))
    console.print(f"wrote {out}")


@app.command("design")
@friendly
def design_cmd(
    model: Path = typer.Argument(..., help="Model file (JSON)."),
    out: Path = typer.Option(..., "--out", help="Controller file to write (JSON)."),
    tune_pd_on: str = typer.Option(
        "builtin", help="Vehicle to tune the PD baseline on; 'none' to skip."
    ),
) -> None:
    """Design the SMC profiles from a model (and tune the PD baseline)."""
    from .report.tables import controller_table
    from .stages import design_stage

    ctrl = design_stage(model, out, None if tune_pd_on == "none" else tune_pd_on, progress_bar)
    console.print(controller_table(ctrl))
    console.print(f"wrote {out}")


@app.command("fly")
@friendly
def fly_cmd(
    model: Path = typer.Option(..., "--model", help="Model file (JSON)."),
    controller: str = typer.Option("smc", help="smc, pd, or smc,pd to compare."),
    controller_file: Path | None = typer.Option(
        None, help="Controller file; default: designed from the model."
    ),
    profile: str | None = typer.Option(None, help="SMC profile (laden, unladen, ...)."),
    target: str = typer.Option(..., help="Target X,Y,Z (m, ENU)."),
    vehicle: str = typer.Option("builtin", help="Vehicle backend."),
    wind_speed: float = typer.Option(0.0, help="Mean wind speed (m/s)."),
    wind_dir: float = typer.Option(270.0, help="Wind from, deg clockwise from North."),
    gusts: bool = typer.Option(False, help="Add Dryden turbulence."),
    gust_intensity: float = typer.Option(1.0, help="W20 over the mean wind (with --gusts)."),
    payload: float = typer.Option(0.0, help="Payload mass (kg), unknown to the vehicle."),
    payload_at: float = typer.Option(0.0, help="Time the payload is attached (s)."),
    duration: float = typer.Option(60.0, help="Flight time limit (s)."),
    band: float = typer.Option(0.08, help="Landing band (+- m, every axis)."),
    hold: float = typer.Option(5.0, help="Time in the band before landing (s)."),
    takeoff_height: float = typer.Option(1.5, help="Minimum operating height (m)."),
    seed: int = typer.Option(0, help="Random seed (noise, gusts)."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
) -> None:
    """Fly point to point: take off, move to the target, land after holding the band."""
    from .report.tables import flight_table
    from .simulation.fly import Environment
    from .stages.flight import fly_stage, parse_target

    kinds = parse_kinds(controller)
    for name, value in (
        ("--wind-speed", wind_speed),
        ("--payload", payload),
        ("--payload-at", payload_at),
        ("--hold", hold),
        ("--gust-intensity", gust_intensity),
        ("--seed", seed),
    ):
        check_option(name, value)
    for name, value in (
        ("--duration", duration),
        ("--band", band),
        ("--takeoff-height", takeoff_height),
    ):
        check_option(name, value, strict=True)
    check_option("--wind-dir", wind_dir, -math.inf)
    env = Environment(
        wind_speed, wind_dir, gust_intensity if gusts else 0.0, payload, payload_at, seed=seed
    )
    results = fly_stage(
        model,
        kinds,
        out,
        parse_target(target),
        controller_file,
        profile,
        vehicle,
        env,
        duration,
        takeoff_height,
        band,
        hold,
        seed,
        progress_bar,
    )
    console.print(flight_table(results))
    console.print(f"wrote {out}")


@app.command("campaign")
@friendly
def campaign_cmd(
    model: Path = typer.Option(..., "--model", help="Model file (JSON)."),
    cases: int = typer.Option(100, help="Number of Monte-Carlo cases."),
    controller: str = typer.Option("smc,pd", help="Controllers to compare."),
    controller_file: Path | None = typer.Option(None, help="Controller file."),
    vehicle: str = typer.Option(
        "builtin",
        help="builtin, rotorpy or sitl[?binary=PATH&speedup=N&instance=FIRST] "
        "(ArduCopter SITL: binary else $COTSUAV_SITL_BINARY; worker k uses instance FIRST+k).",
    ),
    workers: int = typer.Option(2, help="Local Dask workers (processes of one thread)."),
    scheduler: str | None = typer.Option(
        None, help="Existing Dask scheduler, tcp://HOST:8786 (instead of local workers)."
    ),
    resume: bool = typer.Option(False, help="Fly only the cases --out has no result for."),
    seed: int = typer.Option(0, help="Random seed."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
) -> None:
    """Monte-Carlo robustness campaign, cases as tasks on dask.distributed."""
    from .report.tables import campaign_table
    from .stages import campaign_stage
    from .stages.campaign import parse_campaign_vehicle

    check_option("--cases", cases, 1)
    check_option("--seed", seed)
    kinds = parse_kinds(controller)
    kind, options = parse_campaign_vehicle(vehicle)
    summary = campaign_stage(
        model,
        cases,
        kinds,
        out,
        controller_file,
        seed,
        vehicle=kind,
        workers=workers,
        scheduler=scheduler,
        resume=resume,
        options=options,
        progress=progress_bar,
    )
    console.print(campaign_table(summary))
    console.print(f"wrote {out}")


@app.command("mission")
@friendly
def mission_cmd(
    model: Path = typer.Option(..., "--model", help="Model file (JSON)."),
    controller_file: Path | None = typer.Option(None, help="Controller file (SMC profiles)."),
    vehicle: str = typer.Option("builtin", help="Vehicle backend."),
    scene: Path | None = typer.Option(None, help="Scene file (JSON); default: built-in."),
    pattern: Path | None = typer.Option(None, help="Pattern file; default: built-in."),
    layers: int = typer.Option(1, help="Layers to build (1 or 2)."),
    bricks: int | None = typer.Option(None, help="Stop after this many bricks (shortened)."),
    wind_speed: float = typer.Option(0.0, help="Mean wind speed (m/s)."),
    wind_dir: float = typer.Option(270.0, help="Wind from, deg clockwise from North."),
    gusts: bool = typer.Option(False, help="Add Dryden turbulence."),
    laden_profile: str = typer.Option("laden", help="SMC profile flown with a brick."),
    gate_hold: float = typer.Option(1.0, help="Time within +-8 cm before grip and release (s)."),
    seed: int = typer.Option(0, help="Random seed."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
) -> None:
    """Build the brick wall (MBZIRC 2020 Challenge 2) in simulation."""
    from .report.tables import mission_table
    from .stages import mission_stage

    check_option("--wind-speed", wind_speed)
    check_option("--wind-dir", wind_dir, -math.inf)
    check_option("--gate-hold", gate_hold)
    check_option("--seed", seed)
    report = mission_stage(
        model,
        out,
        controller_file=controller_file,
        vehicle=vehicle,
        scene_file=scene,
        pattern_file=pattern,
        layers=layers,
        bricks=bricks,
        wind_speed_mps=wind_speed,
        wind_dir_deg=wind_dir,
        gusts=gusts,
        laden_profile=laden_profile,
        seed=seed,
        gate_hold_s=gate_hold,
        progress=progress_bar,
    )
    console.print(mission_table(report))
    console.print(f"wrote {out}")


@app.command("report")
@friendly
def report_cmd(
    folder: Path = typer.Argument(..., help="A folder the stages wrote into (e.g. the demo's)."),
    out: Path | None = typer.Option(None, "--out", help="HTML file; default FOLDER/report.html."),
) -> None:
    """One HTML page with the tables and figures an engineer shows, from a run folder."""
    from .report.html import write_report

    console.print(f"wrote {write_report(folder, out)}")


@app.command("demo")
@friendly
def demo_cmd(
    out: Path = typer.Option(Path("cotsuav-demo"), "--out", help="Folder for all outputs."),
    seed: int = typer.Option(0, help="Random seed."),
    vehicle: str = typer.Option("builtin", help="Vehicle backend (builtin, rotorpy)."),
    quick: bool | None = typer.Option(
        None,
        "--quick/--full",
        help="Shortened or full campaign; default: full on builtin, shortened else.",
    ),
) -> None:
    """The whole method on one vehicle: acquire -> identify -> validate -> design -> fly SMC
    vs PD -> a shortened brick-wall mission; compared with the paper."""
    from .stages import run_demo

    check_option("--seed", seed)
    run_demo(out, seed=seed, quick=quick, console=console, progress=progress_bar, vehicle=vehicle)


def main() -> None:  # pragma: no cover - console entry point
    app()
