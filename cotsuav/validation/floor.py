"""How low a step run's MAPD can go: the model's own chain fitted to that run alone.

A model scored on a step run it was not fitted on leaves an error that has two parts: the
model's (its structure or its parameters are wrong for this run) and the run's own (noise,
turbulence, an estimator's wander, a vehicle that did not repeat what it did on the other
runs). The **floor** separates them: every parameter of the axis's chain (gain, the linear
part of its structure, dead time, acceleration and jerk limits and the vehicle's authority
where it has them) is fitted by
least squares to the one run, on the responses the MAPD compares (every step from its own
start level, :func:`~.mapd.step_responses`), from the model's values. The floor is the lower
of that fit's MAPD and the model's own (the model is itself a candidate fit, and least squares
does not minimise the MAPD).

What the number says: a MAPD close to its floor leaves nothing for a better model of this
structure to take (the rest is the data's); a MAPD well above it says the model is off for
this run. A floor above a target means no model of that structure meets the target on that
run.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from ..dataset import Run
from ..identification.entry import FIELDS, fit_params, linear_entry, named
from ..identification.fit import MAX_DELAY_S, Fit, bounds, pack, unpack
from ..identification.hammerstein import (
    AUTHORITY,
    AUTHORITY_FIELDS,
    DRAG_KEY,
    LIMIT_FROM_KEY,
)
from ..identification.model_file import bound_fields
from ..identification.step_score import simulate_steps, steps_mapd
from ..mapd import NEAR_ZERO_FRACTION, step_responses

#: Ranges (m/s^2, m/s^3, 1/s) the limits and the authority's drag are fitted in.
ACCEL_RANGE = (0.05, 50.0)
JERK_RANGE = (0.1, 1000.0)
DRAG_RANGE = (0.005, 10.0)
#: Relative tolerance of the fit: the step's error is noise below it.
FIT_TOL = 1e-6


class _Chain:
    """The packed parameter vector of an entry's chain and the entry it stands for."""

    def __init__(self, entry: dict):
        self.entry = entry
        self.known = fit_params(entry)
        if self.known is not None:
            structure, p = self.known
            x, (lo, hi) = pack(structure, p), bounds(structure)
        else:  # a hand-made linear part: its gain and dead time only
            x = np.array([np.log(float(entry["gain"])), float(entry.get("delay_s") or 0.0)])
            lo, hi = [-np.inf, 0.0], [np.inf, MAX_DELAY_S]
        keys = (*_shaper_keys(entry), *AUTHORITY_FIELDS)
        self.limits = [k for k in keys if entry.get(k)]
        ranges = {"jerk_limit_mps3": JERK_RANGE, DRAG_KEY: DRAG_RANGE}
        for key in self.limits:
            x = np.append(x, np.log(float(entry[key])))
            low, high = ranges.get(key, ACCEL_RANGE)
            lo, hi = [*lo, np.log(low)], [*hi, np.log(high)]
        self.lo, self.hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        self.x0 = np.clip(x, self.lo + 1e-9, self.hi - 1e-9)

    def of(self, x: np.ndarray) -> dict:
        """The entry of parameter vector ``x``."""
        out = dict(self.entry)
        n = len(x) - len(self.limits)
        if self.known is not None:
            structure = self.known[0]
            fit = Fit(structure, unpack(structure, x[:n]), 0.0)
            out.update(linear_entry(fit), **named(fit))
        else:
            scale = float(np.exp(x[0])) / float(self.entry["gain"])
            out.update(
                num=[scale * float(c) for c in self.entry["num"]],
                gain=float(np.exp(x[0])),
                delay_s=float(x[1]),
            )
        for key, v in zip(self.limits, x[n:], strict=True):
            out[key] = float(np.exp(v))
        if out.get(LIMIT_FROM_KEY) == AUTHORITY:  # the limit follows the authority fitted
            out.update(bound_fields(out))
        return out


def _shaper_keys(entry: dict) -> tuple[str, ...]:
    """The entry's keys of a command shaper (none where its limit is its authority's)."""
    if entry.get(LIMIT_FROM_KEY) == AUTHORITY:
        return ()
    return ("accel_limit_mps2", "jerk_limit_mps3")


def _run_mapd(entry: dict, run: Run, near_zero: float) -> float:
    return steps_mapd(entry, [run], near_zero)[0][0]


def run_floor(entry: dict, run: Run, near_zero: float = NEAR_ZERO_FRACTION) -> dict:
    """The floor of one step run under an axis entry's chain (module docstring).

    Returns
    -------
    dict
        ``floor_mapd_pct`` (%), and ``floor_fit``: the gain, dead time (s), the structure's
        own fields (:data:`~cotsuav.identification.entry.FIELDS`), limits (m/s^2, m/s^3) and
        authority (m/s^2; its drag, 1/s) of the run's own fit (what the run says it is).
    """
    chain = _Chain(entry)
    # Searched as u = x - x0 + 1: least_squares' relative steps are then about 1e-3 of each
    # parameter's unit from the start on, also for one that starts at 0 (a log gain of 1, no
    # dead time), where a relative step is nothing.
    shift = chain.x0 - 1.0

    def residual(u: np.ndarray) -> np.ndarray:
        # every step from its own start level, as the MAPD takes it, per unit of the run's step
        steps = step_responses(run, *simulate_steps(chain.of(u + shift), [run])[0])
        return np.concatenate([(s - e) / run.amplitude for e, s, _ in steps])

    res = least_squares(
        residual,
        np.ones_like(chain.x0),
        bounds=(chain.lo - shift, chain.hi - shift),
        diff_step=1e-3,
        ftol=FIT_TOL,
        xtol=FIT_TOL,
    )
    own = chain.of(res.x + shift)
    fitted = _run_mapd(own, run, near_zero)
    floor = min(fitted, _run_mapd(entry, run, near_zero))
    keys = ("gain", "delay_s", *FIELDS.get(entry.get("structure"), {}).values())
    keys += ("accel_limit_mps2", "jerk_limit_mps3", *AUTHORITY_FIELDS)
    return {
        "floor_mapd_pct": float(floor),
        "floor_fit": {k: float(own[k]) for k in keys if own.get(k) is not None},
    }
