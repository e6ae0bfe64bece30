"""A fit's parameters under their model-file names, and back (README, "Model file").

:mod:`.fit` names a structure's parameters for its formulas (``tau``, ``wn``, ``zeta``,
``slow``, ``zero``); the model file names them for their reader, with units
(``time_constant_s``, ``natural_frequency_rad_s``, ...). :data:`FIELDS` is the one table
between the two; :func:`named` and :func:`fit_params` read it both ways, and
:func:`linear_entry` gives the fields a simulation of the fit needs.
"""

from __future__ import annotations

from .fit import ALL_STRUCTURES, Fit
from .transfer import denominator, equivalent_time_constant, numerator

#: Model-file field of each structure-specific fit parameter (besides ``gain`` and ``delay``,
#: which every structure has as ``gain`` and ``delay_s``).
FIELDS: dict[str, dict[str, str]] = {
    "first_order": {"tau": "time_constant_s"},
    "second_order": {"wn": "natural_frequency_rad_s", "zeta": "damping"},
    "second_order_zero": {
        "wn": "natural_frequency_rad_s",
        "zeta": "damping",
        "zero": "zero_time_constant_s",
    },
    "tracking_loop": {
        "accel_lag": "accel_lag_s",
        "kv": "velocity_gain_1_s",
        "kp": "position_gain_1_s",
        "lag": "reference_lag_s",
    },
    "first_order_dipole": {
        "tau": "fast_time_constant_s",
        "slow": "dipole_pole_s",
        "zero": "dipole_zero_s",
    },
}
assert set(FIELDS) == set(ALL_STRUCTURES)


def named(fit: Fit) -> dict[str, float]:
    """The parameters of a fit under their model-file names: ``gain``, ``time_constant_s``
    (the equivalent first order's, s), ``delay_s`` (s) and the structure's own fields."""
    p = fit.params
    out = {
        "gain": p["gain"],
        "time_constant_s": equivalent_time_constant(fit.structure, p),
        "delay_s": dead_time(p),
    }
    out.update({field: p[k] for k, field in FIELDS[fit.structure].items()})
    return out


def fit_params(entry: dict) -> tuple[str, dict[str, float]] | None:
    """The structure and its fit parameters (:mod:`.fit` names) of an identified axis entry;
    None for an entry of another structure (a hand-made model)."""
    structure = entry.get("structure")
    if structure not in FIELDS:
        return None
    p = {"gain": float(entry["gain"]), "delay": float(entry.get("delay_s") or 0.0)}
    p.update({k: float(entry[field]) for k, field in FIELDS[structure].items()})
    return structure, p


def linear_entry(fit: Fit, limits: dict | None = None) -> dict:
    """What simulating a fit needs (``num``, ``den``, ``gain``, ``delay_s``), with the
    ``limits`` fields (acceleration, jerk) beside them."""
    p = fit.params
    entry = {
        "num": numerator(fit.structure, p),
        "den": denominator(fit.structure, p),
        "gain": p["gain"],
        "delay_s": dead_time(p),
    }
    return {**entry, **(limits or {})}


def dead_time(p: dict[str, float]) -> float:
    """A fit's dead time (s), never below 0: a bounded search can stop a rounding error short
    of its bound (-4e-10 s, PX4 SIH's z from a log), which a model file may not hold."""
    return max(0.0, float(p["delay"]))
