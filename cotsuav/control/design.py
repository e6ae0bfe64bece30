"""From a model file to controller gains: the documented design rule and the profiles.

Design rule, per axis, for a model ``K / (1 + tau s)``. The loop delay ``d`` is the dead time
``delay_s`` the identification fitted on the phase plus :data:`FITTED_DELAY_MARGIN_S` (0.04 s,
the loop's own sampling); for a model without a fitted one, what it says (the paper method's
``phase_delay_estimate_s``, at least its ``delay_s``; :data:`DEFAULT_DELAY_S` if it says
nothing) plus a margin ``delay_margin_s`` (0.1 s) for what it does not; never less than
``min_loop_delay_s`` (0.3 s): what a COTS autopilot's own command shaping (acceleration and jerk
limits, about 0.2 s of dead time on ArduCopter and PX4 SITL) and its telemetry link add to a
model identified elsewhere. ``DesignSpec(delay_s=...)`` sets ``d`` outright.

* **loop budget** ``G = 0.5 / d`` (1/s): inside the boundary layer the sliding variable decays
  at ``q + k_s/phi = G``; keeping that below ``0.5/d`` keeps the delay's phase lag under ~30 deg.
* **k_s** from the disturbance the design must reject: a velocity-equivalent disturbance
  ``d_v`` (m/s; wind drift, model error) acts on ``s'`` as ``d_v / tau``, so
  ``k_s = margin * d_v / tau``.
* **lambda** from the wanted approach: on the surface ``e' = -lambda e``, so ``lambda`` sets the
  final approach rate; ``lambda = f_lambda * min(2/tau, G)`` (the surface's pole no faster
  than the layer's, nor than twice the vehicle's).
* **q** from the profile: ``q = f_q * G``; **phi** so that the layer takes the rest of the
  budget: ``phi = k_s / ((1 - f_q) G)``. Inside the layer ``s' = -G s + d``, so a constant
  disturbance ``|d| < k_s`` leaves ``|s| <= k_s / G`` and a steady position error
  ``|e| <= k_s / (G lambda)``. The vehicle's own integrator removes constant disturbances in
  practice; this bound is what the SMC guarantees alone.
* **a_brake** from the acceleration limit ``a_lim`` (the least of the model's
  ``accel_limit_mps2`` and its authority up and down where it has them,
  :func:`~cotsuav.identification.model_file.accel_bound`, else :data:`DEFAULT_ACCEL_LIMIT`):
  ``a_brake = f_brake * a_lim``. Far from the target the surface brakes at ``a_brake``
  instead of asking for ``lambda |e'|`` (see :mod:`cotsuav.control.smc`), so the reaching law
  never fights the autopilot's own limiter nor asks for thrust the vehicle does not have.
  Where the authority has a drag, the bounds at rest are the least it has when braking, and
  a warning says so where it is all spent below the command saturation ``u_max``
  (:func:`~cotsuav.identification.model_file.top_speed`).

Profiles (``f_lambda``, ``f_q``, ``f_brake``, command-rate bound ``a_max``):

* ``unladen`` -- aggressive: ``f_lambda = 1``, ``f_q = 0.6``, ``f_brake = 0.8``, no rate bound;
* ``laden`` -- gentle, so a magnetically held brick is not shaken off: ``f_lambda = 0.6``,
  ``f_q = 0.25``, ``f_brake = 0.5``, ``a_max = 1.0 m/s^2`` on x/y and 0.8 m/s^2 on z.

Command saturation defaults: 3 m/s horizontal, 1.5 m/s vertical.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import ModelError
from ..identification.model_file import accel_bound, top_speed

AXES = ("x", "y", "z")
DEFAULT_DELAY_S = 0.1
#: Added to the model's own delay for what it does not know (s).
DELAY_MARGIN_S = 0.1
#: Added to a dead time the identification fitted (s): the control loop's own sampling and
#: link (two 50 Hz telemetry periods), the one part of the loop the fit did not see.
FITTED_DELAY_MARGIN_S = 0.04
#: The smallest loop delay a design assumes (s): a COTS autopilot's shaping and link.
MIN_LOOP_DELAY_S = 0.3
DEFAULT_U_MAX = {"x": 3.0, "y": 3.0, "z": 1.5}
#: Acceleration limits (m/s^2) assumed when the model has none: at or below ArduCopter's
#: and PX4's defaults (ArduCopter SITL: 2.5 horizontal, 1.0 vertical measured).
DEFAULT_ACCEL_LIMIT = {"x": 2.0, "y": 2.0, "z": 1.0}


@dataclass(frozen=True)
class Profile:
    """Shape factors of one named gain set."""

    f_lambda: float
    f_q: float
    f_brake: float
    a_max: dict[str, float | None] = field(default_factory=dict)


PROFILES = {
    "unladen": Profile(1.0, 0.6, 0.8, {"x": None, "y": None, "z": None}),
    "laden": Profile(0.6, 0.25, 0.5, {"x": 1.0, "y": 1.0, "z": 0.8}),
}


@dataclass(frozen=True)
class DesignSpec:
    """What the design must achieve (SI units)."""

    disturbance_mps: float = 0.3
    margin: float = 1.2
    #: The loop delay (s) outright; None: from the model (module docstring).
    delay_s: float | None = None
    delay_margin_s: float = DELAY_MARGIN_S
    min_loop_delay_s: float = MIN_LOOP_DELAY_S
    u_max: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_U_MAX))


#: The structures designed on their equivalent first order (the same first moment), and how
#: the warning names them.
EQUIVALENT_FIRST_ORDER = {
    "second_order_zero": lambda e: (
        f"second order with a zero (wn={e['natural_frequency_rad_s']:.3g} rad/s, "
        f"zeta={e['damping']:.3g})"
    ),
    "tracking_loop": lambda e: (
        f"tracking loop (kv={e['velocity_gain_1_s']:.3g}, kp={e['position_gain_1_s']:.3g} "
        f"1/s, T={e['accel_lag_s']:.3g} s)"
    ),
}
#: Share of its end value a unit step reaches in one time constant of a first order.
RISE_SHARE = 1.0 - np.exp(-1.0)


def rise_time_constant(entry: dict, horizon_s: float = 30.0) -> float:
    """The time (s) the linear part's unit step (no delay) takes to reach :data:`RISE_SHARE` of
    its end value: a first order's ``tau``, and the first order of the same rise otherwise."""
    g = control.tf(entry["num"], entry["den"])
    t = np.linspace(0.0, horizon_s, 30001)
    _, y = control.step_response(g, t)
    y = np.maximum.accumulate(np.asarray(y, dtype=float) / float(control.dcgain(g)))
    return float(np.interp(RISE_SHARE, y, t))


