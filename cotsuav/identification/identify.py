"""Per-axis identification as one estimator.

>>> ident = ModelIdentifier().fit(df)     # doctest: +SKIP
>>> ident.model_["axes"]["x"]["gain"]     # doctest: +SKIP

``method="paper"`` runs the paper's steps exactly (Section 4.1, :mod:`.paper`). The default
method goes beyond it, for real autopilots:

1. the LTI check is a **gate**: the sine runs that fail it are named and kept out of the fit
   (:func:`.lti.lti_gate`);
2. the structure (first or second order, each with a dead time) is fitted on the **complex**
   response and chosen on runs held out of the fit (:mod:`.fit`); with step runs, which no
   sine fit sees, the steps overrule the order when they prefer the other, or the second
   order with a zero (also fitted on the sines alone), by :data:`.by_steps.STEP_ORDER_GAIN`
   (:mod:`.by_steps`);
3. the acceleration and jerk limits of the autopilot's command shaping are estimated from the
   step runs (:mod:`.limits`); sine runs whose command asks for more than the limits are then
   gated out too and the linear part refitted: the model is a Hammerstein model, limiter then
   linear dynamics and delay; through the limiter the first order and the tracking loop
   (:mod:`.fit`: a position controller feeding its reference's acceleration forward) are
   also refitted led by the steps (:mod:`.steps_led`) and kept where the steps prefer them;
4. 95 % intervals by bootstrap over runs (:mod:`.bootstrap`);
5. x and y share one model when their responses agree where both are well measured
   (:mod:`.sharing`).

The paper's numbers are kept beside the default ones in every axis (``paper``).
"""

from __future__ import annotations

import contextlib
import copy
from dataclasses import replace

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from ..dataset import iter_runs
from ..errors import DataError
from .beside import Beside, can_fork
from .bootstrap import DEFAULT_DRAWS, bootstrap
from .by_steps import structure_by_steps
from .entry import named
from .fit import (
    Fit,
    choose_structure,
    fit_candidates,
    log_h_of,
)
from .frequency_response import DEFAULT_SETTLE_S, frequency_response
from .hammerstein import authority_parts, clear_cache
from .limits import estimate_limits
from .lti import LTIThresholds, lti_check, lti_gate
from .model_file import bound_fields
from .paper import fit_axis_paper
from .shaper_check import shaper_set_aside
from .sharing import compare_xy
from .slow_pair import step_gate
from .transfer import denominator, numerator, time_constants

MIN_FREQUENCIES = 6
METHODS = ("default", "paper")
GAIN_METHODS = ("lowest_frequency", "joint")
#: Frequencies that must remain after the gates for a linear fit.
MIN_GATED_FREQS = 3
#: A sine run is kept out of the linear fit when its shaped reference asks for more than this
#: share of the estimated acceleration or jerk limit (:func:`_limit_gate`).
LIMIT_GATE_FRACTION = 0.9
#: The steps' onsets may set an acceleration limit they do not reach (:mod:`.limits`,
#: "Reached or not"; False: only limits the runs reach).
ONSET_LIMITS = True


