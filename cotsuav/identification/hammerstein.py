"""The whole axis model: gain, the autopilot's command shaping, LTI dynamics, dead time.

A model-file axis entry (README, "Model file") is simulated as the Hammerstein chain

    u --K--> K u --limiter--> r --G(s)/K--> --dead time d--> y

``K`` is the entry's ``gain``; the limiter is :func:`cotsuav.kinematics.shape_step` with the
entry's ``accel_limit_mps2`` (m/s^2) and ``jerk_limit_mps3`` (m/s^3), left out where they
are None or absent, or where the entry says the limit is its authority's
(:data:`LIMIT_FROM_KEY` ``"authority"``), so the limits act in vehicle-velocity units, as an
autopilot's do;
``G(s)`` is ``num / den`` (the linear part including ``K``) and ``d`` is ``delay_s`` (s).

**The limiter's own lag.** With a jerk limit the shaping is not transparent to small signals:
near the target it asks for the acceleration ``(j/a) e`` (:mod:`cotsuav.kinematics`), a
first-order lag of time constant ``a/j`` (0.5 s at ArduCopter's defaults), so a linear model
identified from small sines already contains it. By default (``linear_part``
:data:`SMALL_SIGNAL`) the chain therefore uses ``G(s) (1 + (a/j) s) / K`` after the limiter,
and the whole model's small-signal response stays ``G(s)``; ``linear_part``
:data:`AFTER_LIMITER` says ``num/den`` is already the dynamics after the limiter (a
hand-made or known model). A rate limit alone is transparent to small signals.

**The vehicle's own authority.** A stabilizer can ask no more acceleration than its
actuators give: a heavy vehicle's climb is bound by its thrust, its descent by gravity less
its least thrust. The entry's ``authority_up_mps2`` and ``authority_down_mps2`` (m/s^2, each
None or absent: none that way) clip the rate of change of a first-order linear part's own
state, ``x' = clip((g r - x) / tau, -down, up)``, as a velocity loop saturating its thrust
does: a large step rises as a ramp at the authority and ends on the first order's
exponential. It is a property of the vehicle behind the shaper, so it follows the limiter
and it acts on rising and falling velocity apart (thrust up, gravity down). A first-order
dipole ``g (a s + 1) / ((tau s + 1)(b s + 1))`` takes one too: its lead-lag
``(a s + 1) / (b s + 1)`` (the slower pole ``b``: a velocity integrator's creep) acts on the
reference first, and the bound on its fast first order ``1 / (tau s + 1)``, the thrust's
(the same small-signal response: the parts commute while linear). Any other linear part
takes none (:class:`~cotsuav.errors.ModelError`).

A vehicle whose tilt saturates flies against its drag too: what the tilt gives is spent on
the air at speed, so the entry's ``authority_drag_per_s`` (``c``, 1/s; None or absent: none)
bounds the rate by ``up - c x`` rising and ``down + c x`` falling (``up`` and ``down`` at
rest, where a steady wind's drag already is): a step past the speed where ``up - c x`` is
nought levels there, short of its command, and the reversal after it brakes harder than it
rose (PX4 SIH at ``MPC_TILTMAX_AIR=28`` in 3.3 m/s of wind: its first-order drag ``SIH_KDV``
over its mass).

The LTI part is the exact zero-order-hold discretisation of ``G(s)/K`` on the sample grid,
the dead time a shift by ``d`` (linear interpolation between samples). A run whose time base
is not uniform is simulated on a uniform grid of its median sample period (the command held
from its last sample, as an autopilot holds a setpoint) and read back at its own times.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from scipy.signal import cont2discrete, lfilter, lfilter_zi

from ..errors import ModelError
from ..kinematics import shape_series

#: Relative spread of the sample periods below which a time base counts as uniform.
UNIFORM_RTOL = 1e-6
#: ``linear_part`` values of an axis entry: ``num/den`` is the axis's small-signal response
#: (what sine identification measures, the limiter's own lag included), or the dynamics
#: after the limiter.
SMALL_SIGNAL = "small_signal"
AFTER_LIMITER = "after_limiter"
#: Entry keys of the vehicle's own acceleration authority (m/s^2): velocity rising, falling.
AUTHORITY_KEYS = ("authority_up_mps2", "authority_down_mps2")
#: Entry key of the drag that the authority spends at speed (1/s): rising at most
#: ``up - c v``, falling at most ``down + c v`` (module docstring).
DRAG_KEY = "authority_drag_per_s"
#: Every entry key of the authority: what a model without it leaves out.
AUTHORITY_FIELDS = (*AUTHORITY_KEYS, DRAG_KEY)
#: Entry key naming the part of the model that holds ``accel_limit_mps2``: :data:`SHAPER`
#: (absent or null too: the command is shaped at it) or :data:`AUTHORITY` (no shaper; the
#: limit is the least of the authority at rest, which the chain applies through the
#: authority, so the limiter stays out).
LIMIT_FROM_KEY = "accel_limit_from"
SHAPER = "shaper"
AUTHORITY = "authority"


def _positive_or_none(entry: dict, key: str) -> float | None:
    """``entry[key]`` as a float, None where absent or null; a ModelError for anything but a
    finite positive number."""
    value = entry.get(key)
    ok = value is None or (
        isinstance(value, int | float) and not isinstance(value, bool) and value > 0
    )
    if not ok or (value is not None and not np.isfinite(value)):
        raise ModelError(f"axis entry: {key} must be a positive number or null, got {value!r}")
    return None if value is None else float(value)


def axis_limits(entry: dict) -> tuple[float | None, float | None]:
    """The entry's command-shaping limits, acceleration and jerk (m/s^2, m/s^3); None where
    it has none (an ``accel_limit_mps2`` that the entry says is its authority's,
    :data:`LIMIT_FROM_KEY`, is not a shaper's).

    Raises
    ------
    ModelError
        If a limit is not a positive number, or ``linear_part`` is not a known value.
    """
    out = [_positive_or_none(entry, key) for key in ("accel_limit_mps2", "jerk_limit_mps3")]
    if entry.get("linear_part", SMALL_SIGNAL) not in (SMALL_SIGNAL, AFTER_LIMITER):
        raise ModelError(
            f"axis entry: linear_part must be {SMALL_SIGNAL!r} or {AFTER_LIMITER!r}, "
            f"got {entry.get('linear_part')!r}"
        )
    source = entry.get(LIMIT_FROM_KEY)
    if source not in (None, SHAPER, AUTHORITY):
        raise ModelError(
            f"axis entry: {LIMIT_FROM_KEY} must be {SHAPER!r}, {AUTHORITY!r} or null, "
            f"got {source!r}"
        )
    if source == AUTHORITY:  # the authority's bound, applied by the authority: no shaper
        return None, None
    accel, jerk = out
    return accel, (jerk if accel is not None else None)


def axis_drag(entry: dict) -> float | None:
    """The drag the entry's authority spends at speed (1/s, :data:`DRAG_KEY`); None where it
    has none.

    Raises
    ------
    ModelError
        If it is not a positive number, or the entry has it without an authority.
    """
    drag = _positive_or_none(entry, DRAG_KEY)
    if drag is not None and axis_authority(entry) == (None, None):
        raise ModelError(f"axis entry: {DRAG_KEY} needs an authority (authority_up_mps2 or down)")
    return drag


def axis_authority(entry: dict) -> tuple[float | None, float | None]:
    """The entry's acceleration authority up and down (m/s^2) at rest; None where it has none.

    Raises
    ------
    ModelError
        If a value is not a positive number, or the entry has one and its linear part is not
        a first order (or holds the limiter's lag: a jerk limit, ``linear_part``
        ``small_signal``).
    """
    out = [_positive_or_none(entry, key) for key in AUTHORITY_KEYS]
    if out != [None, None]:
        num = np.asarray(entry["num"], dtype=float)
        if authority_parts(num, np.asarray(entry["den"], dtype=float)) is None:
            raise ModelError(
                "axis entry: an authority (authority_up_mps2, authority_down_mps2) needs a "
                "first-order linear part num = [g], den = [tau, 1], or a first-order dipole "
                "num = g [a, 1], den = [tau b, tau + b, 1] (real poles, a > 0)"
            )
        if shaper_lag(entry, *_limit_arrays(entry)) is not None:
            raise ModelError(
                "axis entry: an authority takes no jerk limit whose lag its linear part "
                "holds (linear_part small_signal)"
            )
    return out[0], out[1]


def authority_parts(
    num: np.ndarray, den: np.ndarray
) -> tuple[float, float, tuple[float, float] | None] | None:
    """The parts an authority acts through (module docstring): the static gain ``g``, the fast
    time constant ``tau`` (s) it bounds, and the dipole's lead-lag ``(a, b)`` (s) before it
    (None for a first order); None where the linear part is neither."""
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    if len(den) == 0 or den[-1] <= 0 or len(num) == 0 or num[-1] == 0:
        return None
    num, den = num / den[-1], den / den[-1]
    if len(num) == 1 and len(den) == 2:
        return (float(num[0]), float(den[0]), None) if den[0] > 0 else None
    if len(num) != 2 or len(den) != 3 or num[0] / num[1] <= 0:
        return None
    disc = den[1] ** 2 - 4 * den[0]  # (tau s + 1)(b s + 1): tau + b, tau b
    if den[0] <= 0 or den[1] <= 0 or disc <= 0:
        return None
    tau, slow = (den[1] - np.sqrt(disc)) / 2, (den[1] + np.sqrt(disc)) / 2
    return float(num[1]), float(tau), (float(num[0] / num[1]), float(slow))


def _limit_arrays(entry: dict) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The entry's limits as :func:`shaper_lag` takes them (one-element arrays or None)."""
    return tuple(None if v is None else np.array([v]) for v in axis_limits(entry))


def uniform_grid(t: np.ndarray) -> tuple[np.ndarray, float, bool]:
    """A uniform grid over ``t`` (s), its period (s), and whether ``t`` already is one."""
    dts = np.diff(t)
    # np.allclose's test, written out: it is called per run per simulation, and is 5x slower
    if np.max(np.abs(dts - dts[0])) <= 1e-9 + UNIFORM_RTOL * abs(dts[0]):
        return t, float((t[-1] - t[0]) / (len(t) - 1)), True
    dt = float(np.median(dts))
    n = int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    return t[0] + dt * np.arange(n), dt, False


def hold(t: np.ndarray, u: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``u`` sampled at ``grid`` with a zero-order hold: the value of its last sample."""
    idx = np.clip(np.searchsorted(t, grid + 1e-12, side="right") - 1, 0, len(t) - 1)
    return u[idx]


def simulate_axis(
    entry: dict,
    t: np.ndarray,
    u: np.ndarray,
    y0: float = 0.0,
    limits: bool = True,
) -> np.ndarray:
    """Velocity (m/s) of the whole axis model for the command ``u`` (m/s) at times ``t`` (s).

    Parameters
    ----------
    entry : dict
        Model-file axis entry: ``num``, ``den``, ``gain``, optionally ``delay_s`` (s),
        ``accel_limit_mps2`` (m/s^2) and ``jerk_limit_mps3`` (m/s^3).
    t : ndarray
        Sample times (s), strictly increasing.
    u : ndarray
        Commanded velocity (m/s) at ``t``, held until the next sample.
    y0 : float
        Velocity (m/s) the model starts at, at rest: in steady state for the command
        ``y0 / K`` held since long before ``t[0]``. 0 is the zero initial state; pass
        ``K * u[0]`` to start in steady state at the first command.
    limits : bool
        False leaves the limiter out (the command's; the vehicle's authority stays: it is
        part of its dynamics).

    Returns
    -------
    ndarray
        Simulated velocity (m/s) at ``t``.
    """
    return simulate_runs(entry, [(t, u, y0)], limits=limits)[0]


def simulate_runs(
    entry: dict,
    runs: Sequence[tuple[np.ndarray, np.ndarray, float]],
    limits: bool = True,
    accel: np.ndarray | None = None,
    jerk: np.ndarray | None = None,
) -> list[np.ndarray]:
    """:func:`simulate_axis` for many ``(t, u, y0)`` runs of one axis at once.

    Runs on the same sample period are stacked and shaped together, so a campaign costs one
    pass of the limiter per period rather than one per run. ``accel`` and ``jerk`` (one value
    per run, m/s^2 and m/s^3, ``inf`` for none) override the entry's limits.
    """
    cache: dict[int, tuple[np.ndarray, float, bool]] = {}  # runs repeated with other limits
    for t, _, _ in runs:
        if id(t) not in cache:
            cache[id(t)] = uniform_grid(np.asarray(t, dtype=float))
    grids = [cache[id(t)] for t, _, _ in runs]
    groups: dict[float, list[int]] = {}
    for i, (_, dt, _) in enumerate(grids):
        key = next((k for k in groups if abs(k - dt) <= UNIFORM_RTOL * dt), dt)
        groups.setdefault(key, []).append(i)
    out: list[np.ndarray] = [np.empty(0)] * len(runs)
    for dt, idx in groups.items():
        length = max(len(grids[i][0]) for i in idx)
        cmd = np.empty((length, len(idx)))
        for col, i in enumerate(idx):
            t, u, _ = runs[i]
            grid = grids[i][0]
            ug = u if grids[i][2] else hold(np.asarray(t, float), np.asarray(u, float), grid)
            cmd[: len(ug), col] = ug
            cmd[len(ug) :, col] = ug[-1]
        y0 = np.array([float(runs[i][2]) for i in idx])
        lim = None
        if accel is not None:
            lim = (accel[idx], None if jerk is None else jerk[idx])
        y = _simulate_grid(entry, cmd, dt, y0, limits, lim)
        for col, i in enumerate(idx):
            grid, _, uniform = grids[i]
            yi = y[: len(grid), col]
            out[i] = yi if uniform else np.interp(runs[i][0], grid, yi)
    return out


def _simulate_grid(
    entry: dict,
    cmd: np.ndarray,
    dt: float,
    y0: np.ndarray,
    limits: bool,
    override: tuple[np.ndarray, np.ndarray | None] | None,
) -> np.ndarray:
    """The chain on a uniform grid: ``cmd`` (T, n) in, velocity (T, n) out."""
    gain = float(entry["gain"])
    target = gain * cmd
    accel, jerk = axis_limits(entry)
    if override is not None:
        a_arr, j_arr = override
    elif limits and accel is not None:
        a_arr = np.full(cmd.shape[1], accel)
        j_arr = None if jerk is None else np.full(cmd.shape[1], jerk)
    else:
        a_arr = j_arr = None
    ref = target if a_arr is None else shape_series(target, dt, a_arr, j_arr, ref0=y0)
    num = np.asarray(entry["num"], dtype=float) / gain
    den = np.asarray(entry["den"], dtype=float)
    up, down = axis_authority(entry)
    drag = axis_drag(entry)  # (checked here: a drag without an authority is refused)
    lag = shaper_lag(entry, a_arr, j_arr)
    if up is not None or down is not None:
        if lag is not None:  # limits given per run (a limit fit's candidates) with a jerk
            raise ModelError("an authority takes no jerk limit whose lag its linear part holds")
        g, tau, lead_lag = authority_parts(num, den)
        if lead_lag is not None:  # the integrator's creep first, the thrust's bound last
            ref = _lti(np.array([lead_lag[0], 1.0]), np.array([lead_lag[1], 1.0]), dt, ref, y0)
        first = (np.array([g]), np.array([tau, 1.0]))
        y = _saturated_first_order(*first, dt, ref, y0, up, down, drag)
        return _delay(y, float(entry.get("delay_s") or 0.0) / dt, y0)
    y = _lti(num, den, dt, ref, y0)
    if lag is not None:  # G (1 + lag s): the shaper's own small-signal lag divided out
        if len(np.trim_zeros(num, "f")) >= len(np.trim_zeros(den, "f")):
            raise ModelError("the limiter's lag cannot be divided out of a biproper linear part")
        y = y + lag[None, :] * _lti(np.polymul(num, [1.0, 0.0]), den, dt, ref, y0)
    return _delay(y, float(entry.get("delay_s") or 0.0) / dt, y0)


def shaper_lag(entry: dict, accel: np.ndarray | None, jerk: np.ndarray | None) -> np.ndarray | None:
    """Small-signal time constant (s) of the limiter, ``accel / jerk`` per column, where the
    entry's linear part includes it (``linear_part`` ``small_signal``, the default); None
    where there is nothing to divide out (no jerk limit, or ``after_limiter``)."""
    if accel is None or jerk is None or entry.get("linear_part", SMALL_SIGNAL) != SMALL_SIGNAL:
        return None
    lag = np.where(np.isfinite(jerk), accel / np.where(np.isfinite(jerk), jerk, 1.0), 0.0)
    return lag if np.any(lag > 0) else None


def _lti(num: np.ndarray, den: np.ndarray, dt: float, u: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """``num/den`` (ZOH on ``dt``) driven by ``u`` (T, n), in steady state for the input ``y0``."""
    b, a, zi = _discrete(tuple(map(float, num)), tuple(map(float, den)), float(dt))
    if zi is None:
        return b[0] / a[0] * u
    return lfilter(b, a, u, axis=0, zi=zi[:, None] * y0[None, :])[0]


def clear_cache() -> None:
    """Forget the remembered discretizations (:func:`_discrete`): an identification starts
    with none, so its time does not depend on what ran before it in the process."""
    _discrete.cache_clear()


@lru_cache(maxsize=256)
def _discrete(
    num: tuple[float, ...], den: tuple[float, ...], dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The ZOH discretization of ``num/den`` on ``dt`` and its unit steady state (None for a
    static gain), remembered: a fit's searches simulate one linear part many times (its
    Jacobian's base point again, the step runs with and without the limiter), and the
    discretization costs more than the filtering of a few thousand samples."""
    b, a, _ = cont2discrete((np.array(num), np.array(den)), dt, method="zoh")
    b = np.atleast_1d(np.squeeze(b))
    zi = None if len(a) == 1 else lfilter_zi(b, a)
    for arr in (b, a, zi):
        if arr is not None:
            arr.setflags(write=False)  # shared by every caller of the cache
    return b, a, zi


def _saturated_first_order(
    num: np.ndarray,
    den: np.ndarray,
    dt: float,
    u: np.ndarray,
    y0: np.ndarray,
    up: float | None,
    down: float | None,
    drag: float | None = None,
) -> np.ndarray:
    """The first order ``num/den`` (ZOH on ``dt``, as :func:`_lti`) driven by ``u`` (T, n),
    its state ``x`` moving by at most ``(up - drag x) dt`` up and ``(down + drag x) dt`` down
    a sample."""
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    g, tau = num[0] / den[1], den[0] / den[1]
    pole = np.exp(-dt / tau)
    rise = np.inf if up is None else up * dt
    fall = -np.inf if down is None else -down * dt
    y = np.empty_like(u)
    start = g * np.array(y0, dtype=float)  # steady state for the input y0, as _lti starts
    drive = (1.0 - pole) * g * u
    # Each column in Python floats: on the few runs of an axis a numpy call per sample costs
    # several times the arithmetic (the same IEEE operations; a NaN fails both tests and
    # carries, as through np.clip).
    c, rise, fall = float(1.0 - pole), float(rise), float(fall)
    spent = 0.0 if drag is None else float(drag * dt)
    for j in range(u.shape[1]):
        x = float(start[j])
        column = drive[:, j].tolist()
        for k, d in enumerate(column):  # the state before sample k's input acts (lfilter's)
            column[k] = x
            move = d - c * x
            loss = spent * x  # the drag at this speed: less to rise by, more to fall by
            if move > rise - loss:
                move = rise - loss
            elif move < fall - loss:
                move = fall - loss
            x = x + move
        y[:, j] = column
    return y


def _delay(y: np.ndarray, shift: float, y0: np.ndarray) -> np.ndarray:
    """``y`` (T, n) late by ``shift`` samples (fractional: linear interpolation), ``y0`` before."""
    if shift <= 0:
        return y
    whole = int(np.floor(shift))
    frac = shift - whole
    padded = np.vstack([np.broadcast_to(y0, (whole + 1, y.shape[1])), y])
    n = len(y)
    late = padded[1 : n + 1]  # y delayed by `whole` samples
    later = padded[:n]  # ... and by one more
    return (1.0 - frac) * late + frac * later
