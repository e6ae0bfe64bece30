"""The ``cotsuav`` command line: small verbs over the library (Typer + Rich)."""

from __future__ import annotations

import functools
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
    """Turn user-input errors into one line on stderr and exit status 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except CotsuavError as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            err_console.print("[bold red]interrupted[/]")
            raise typer.Exit(130) from None

    return wrapper


@contextmanager
def progress_bar(label: str) -> Iterator[Callable[[int, int], None]]:
    """A Rich progress bar; yields a ``(done, total)`` callback."""
    with Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("{task.percentage:>3.0f}%"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    ) as bar:
        task = bar.add_task(label, total=1)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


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
    vehicle: str = typer.Option("builtin", help="Vehicle backend: builtin or rotorpy."),
    axes: str = typer.Option("x,y,z", help="Axes to excite, comma separated."),
    seed: int = typer.Option(0, help="Random seed (sensor noise)."),
    quick: bool = typer.Option(False, help="Shortened campaign (fewer, shorter runs)."),
) -> None:
    """Fly the sine-sweep and step campaign and record it in the dataset schema."""
    from .stages import acquire_stage

    with progress_bar("acquire") as update:
        path = acquire_stage(out, vehicle, parse_axes(axes), seed, quick, update)
    console.print(f"wrote {path}")


@app.command("identify")
@friendly
def identify_cmd(
    data: Path = typer.Argument(..., help="Dataset file (.parquet or .csv)."),
    out: Path = typer.Option(..., "--out", help="Model file to write (JSON)."),
    plots: Path | None = typer.Option(None, help="Folder for the figures."),
    settle_s: float | None = typer.Option(None, help="Seconds skipped at each sine run's start."),
    gain_method: str = typer.Option(
        "lowest_frequency", help="lowest_frequency (the paper) or joint (K and tau by LS)."
    ),
) -> None:
    """Identify a per-axis transfer-function model (the paper's framework)."""
    from .report.tables import model_table
    from .stages import identify_stage

    model = identify_stage(data, out, plots, settle_s, gain_method)
    console.print(model_table(model))
    console.print(f"wrote {out}")


@app.command("validate")
@friendly
def validate_cmd(
    model: Path = typer.Argument(..., help="Model file (JSON)."),
    data: Path = typer.Argument(..., help="Dataset file with step runs."),
    out: Path = typer.Option(..., "--out", help="Validation report to write (JSON)."),
    plots: Path | None = typer.Option(None, help="Folder for the figures."),
) -> None:
    """Simulate the model on every step run and score it (MAPD, NRMSE fit)."""
    from .report.tables import validation_table
    from .stages import validate_stage

    report = validate_stage(model, data, out, plots)
    console.print(validation_table(report))
    console.print(f"wrote {out}")


@app.command("demo")
@friendly
def demo_cmd(
    out: Path = typer.Option(Path("cotsuav-demo"), "--out", help="Folder for all outputs."),
    seed: int = typer.Option(0, help="Random seed."),
) -> None:
    """acquire -> identify -> validate on the built-in vehicle; compare with the paper."""
    from .demo import run_demo

    run_demo(out, seed=seed, console=console, progress=progress_bar)


def main() -> None:  # pragma: no cover - console entry point
    app()
