"""From a model file to controller gains: the documented design rule and the profiles.

Design rule, per axis, for a model ``K / (1 + tau s)`` with an effective loop delay ``d``
(the model's ``phase_delay_estimate_s`` if it has one, else :data:`DEFAULT_DELAY_S`):

* **loop budget** ``G = 0.5 / d`` (1/s): inside the boundary layer the sliding variable decays
  at ``q + k_s/phi``; keeping that below ``0.5/d`` keeps the delay's phase lag under ~30 deg.
* **k_s** from the disturbance the design must reject: a velocity-equivalent disturbance
  ``d_v`` (m/s; wind drift, model error) acts on ``s'`` as ``d_v / tau``, so
  ``k_s = margin * d_v / tau``.
* **lambda** from the wanted approach: on the surface ``e' = -lambda e``, so ``lambda`` sets the
  final approach rate; ``lambda = f_lambda * min(1/tau, G/3)`` (no faster than the vehicle,
  and a third of the loop budget).
* **q** from the profile: ``q = f_q * G``; **phi** so that the layer takes the rest of the
  budget: ``phi = k_s / ((1 - f_q) G)``. Inside the layer ``s' = -G s + d``, so a constant
  disturbance ``|d| < k_s`` leaves ``|s| <= k_s / G`` and a steady position error
  ``|e| <= k_s / (G lambda)``: with the paper's models and the 0.1 s default delay about 7 cm
  on x/y unladen, 12 cm laden, 14 and 24 cm on z. The vehicle's own integrator removes
  constant disturbances in practice; this bound is what the SMC guarantees alone.

Profiles (``f_lambda``, ``f_q``, command-rate bound ``a_max``):

* ``unladen`` -- aggressive: ``f_lambda = 1``, ``f_q = 0.6``, no rate bound;
* ``laden`` -- gentle, so a magnetically held brick is not shaken off: ``f_lambda = 0.6``,
  ``f_q = 0.25``, ``a_max = 1.0 m/s^2`` on x/y and 0.8 m/s^2 on z.

Command saturation defaults: 3 m/s horizontal, 1.5 m/s vertical.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

from ..errors import ModelError

AXES = ("x", "y", "z")
DEFAULT_DELAY_S = 0.1
DEFAULT_U_MAX = {"x": 3.0, "y": 3.0, "z": 1.5}


@dataclass(frozen=True)
class Profile:
    """Shape factors of one named gain set."""

    f_lambda: float
    f_q: float
    a_max: dict[str, float | None] = field(default_factory=dict)


PROFILES = {
    "unladen": Profile(1.0, 0.6, {"x": None, "y": None, "z": None}),
    "laden": Profile(0.6, 0.25, {"x": 1.0, "y": 1.0, "z": 0.8}),
}


@dataclass(frozen=True)
class DesignSpec:
    """What the design must achieve (SI units)."""

    disturbance_mps: float = 0.3
    margin: float = 1.2
    delay_s: float | None = None
    u_max: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_U_MAX))


def dominant_first_order(entry: dict, axis: str = "?") -> tuple[float, float]:
    """``(K, tau)`` of a model-file axis; higher order or delay fall back to the dominant pole."""
    gain, tau = float(entry["gain"]), float(entry["time_constant_s"])
    if entry.get("relative_order", 1) > 1 or len(entry.get("time_constants_s", [tau])) > 1:
        warnings.warn(
            f"axis {axis}: model of relative order {entry.get('relative_order')}; the SMC uses "
            f"its dominant pole K={gain:.3g}, tau={tau:.3g} s",
            stacklevel=2,
        )
    if entry.get("delay_s", 0.0) > 0:
        warnings.warn(
            f"axis {axis}: model delay {entry['delay_s']} s is not in the SMC's model; the "
            "design accounts for it through the loop budget only",
            stacklevel=2,
        )
    return gain, tau


def smc_axis_gains(
    gain: float, tau: float, delay_s: float, profile: Profile, axis: str, spec: DesignSpec
) -> dict[str, float | None]:
    """SMC gains of one axis by the design rule (module docstring)."""
    budget = 0.5 / delay_s
    k_s = spec.margin * spec.disturbance_mps / tau
    lam = profile.f_lambda * min(1.0 / tau, budget / 3.0)
    q = profile.f_q * budget
    phi = k_s / ((1.0 - profile.f_q) * budget)
    return {
        "lambda": lam,
        "k_s": k_s,
        "q": q,
        "phi": phi,
        "u_max": spec.u_max[axis],
        "a_max": profile.a_max.get(axis),
    }


def design_smc(model: dict, spec: DesignSpec | None = None) -> dict:
    """The ``smc`` section of a controller file: every profile, per axis."""
    spec = spec or DesignSpec()
    profiles: dict[str, dict] = {name: {} for name in PROFILES}
    missing = [a for a in AXES if a not in model["axes"]]
    if missing:
        raise ModelError(
            f"{model.get('source', '<model>')}: no model for axis "
            f"{', '.join(missing)}; the position controller needs x, y and z"
        )
    for axis in AXES:
        entry = model["axes"][axis]
        gain, tau = dominant_first_order(entry, axis)
        delay = spec.delay_s
        if delay is None:
            # The loop delay: what the phase says, and at least the model's own delay.
            est = entry.get("phase_delay_estimate_s")
            delay = max(
                DEFAULT_DELAY_S if est is None else float(est), float(entry.get("delay_s", 0.0))
            )
        delay = max(delay, 0.02)
        for name, prof in PROFILES.items():
            profiles[name][axis] = smc_axis_gains(gain, tau, delay, prof, axis, spec)
    return {"default_profile": "unladen", "profiles": profiles}


def model_summary(model: dict) -> dict:
    """The per-axis ``K`` and ``tau`` a controller file records it was designed on."""
    return {
        a: {
            "gain": float(model["axes"][a]["gain"]),
            "time_constant_s": float(model["axes"][a]["time_constant_s"]),
        }
        for a in AXES
    }


def finite_or_inf(value: float | None) -> float:
    return math.inf if value is None else float(value)
