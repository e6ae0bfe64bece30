"""Model validation on step runs: MAPD (the paper's measure) and NRMSE fit."""

from ..mapd import NEAR_ZERO_FRACTION, mapd, nrmse_fit
from .floor import run_floor
from .validate import axis_entry, simulate, validate, validate_runs

__all__ = [
    "NEAR_ZERO_FRACTION",
    "axis_entry",
    "mapd",
    "nrmse_fit",
    "run_floor",
    "simulate",
    "validate",
    "validate_runs",
]