def dominant_first_order(entry: dict, axis: str = "?") -> tuple[float, float]:
    """``(K, tau)`` of a model-file axis; higher order or delay fall back to the dominant pole.

    A first order with a slow dipole (``first_order_dipole``) is, in the position loop's band
    (above the dipole's ``1/a``), the first order ``K a / b`` with its fast ``tau``: the
    creep (or the slow overshoot) it adds is a slow disturbance the surface rejects.
    """
    gain, tau = float(entry["gain"]), float(entry["time_constant_s"])
    if entry.get("structure") == "first_order_dipole":
        gain *= float(entry["dipole_zero_s"]) / float(entry["dipole_pole_s"])
        tau = float(entry["fast_time_constant_s"])
    elif entry.get("structure") in EQUIVALENT_FIRST_ORDER:
        # Both lead with their zeros where their poles lag: the first moment can be far
        # shorter than the rise (ArduCopter z, slow tune, second order with a zero: 0.087 s
        # against a 0.4 s rise; flown on ArduCopter SITL, it landed, README). A tracking
        # loop's first moment is its reference lag alone, and a weak position loop's slow
        # pole-zero pair hides the velocity loop's lag from it (ArduCopter SITL z, random
        # tune 107: 0.063 s for a 0.30 s rise): the SMC takes the loop's rise instead.
        same = "same mean delay"
        if entry["structure"] == "tracking_loop":
            tau, same = rise_time_constant(entry), f"same {RISE_SHARE:.0%} rise"
        warnings.warn(
            f"axis {axis}: {EQUIVALENT_FIRST_ORDER[entry['structure']](entry)}; the SMC uses "
            f"its equivalent first order K={gain:.3g}, tau={tau:.3g} s ({same})",
            stacklevel=2,
        )
    elif entry.get("relative_order", 1) > 1 or len(entry.get("time_constants_s", [tau])) > 1:
        warnings.warn(
            f"axis {axis}: model of relative order {entry.get('relative_order')}; the SMC uses "
            f"its dominant pole K={gain:.3g}, tau={tau:.3g} s",
            stacklevel=2,
        )
    return gain, tau