class ModelIdentifier:
    """Identify a per-axis model from a dataset table.

    Parameters
    ----------
    method : {"default", "paper"}
        ``default`` (module docstring) or the paper's exact steps.
    settle_s : float
        Seconds skipped at the start of every sine run before analysis (s).
    lti_thresholds : LTIThresholds, optional
        Pass limits of the LTI check and gate.
    share_xy : bool or None
        Force (True/False) or let the data decide (None) whether x and y share a model.
    gain_method : {"lowest_frequency", "joint"}
        Paper method only: the paper's ``K = 10^(M(w_l)/20)``, or ``K`` and ``tau`` together
        by least squares on the magnitude.
    n_bootstrap : int
        Bootstrap draws for the 95 % intervals (0: none).
    limits : bool
        Estimate the command-shaping limits from the step runs (default method).
    seed : int
        Seed of the bootstrap.
    n_jobs : int or None
        Processes for the default method: None fits z in a forked process beside x and y
        where that is safe (:func:`.beside.can_fork`: Linux, two or more cores, no other
        thread in this process), 1 never does. The numbers do not depend on it.

    Attributes
    ----------
    frequency_response_ : DataFrame
        One row per sine run (see :func:`frequency_response`).
    lti_ : dict
        LTI check per axis.
    excluded_runs_ : dict
        Run id -> why it was kept out of the linear fit.
    model_ : dict
        The model file content (see README, "Model file").
    """

    def __init__(
        self,
        method: str = "default",
        settle_s: float = DEFAULT_SETTLE_S,
        lti_thresholds: LTIThresholds | None = None,
        share_xy: bool | None = None,
        gain_method: str = "lowest_frequency",
        n_bootstrap: int = DEFAULT_DRAWS,
        limits: bool = True,
        seed: int = 0,
        n_jobs: int | None = None,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if gain_method not in GAIN_METHODS:
            raise ValueError(f"gain_method must be one of {GAIN_METHODS}, got {gain_method!r}")
        if n_jobs is not None and (not isinstance(n_jobs, int) or n_jobs < 1):
            raise ValueError(f"n_jobs must be None or a positive integer, got {n_jobs!r}")
        self.method = method
        self.settle_s = settle_s
        self.lti_thresholds = lti_thresholds
        self.share_xy = share_xy
        self.gain_method = gain_method
        self.n_bootstrap = n_bootstrap
        self.limits = limits
        self.seed = seed
        self.n_jobs = n_jobs

    def fit(self, df: pd.DataFrame, source: str = "<data>") -> ModelIdentifier:
        clear_cache()
        fr = frequency_response(df, self.settle_s, self._runs(df))
        if fr.empty:
            raise DataError(f"{source}: no sine runs to identify from")
        self.frequency_response_ = fr
        self.lti_ = lti_check(fr, self.lti_thresholds)
        self.excluded_runs_ = lti_gate(fr, self.lti_thresholds) if self.method == "default" else {}
        self._to_bootstrap: dict[str, tuple] = {}
        self._authority: dict[str, dict] = {}  # per fitted group: the vehicle's own bounds
        present = [a for a in ("x", "y", "z") if (fr["axis"] == a).any()]
        # z is fitted from its own runs alone: beside x and y where a fork is safe (the same
        # numbers; x's and y's first errors come first, as in the serial order)
        fork = self.method == "default" and "z" in present and len(present) > 1 and self._fork()
        # one BLAS thread each: two processes on two cores, not four spinning threads
        with threadpool_limits(limits=1, user_api="blas") if fork else contextlib.nullcontext():
            beside = Beside(lambda: self._z_alone(df, fr, source)) if fork else None
            self._fit_axes(df, fr, [a for a in present if not (fork and a == "z")], source, beside)
        return self

    def _fit_axes(
        self,
        df: pd.DataFrame,
        fr: pd.DataFrame,
        present: list[str],
        source: str,
        beside: Beside | None,
    ) -> None:
        """The axes of ``present`` fitted here, z's taken from ``beside`` (if any), and
        ``model_`` written."""
        try:
            axes: dict[str, dict] = {}
            for axis in present:
                self._first_pass(df, fr, axis, source, axes)
            # (no data error can come from here: each axis passed its gates in its first pass)
            shared = self._xy(df, fr, axes, source)
            groups = {("x+y" if shared and a in "xy" else a) for a in axes}
            for name in sorted(groups):
                self._final(df, name, axes)
            if beside is not None:
                entry, excluded, to_bootstrap, authority = beside.result()
                axes["z"] = entry
                self.excluded_runs_.update(excluded)
                self._to_bootstrap["z"], self._authority["z"] = to_bootstrap, authority
        finally:
            if beside is not None:
                beside.cancel()
        axes = {a: axes[a] for a in ("x", "y", "z") if a in axes}  # the file's order
        for entry in axes.values():
            entry.update(bound_fields(entry))
        self.model_ = {
            "schema": "cotsuav.model/2",
            "method": self.method,
            "axes": axes,
            "xy_shared": shared,
            "xy_comparison": self.xy_comparison_,
            "excluded_runs": dict(sorted(self.excluded_runs_.items())),
            "source": source,
            "settle_s": self.settle_s,
            "gain_method": self.gain_method if self.method == "paper" else None,
        }

    def _fork(self) -> bool:
        """Whether to fit z in a forked process (``n_jobs``, :func:`.beside.can_fork`)."""
        return (self.n_jobs is None or self.n_jobs > 1) and can_fork()

    def _first_pass(
        self, df: pd.DataFrame, fr: pd.DataFrame, axis: str, source: str, axes: dict
    ) -> None:
        """The paper's fit and the default one of ``axis`` alone, into ``axes[axis]``."""
        g = fr[fr["axis"] == axis]
        if g["omega"].nunique() < MIN_FREQUENCIES:
            raise DataError(
                f"{source}: axis {axis} has sine runs at {g['omega'].nunique()} "
                f"frequencies; at least {MIN_FREQUENCIES} are needed"
            )
        paper = fit_axis_paper(g, self.gain_method)
        if self.method == "paper":
            axes[axis] = paper
        else:
            # x and y alone are fitted first to decide whether they share, the led first
            # order's limits held (fitting them with it is the costly part of a fit), and
            # fitted again with them where they do not share
            pair = axis in "xy" and {"x", "y"} <= set(fr["axis"])
            axes[axis] = self._fit_default(df, fr, [axis], source, with_limits=not pair)
            axes[axis]["paper"] = _paper_summary(paper)
            axes[axis]["slopes_db_per_decade"] = paper["slopes_db_per_decade"]
        axes[axis]["lti"] = self.lti_[axis]

    def _xy(self, df: pd.DataFrame, fr: pd.DataFrame, axes: dict, source: str) -> bool:
        """Whether x and y share (:mod:`.sharing`, or ``share_xy``); their final fits, alone
        or pooled, into ``axes``."""
        self.xy_comparison_ = None
        if "x" not in axes or "y" not in axes:
            return False
        self.xy_comparison_ = compare_xy(fr, axes, set(self.excluded_runs_))
        shared = (
            self.xy_comparison_["data_say_shared"] if self.share_xy is None else bool(self.share_xy)
        )
        if not shared and self.method == "default":
            for axis in ("x", "y"):
                kept = {k: axes[axis][k] for k in ("paper", "slopes_db_per_decade", "lti")}
                axes[axis] = {**self._fit_default(df, fr, [axis], source), **kept}
        if shared:
            if self.method == "paper":
                pooled = fit_axis_paper(fr[fr["axis"].isin(["x", "y"])], self.gain_method)
            else:
                known = {a: _limit_keys(axes[a]) for a in ("x", "y")}
                pooled = self._fit_default(df, fr, ["x", "y"], source, known)
            for axis in ("x", "y"):
                own = {k: axes[axis][k] for k in ("gain", "time_constant_s", "delay_s")}
                own.update(_limit_keys(axes[axis]))
                keep = {
                    k: axes[axis][k]
                    for k in ("lti", "paper", "slopes_db_per_decade")
                    if k in axes[axis]
                }
                axes[axis] = {**pooled, **keep, "separate_fit": own}
        return shared

    def _final(self, df: pd.DataFrame, name: str, axes: dict) -> None:
        """A final group's limits estimated again on its final linear part, and its 95 %
        intervals (default method), into ``axes``."""
        if self.method != "default":
            return
        # where the vehicle's authority stands in for a shaper none was found for, the limits
        # stay the first estimate's (a jerk limit would hold a lag the first order behind the
        # authority does not have)
        again = self.limits and not self._authority.get(name)
        final = self._limits(df, name, self._to_bootstrap[name][0]) if again else None
        if final is not None:  # (pooled x and y: one entry, the steps of both)
            steps = [r for r in self._runs(df) if r.axis in name.split("+") and r.kind == "step"]
            final.update(shaper_set_aside({**axes[name.split("+")[0]], **final}, steps) or {})
        bs = self._bootstrap(name)  # once per group: x and y share one when pooled
        for axis in name.split("+"):
            if final is not None:
                axes[axis].update(final)
            if bs is not None:
                entry = axes[axis]
                entry["ci95"] = {**entry.get("ci95", {}), **copy.deepcopy(bs["ci95"])}
                entry["bode_band_95"] = copy.deepcopy(bs["band"])
                entry["bootstrap_draws"] = bs["draws"]

    def _z_alone(self, df: pd.DataFrame, fr: pd.DataFrame, source: str) -> tuple:
        """z fitted start to end (in the forked process): its entry and the state it adds."""
        axes: dict[str, dict] = {}
        self._first_pass(df, fr, "z", source, axes)
        self._final(df, "z", axes)
        return axes["z"], self.excluded_runs_, self._to_bootstrap["z"], self._authority["z"]

    def _fit_default(
        self,
        df: pd.DataFrame,
        fr: pd.DataFrame,
        axes: list[str],
        source: str,
        known_limits: dict[str, dict] | None = None,
        with_limits: bool = True,
    ) -> dict:
        """The default method on the pooled sine runs of ``axes`` (module docstring).

        One axis: its limits are estimated here, from the first linear fit, to gate the sine
        runs (:meth:`fit` estimates them again on the final linear part). Pooled axes:
        ``known_limits`` (per axis) gate their sine runs.
        """
        name = "+".join(axes)
        g = self._good(fr, axes, source)
        steps = [r for r in self._runs(df) if r.axis in axes and r.kind == "step"]
        # With step runs, the dipole is the steps' to decide (:mod:`.slow_pair`).
        full = fit_candidates(*_arrays(g), dipole=not steps)
        fit, cv = choose_structure(*_arrays(g), full=full)
        limits = None
        if self.limits and known_limits is None:
            limits = self._limits(df, axes[0], fit)
        for_gate = known_limits or ({axes[0]: limits} if limits else {})
        gated = {}
        for axis, lim in for_gate.items():
            gated.update(_limit_gate(g[g["axis"] == axis], fit.params["gain"], lim))
        if gated and g[~g["run"].astype(str).isin(gated)]["omega"].nunique() >= MIN_GATED_FREQS:
            self.excluded_runs_.update(gated)
            g = self._good(fr, axes, source)
            full = fit_candidates(*_arrays(g), dipole=not steps)
            fit, cv = choose_structure(*_arrays(g), full=full)
        step_errors, authority = None, {}
        if steps:
            shaping = limits or (known_limits or {}).get(axes[0]) or {}
            fit, step_errors, authority = structure_by_steps(
                fit, full, _arrays(g), steps, shaping, with_limits
            )
        entry = axis_entry(fit, cv, g)
        entry.update(authority)
        self._authority[name] = authority
        if step_errors is not None:
            entry["step_error"] = step_errors
            if authority and shaping.get("accel_limit_mps2"):  # the authority in its place
                limits = _shaper_dropped(shaping, step_errors)
        if limits is not None:
            entry.update(limits)
        self._to_bootstrap[name] = (fit, *_arrays(g))
        return entry

    def _good(self, fr: pd.DataFrame, axes: list[str], source: str) -> pd.DataFrame:
        """The sine runs of ``axes`` that passed the gates; enough frequencies or an error."""
        g = fr[fr["axis"].isin(axes) & ~fr["run"].astype(str).isin(self.excluded_runs_)]
        if g["omega"].nunique() < MIN_GATED_FREQS:
            raise DataError(
                f"{source}: axis {'+'.join(axes)}: only {g['omega'].nunique()} frequencies "
                f"pass the LTI check (at least {MIN_GATED_FREQS} needed); see excluded_runs"
            )
        return g

    def _bootstrap(self, name: str) -> dict | None:
        """The 95 % intervals of a final group's fit (only those: it is the costly part)."""
        if self.n_bootstrap <= 0 or name not in self._to_bootstrap:
            return None
        return bootstrap(*self._to_bootstrap[name], draws=self.n_bootstrap, seed=self.seed)

    def _runs(self, df: pd.DataFrame) -> list:
        """The runs of ``df``, split once per table."""
        if getattr(self, "_runs_of", (None,))[0] is not df:
            self._runs_of = (df, list(iter_runs(df)))
        return self._runs_of[1]

    def _limits(self, df: pd.DataFrame, axis: str, fit: Fit) -> dict | None:
        """Acceleration / jerk limits of ``axis`` ("x+y": both, as one) from its step runs and
        its gated sine runs (None: no step run and no gated sine run to learn them from); the
        onsets may set a limit the steps do not reach (:mod:`.limits`)."""
        names = axis.split("+")
        # The estimator takes one axis's runs: pooled runs are all given the first's name.
        runs = [replace(r, axis=names[0]) for r in self._runs(df) if r.axis in names]
        # A step whose level falls short is saturated, not rate limited: not the limiter's.
        steps = step_gate([r for r in runs if r.kind == "step"])[0]
        sines = [r for r in runs if r.kind == "sine" and r.run in self.excluded_runs_]
        if not steps and not sines:
            return None
        # the vehicle's own authority, where fitted, is part of the dynamics the shaper feeds
        # (where this linear part takes one: an earlier pass's may have been on another)
        entry = axis_entry(fit, {}, None)
        if authority_parts(entry["num"], entry["den"]) is not None:
            entry.update(self._authority.get(axis, {}))
        return estimate_limits(steps, entry, sines, rng=self.seed, onsets=ONSET_LIMITS)


def _shaper_dropped(limits: dict, step_errors: dict) -> dict:
    """The limits' entry where the vehicle's own authority explains the steps better than the
    shaper found (:data:`.by_steps.AUTHORITY_OVER_SHAPER`): no limit, the evidence kept."""
    evidence = dict(limits.get("limits_evidence") or {})
    found = limits["accel_limit_mps2"]
    evidence["shaper_found_mps2"] = found
    evidence["note"] = (
        f"a shaper of {found:.3g} m/s^2 was found, but the vehicle's own authority explains "
        f"the steps better (step_error.authority {step_errors['authority']:.3g})"
    )
    cleared = dict.fromkeys(k for k in limits if k.startswith(("accel_limit", "jerk_limit")))
    return {**cleared, "limits_evidence": evidence}


def _limit_keys(entry: dict) -> dict:
    """The limit fields of an entry."""
    prefixes = ("accel_limit", "jerk_limit", "limits_", "authority_")
    return {k: v for k, v in entry.items() if k.startswith(prefixes)}


def _arrays(g: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    omega = g["omega"].to_numpy(dtype=float)
    log_h = log_h_of(g["gain"].to_numpy(), g["phase_deg"].to_numpy())
    weight = np.sqrt(np.clip(g["coherence"].to_numpy(dtype=float), 0.0, 1.0))
    return omega, log_h, weight


def _limit_gate(g: pd.DataFrame, gain: float, limits: dict | None) -> dict[str, str]:
    """Sine runs whose shaped reference asks for more than the estimated limits.

    In its linear range a jerk-limited shaper is a lag of time constant ``a/j``; the reference
    of a sine ``A sin(w t)`` then has the acceleration ``K A w / sqrt(1 + (w a/j)^2)`` and ``w``
    times that as jerk. A run asking for more than :data:`LIMIT_GATE_FRACTION` of either limit
    is not in the limiter's linear range and is kept out of the linear fit.
    """
    out: dict[str, str] = {}
    if not limits:
        return out
    a_lim, j_lim = limits.get("accel_limit_mps2"), limits.get("jerk_limit_mps3")
    lag = a_lim / j_lim if a_lim and j_lim else 0.0
    for row in g.itertuples():
        accel = gain * row.amplitude * row.omega / np.hypot(1.0, row.omega * lag)
        jerk = accel * row.omega
        if a_lim and accel > LIMIT_GATE_FRACTION * a_lim:
            out[str(row.run)] = f"asks {accel:.2g} m/s^2 of an acceleration limit of {a_lim:.2g}"
        elif j_lim and jerk > LIMIT_GATE_FRACTION * j_lim:
            out[str(row.run)] = f"asks {jerk:.2g} m/s^3 of a jerk limit of {j_lim:.2g}"
    return out


def axis_entry(fit: Fit, cv: dict[str, float], g: pd.DataFrame | None) -> dict:
    """The model-file entry of one fitted axis (README, "Model file")."""
    p = fit.params
    names = named(fit)
    entry = {
        "structure": fit.structure,
        "relative_order": len(denominator(fit.structure, p)) - len(numerator(fit.structure, p)),
        "gain": names["gain"],
        "time_constant_s": names["time_constant_s"],
        "time_constants_s": time_constants(fit.structure, p),
        "delay_s": names["delay_s"],
        "delay_fitted": True,
        "num": numerator(fit.structure, p),
        "den": denominator(fit.structure, p),
        "fit_rms_error_log": float(np.sqrt(fit.mse)),
        "held_out_error": {k: float(v) for k, v in cv.items()},
    }
    # The structure's own fields (wn and zeta, the zero, the dipole's pair) as `named` has them.
    entry.update({k: v for k, v in names.items() if k not in entry})
    if g is not None:
        entry["n_sine_runs"] = int(len(g))
        entry["frequencies"] = [
            {"omega": float(w), "runs": int(len(q)), "coherence": float(q["coherence"].mean())}
            for w, q in g.groupby("omega")
        ]
    return entry


def _paper_summary(paper: dict) -> dict:
    keys = ("structure", "gain", "time_constant_s", "time_constants_s", "phase_delay_estimate_s")
    out = {k: paper[k] for k in keys}
    out["slopes_db_per_decade"] = paper["slopes_db_per_decade"]
    out["tau_range_s"] = paper["tau_range_s"]
    return out