def smc_axis_gains(
    gain: float,
    tau: float,
    delay_s: float,
    profile: Profile,
    axis: str,
    spec: DesignSpec,
    accel_limit: float | None = None,
) -> dict[str, float | None]:
    """SMC gains of one axis by the design rule (module docstring); ``delay_s`` is the loop
    delay ``d`` (s), ``accel_limit`` the vehicle's (m/s^2; None: the default)."""
    budget = 0.5 / delay_s
    k_s = spec.margin * spec.disturbance_mps / tau
    lam = profile.f_lambda * min(2.0 / tau, budget)
    q = profile.f_q * budget
    phi = k_s / ((1.0 - profile.f_q) * budget)
    a_lim = DEFAULT_ACCEL_LIMIT[axis] if accel_limit is None else float(accel_limit)
    return {
        "lambda": lam,
        "k_s": k_s,
        "q": q,
        "phi": phi,
        "u_max": spec.u_max[axis],
        "a_max": profile.a_max.get(axis),
        "a_brake": profile.f_brake * a_lim,
    }


def loop_delay(entry: dict, spec: DesignSpec) -> float:
    """The loop delay ``d`` (s) the design budgets for one model axis (module docstring)."""
    if spec.delay_s is not None:
        return max(float(spec.delay_s), 0.02)
    if entry.get("delay_fitted"):  # a dead time fitted on the phase: known, no margin for it
        return max(float(entry["delay_s"]) + FITTED_DELAY_MARGIN_S, spec.min_loop_delay_s)
    else:
        est = entry.get("phase_delay_estimate_s")
        own = max(DEFAULT_DELAY_S if est is None else float(est), float(entry.get("delay_s", 0.0)))
    return max(own + spec.delay_margin_s, spec.min_loop_delay_s)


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
        delay = loop_delay(entry, spec)
        accel = accel_bound(entry)
        top = top_speed(entry)
        if top is not None and top < spec.u_max[axis]:
            warnings.warn(
                f"{axis}: the model's authority is spent on its drag at {top:.2f} m/s, below "
                f"the command saturation of {spec.u_max[axis]:g} m/s: the vehicle flies no "
                "faster than that, and a far target is reached later than designed",
                stacklevel=2,
            )
        for name, prof in PROFILES.items():
            profiles[name][axis] = smc_axis_gains(gain, tau, delay, prof, axis, spec, accel)
    return {"default_profile": "unladen", "profiles": profiles}


def model_summary(model: dict) -> dict:
    """The per-axis ``K`` and ``tau`` a controller file records it was designed on (what
    :func:`dominant_first_order` gives, the first order the SMC's equivalent control uses)."""
    out = {}
    with warnings.catch_warnings():  # design_smc says it once
        warnings.simplefilter("ignore")
        for a in AXES:
            gain, tau = dominant_first_order(model["axes"][a], a)
            out[a] = {"gain": gain, "time_constant_s": tau}
    return out


def finite_or_inf(value: float | None) -> float:
    return math.inf if value is None else float(value)
