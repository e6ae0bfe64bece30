"""Transfer-function structures fitted to the complex frequency response (beyond the paper).

Each structure is a linear model with a dead time ``d`` (s) on the command:

* ``first_order``:  ``K e^{-d s} / (1 + tau s)``, parameters ``(K, tau, d)``;
* ``second_order``: ``K wn^2 e^{-d s} / (s^2 + 2 zeta wn s + wn^2)``, parameters
  ``(K, wn, zeta, d)``; ``zeta < 1`` is under-damped, ``zeta >= 1`` two real poles;
* ``first_order_dipole``: ``K (1 + a s) e^{-d s} / ((1 + tau s)(1 + b s))``, parameters
  ``(K, tau, b, a, d)``: a first order with a slow pole-zero pair (``b`` the slow pole, ``a``
  its zero). A velocity loop with an integrator behind a fast inner loop responds so: a step
  rises with ``tau`` to ``K a / b`` of its end value, then creeps the rest of the way with
  ``b`` (PX4 SIH: about 0.75 in half a second, then seconds more). Its relative order is 1.
* ``second_order_zero``: ``K (1 + c s) wn^2 e^{-d s} / (s^2 + 2 zeta wn s + wn^2)``, parameters
  ``(K, wn, zeta, c, d)``: a second order with a zero, what a position loop around a velocity
  loop gives (ArduCopter's z: a broad peak, 1.09-1.12 near 1.3 rad/s, with little phase lag,
  which a second order follows only under-damped). Its relative order is 1. It is a candidate
  of the step runs only (:data:`STEP_CANDIDATES`): fitted on the sines, chosen when the steps
  prefer it (:func:`cotsuav.identification.by_steps.structure_by_steps`).
* ``tracking_loop``: ``K N(s) e^{-d s} / ((T s^3 + N(s)) (1 + L s))`` with
  ``N(s) = s^2 + kv s + kv kp``, parameters ``(K, T, kv, kp, L, d)``: a position and velocity
  loop (gains ``kp``, ``kv``, 1/s) that feeds the reference's own acceleration forward to an
  acceleration loop of lag ``T`` (s), behind a reference lag ``L`` (s), the command shaper's
  small-signal lag. The loop ``s (1 + T s) v = s r + (kv + kv kp / s)(r - v)`` is that
  ``N / (T s^3 + N)``: it tracks its reference with no mean lag, and peaks where its
  acceleration lag catches up (ArduCopter's z at a low ``PSC_VELZ_P``: 1.16 near 1.3 rad/s
  with 11 deg of lag). Stable for ``T kp < 1``. A step candidate too.

The fit minimises the **log-complex error** over the sine runs,
``sum_r |ln H_r - ln G(j w_r)|^2``: the real part is the log-magnitude ratio, the imaginary part
the phase difference (rad), so magnitude and phase count alike and the delay is seen by the
phase. Reading ``K`` at the lowest frequency (the paper) is biased low by
``1/sqrt(1 + (w_l tau)^2)``; fitting the whole complex curve is not.

**Structure choice** (documented criterion): 5-fold cross-validation over the runs (runs sorted
by frequency and dealt round-robin, so every fold spans the band). The structures are tried
from the simplest, and a richer one is chosen only when its held-out error is below
:data:`ORDER_GAIN` times the best simpler one's, or below it at all when the first order is
degenerate: its time constant at the lower bound
(:data:`DEGENERATE_TAU_S`), the dead time doing all its lag (ArduCopter SITL's z axis, whose
response peaks at 1.13 near 2.4 rad/s, which no first order can follow, fitted
``K = 1.05, tau = 0.001 s, d = 0.22 s`` on four frequencies and validated at 7.6 % MAPD).
A dipole is a candidate only when its zero and pole differ by more than
:data:`DIPOLE_MIN_RATIO` (:func:`significant_dipole`). With step runs the order chosen here
can still be overruled by the steps, which no sine fit sees
(:func:`cotsuav.identification.by_steps.structure_by_steps`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

STRUCTURES = ("first_order", "second_order", "first_order_dipole")
#: Structures the step runs may choose (fitted on the sines; not in the held-out choice, where
#: their freedom fits a narrow gated band too well: ArduCopter's calm z validated at 7.2 %
#: with it against 4.6 % with the second order).
STEP_CANDIDATES = ("second_order_zero", "tracking_loop")
ALL_STRUCTURES = STRUCTURES + STEP_CANDIDATES
#: Range of the zero's time constant ``c`` (s).
ZERO_RANGE_S = (1e-3, 10.0)
#: The second order with a zero is under-damped (its peak): with real poles it would be a
#: first order with a pole-zero pair, the dipole's (and, small, the paper's unmodelled) case.
ZERO_MAX_ZETA = 0.95
#: The richer structure must cut the held-out error by at least 20 % to be chosen.
ORDER_GAIN = 0.8
CV_FOLDS = 5
MAX_DELAY_S = 1.0
#: A first-order time constant at or below this (s) is the fit's lower bound: no lag left.
DEGENERATE_TAU_S = 2e-3
ZETA_RANGE = (0.05, 5.0)
#: Range of the dipole's zero over its pole, ``a / b``: a lag pair, the creep of an integrator;
#: at 1 it cancels (the first order again). A lead pair (a step that overshoots and decays
#: over seconds to a lower level) is left to the first order.
DIPOLE_RATIO = (0.05, 1.0)
#: A dipole is chosen only when its zero and pole differ by more than this factor: a smaller
#: pair moves a step by less than a tenth of its height, slowly, which the first order's gain
#: absorbs and the design's margin covers (the built-in vehicle's PI pair, a ratio of 1.13 and
#: a lead, is the paper's "unmodelled dynamics"). PX4's z velocity loop (P 4, I 2 on SIH's
#: drag of 1/s) is a lag pair of 0.88 (zero 2 s, pole 2.3 s): at 1.2 it was left to the first
#: order, which missed its steps' creep (a model of that loop: 3.5 % MAPD against 1.7 % with
#: the pair; its x pair is 0.69).
DIPOLE_MIN_RATIO = 1.1


#: The packed parameters of each structure, in order (what ``fixed`` names).
PACKED = {
    "first_order": ("gain", "tau", "delay"),
    "second_order": ("gain", "wn", "zeta", "delay"),
    "first_order_dipole": ("gain", "tau", "slow", "ratio", "delay"),
    "second_order_zero": ("gain", "wn", "zeta", "zero", "delay"),
    "tracking_loop": ("gain", "accel_lag", "kv", "kp", "lag", "delay"),
}
#: Range of the tracking loop's lags ``T`` and ``L`` (s) and gains ``kv``, ``kp`` (1/s).
TRACK_LAG_S = (1e-3, 5.0)
TRACK_GAIN_1_S = (0.05, 50.0)


@dataclass(frozen=True)
class Fit:
    """One fitted structure: parameters by name, the mean squared log-complex error, and the
    packed parameters held out of the fit (``fixed``: e.g. a dipole fitted on the steps)."""

    structure: str
    params: dict[str, float]
    mse: float
    fixed: tuple[str, ...] = ()
    #: A fit on the sines and the steps together: its least squares linearized at the
    #: solution, for a bootstrap over both (:class:`~.bootstrap.Linearized`); None: the sines'.
    linearized: object | None = field(default=None, compare=False, repr=False)

    def response(self, omega: np.ndarray) -> np.ndarray:
        """``G(j omega)`` of this fit, delay included."""
        return response(self.structure, self.params, omega)


def response(structure: str, p: dict[str, float], omega: np.ndarray) -> np.ndarray:
    """Complex response ``G(j omega)`` of a structure with parameters ``p`` (delay included)."""
    s = 1j * np.asarray(omega, dtype=float)
    if structure == "first_order":
        g = p["gain"] / (1.0 + p["tau"] * s)
    elif structure == "first_order_dipole":
        g = p["gain"] * (1.0 + p["zero"] * s) / ((1.0 + p["tau"] * s) * (1.0 + p["slow"] * s))
    elif structure == "tracking_loop":
        g = p["gain"] * _tracking(p, s) / (1.0 + p["lag"] * s)
    else:
        wn, z = p["wn"], p["zeta"]
        g = p["gain"] * wn**2 / (s**2 + 2 * z * wn * s + wn**2)
        if structure == "second_order_zero":
            g = g * (1.0 + p["zero"] * s)
    return g * np.exp(-s * p["delay"])


def _tracking(p: dict[str, float], s: np.ndarray) -> np.ndarray:
    """The tracking loop's ``N / (T s^3 + N)`` at ``s`` (module docstring)."""
    n = s**2 + p["kv"] * s + p["kv"] * p["kp"]
    return n / (p["accel_lag"] * s**3 + n)


def log_response(structure: str, p: dict[str, float], omega: np.ndarray) -> np.ndarray:
    """``ln G(j omega)`` with the phase continuous in frequency (no wrap)."""
    w = np.asarray(omega, dtype=float)
    if structure == "first_order":
        mag = np.log(p["gain"]) - 0.5 * np.log1p((w * p["tau"]) ** 2)
        ph = -np.arctan(w * p["tau"])
    elif structure == "first_order_dipole":
        a, b, tau = p["zero"], p["slow"], p["tau"]
        mag = np.log(p["gain"]) + 0.5 * (
            np.log1p((w * a) ** 2) - np.log1p((w * tau) ** 2) - np.log1p((w * b) ** 2)
        )
        ph = np.arctan(w * a) - np.arctan(w * tau) - np.arctan(w * b)
    elif structure == "tracking_loop":  # the loop's own phase stays within (-180, 180) deg
        h = _tracking(p, 1j * w)
        mag = np.log(p["gain"]) + np.log(np.abs(h)) - 0.5 * np.log1p((w * p["lag"]) ** 2)
        ph = np.angle(h) - np.arctan(w * p["lag"])
    else:
        wn, z = p["wn"], p["zeta"]
        re, im = wn**2 - w**2, 2 * z * wn * w
        mag = np.log(p["gain"]) + 2 * np.log(wn) - 0.5 * np.log(re**2 + im**2)
        ph = -np.arctan2(im, re)  # in (-pi, 0]: continuous for w >= 0
        if structure == "second_order_zero":
            mag = mag + 0.5 * np.log1p((w * p["zero"]) ** 2)
            ph = ph + np.arctan(w * p["zero"])
    return mag + 1j * (ph - w * p["delay"])


def unpack(structure: str, x: np.ndarray) -> dict[str, float]:
    """The parameters of ``structure`` from the vector the fits search (logs of the positive
    ones; the dipole's zero as its ratio to the pole)."""
    if structure == "first_order":
        return {"gain": np.exp(x[0]), "tau": np.exp(x[1]), "delay": x[2]}
    if structure == "first_order_dipole":  # the zero as a ratio to its pole: bounded simply
        b = np.exp(x[2])
        return {
            "gain": np.exp(x[0]),
            "tau": np.exp(x[1]),
            "slow": b,
            "zero": b * np.exp(x[3]),
            "delay": x[4],
        }
    if structure == "tracking_loop":
        names = PACKED[structure][:-1]
        return {**{k: np.exp(v) for k, v in zip(names, x[:-1], strict=True)}, "delay": x[-1]}
    if structure == "second_order_zero":
        return {
            "gain": np.exp(x[0]),
            "wn": np.exp(x[1]),
            "zeta": np.exp(x[2]),
            "zero": np.exp(x[3]),
            "delay": x[4],
        }
    return {"gain": np.exp(x[0]), "wn": np.exp(x[1]), "zeta": np.exp(x[2]), "delay": x[3]}


def pack(structure: str, p: dict[str, float]) -> np.ndarray:
    """The inverse of :func:`unpack`."""
    if structure == "first_order":
        return np.array([np.log(p["gain"]), np.log(p["tau"]), p["delay"]])
    if structure == "first_order_dipole":
        return np.array(
            [
                np.log(p["gain"]),
                np.log(p["tau"]),
                np.log(p["slow"]),
                np.log(p["zero"] / p["slow"]),
                p["delay"],
            ]
        )
    if structure == "tracking_loop":
        return np.array([*np.log([p[k] for k in PACKED[structure][:-1]]), p["delay"]])
    if structure == "second_order_zero":
        return np.array(
            [np.log(p["gain"]), np.log(p["wn"]), np.log(p["zeta"]), np.log(p["zero"]), p["delay"]]
        )
    return np.array([np.log(p["gain"]), np.log(p["wn"]), np.log(p["zeta"]), p["delay"]])


def bounds(structure: str) -> tuple[list[float], list[float]]:
    """Lower and upper bounds of the packed parameters of ``structure``."""
    if structure == "first_order":
        return [-np.inf, np.log(1e-3), 0.0], [np.inf, np.log(100.0), MAX_DELAY_S]
    if structure == "first_order_dipole":
        lo_r, hi_r = np.log(DIPOLE_RATIO[0]), np.log(DIPOLE_RATIO[1])
        return (
            [-np.inf, np.log(1e-3), np.log(1e-2), lo_r, 0.0],
            [np.inf, np.log(100.0), np.log(100.0), hi_r, MAX_DELAY_S],
        )
    if structure == "tracking_loop":
        lag, k = np.log(TRACK_LAG_S), np.log(TRACK_GAIN_1_S)
        return (
            [-np.inf, lag[0], k[0], k[0], lag[0], 0.0],
            [np.inf, lag[1], k[1], k[1], lag[1], MAX_DELAY_S],
        )
    lo_z, hi_z = np.log(ZETA_RANGE[0]), np.log(ZETA_RANGE[1])
    if structure == "second_order_zero":  # complex poles only: with real ones it is a dipole
        lo_c, hi_c = np.log(ZERO_RANGE_S[0]), np.log(ZERO_RANGE_S[1])
        return (
            [-np.inf, np.log(1e-2), lo_z, lo_c, 0.0],
            [np.inf, np.log(1e3), np.log(ZERO_MAX_ZETA), hi_c, MAX_DELAY_S],
        )
    return [-np.inf, np.log(1e-2), lo_z, 0.0], [np.inf, np.log(1e3), hi_z, MAX_DELAY_S]


def sine_residual(structure: str, omega: np.ndarray, log_h: np.ndarray, weight: np.ndarray):
    """The weighted complex log-response error on the sines as a function of the packed
    parameters (real parts, then imaginary parts)."""

    def f(x: np.ndarray) -> np.ndarray:
        r = (log_h - log_response(structure, unpack(structure, x), omega)) * weight
        return np.concatenate([r.real, r.imag])

    return f


def _jacobian(structure: str, omega: np.ndarray, weight: np.ndarray):
    """Jacobian of :func:`sine_residual` in the packed parameters: ``-weight d ln G / dx``
    (``ln G`` is analytic in them; the numerical one cost four residuals a step)."""
    s = 1j * omega

    def jac(x: np.ndarray) -> np.ndarray:
        if structure == "first_order":
            tau = np.exp(x[1])
            d = [np.ones_like(s), -s * tau / (1.0 + s * tau), -s]
        elif structure == "first_order_dipole":
            tau, b = np.exp(x[1]), np.exp(x[2])
            a = b * np.exp(x[3])
            da = s * a / (1.0 + s * a)
            d = [np.ones_like(s), -s * tau / (1.0 + s * tau), da - s * b / (1.0 + s * b), da, -s]
        elif structure == "tracking_loop":
            p = unpack(structure, x)
            kv, kvkp = p["kv"], p["kv"] * p["kp"]
            n = s**2 + kv * s + kvkp
            d3 = p["accel_lag"] * s**3 + n
            lag = p["lag"]
            d = [
                np.ones_like(s),
                -p["accel_lag"] * s**3 / d3,
                (kv * s + kvkp) * (1.0 / n - 1.0 / d3),
                kvkp * (1.0 / n - 1.0 / d3),
                -s * lag / (1.0 + s * lag),
                -s,
            ]
        else:
            wn, z = np.exp(x[1]), np.exp(x[2])
            den = wn**2 + 2 * z * wn * s + s**2  # s^2 + 2 zeta wn s + wn^2
            d = [
                np.ones_like(s),
                2.0 - (2 * wn**2 + 2 * z * wn * s) / den,
                -2 * z * wn * s / den,
                -s,
            ]
            if structure == "second_order_zero":
                c = np.exp(x[3])
                d.insert(3, s * c / (1.0 + s * c))
        g = -np.stack(d, axis=1) * weight[:, None]
        return np.vstack([g.real, g.imag])

    return jac


def _starts(structure: str, omega: np.ndarray, log_h: np.ndarray) -> list[dict[str, float]]:
    """Initial guesses: gain at the lowest frequency, tau from the -45 deg / -3 dB point."""
    order = np.argsort(omega)
    w, lh = omega[order], log_h[order]
    k0 = float(np.exp(lh.real[0]))
    below = np.flatnonzero(lh.real <= lh.real[0] - 0.3466)  # -3 dB
    tau0 = 1.0 / w[below[0]] if below.size else 1.0 / w[-1]
    if structure == "first_order":
        return [{"gain": k0, "tau": tau0, "delay": d} for d in (0.0, 0.1, 0.3)]
    if structure == "first_order_dipole":  # a slow pair near the band's low end, lag or lead
        return [
            {"gain": k0, "tau": tau0, "slow": b / w[0], "zero": r * b / w[0], "delay": 0.1}
            for b in (0.5, 2.0)
            for r in (0.5, 0.8)
        ]
    if structure == "tracking_loop":  # a loop of a few rad/s behind a short and a long lag
        return [
            {"gain": k0, "accel_lag": t, "kv": kv, "kp": 1.0, "lag": lag, "delay": 0.0}
            for t in (0.1, 0.3)
            for kv in (1.0, 4.0)
            for lag in (0.05, 0.5)
        ]
    if structure == "second_order_zero":  # a peak with little lag: the zero near the peak
        return [
            {"gain": k0, "wn": 2 * z / tau0, "zeta": z, "zero": c * tau0, "delay": 0.0}
            for z in (0.3, 0.7)
            for c in (0.2, 1.0)
        ]
    return [
        {"gain": k0, "wn": 2 * z / tau0, "zeta": z, "delay": d}
        for z in (0.3, 0.7, 1.5)
        for d in (0.0, 0.15)
    ]


def fit_structure(
    structure: str,
    omega: np.ndarray,
    h: np.ndarray,
    weight: np.ndarray | None = None,
    start: dict[str, float] | None = None,
    fixed: tuple[str, ...] = (),
) -> Fit:
    """Least-squares fit of ``structure`` to measured responses ``h`` at ``omega`` (rad/s).

    Parameters
    ----------
    structure : {"first_order", "second_order", "first_order_dipole"}
    omega : array
        Frequencies (rad/s), one per run.
    h : array of complex
        Measured ``ln H = ln(Y/U)`` per run; its phase must be unwrapped along frequency
        (``np.angle`` of a response whose phase passes -180 deg is not).
    weight : array, optional
        Per-run weight (e.g. coherence); default 1.
    start : dict, optional
        One initial guess (skips the multi-start; used by the bootstrap).
    fixed : tuple of str
        Packed parameters (:data:`PACKED`) held at their ``start`` values.
    """
    omega = np.asarray(omega, dtype=float)
    log_h = np.asarray(h, dtype=complex)
    weight = np.ones_like(omega) if weight is None else np.asarray(weight, dtype=float)
    f = sine_residual(structure, omega, log_h, weight)
    jac = _jacobian(structure, omega, weight)
    lo, hi = (np.array(b, dtype=float) for b in bounds(structure))
    free = np.array([n not in fixed for n in PACKED[structure]])
    if fixed and start is None:
        raise ValueError("fixed parameters need a start")
    best = best_x = None
    for p0 in [start] if start is not None else _starts(structure, omega, log_h):
        x_all = np.clip(pack(structure, p0), lo + 1e-9, hi - 1e-9)

        def whole(xf: np.ndarray, x_all: np.ndarray = x_all) -> np.ndarray:
            x = x_all.copy()
            x[free] = xf
            return x

        res = least_squares(
            lambda xf, whole=whole: f(whole(xf)),
            x_all[free],
            jac=lambda xf, whole=whole: jac(whole(xf))[:, free],
            bounds=(lo[free], hi[free]),
            method="trf",
            x_scale=1.0,
        )
        if best is None or res.cost < best.cost:
            best, best_x = res, whole(res.x)
    mse = float(2 * best.cost / len(omega))
    params = {k: float(v) for k, v in unpack(structure, best_x).items()}
    return Fit(structure, params, mse, tuple(fixed))


def log_h_of(gain: np.ndarray, phase_deg: np.ndarray) -> np.ndarray:
    """``ln H`` from gain and unwrapped phase (deg)."""
    return np.log(np.asarray(gain, dtype=float)) + 1j * np.radians(phase_deg)


def folds(omega: np.ndarray, k: int = CV_FOLDS) -> np.ndarray:
    """Fold index per run: runs sorted by frequency, dealt round-robin."""
    idx = np.empty(len(omega), dtype=int)
    idx[np.argsort(omega, kind="stable")] = np.arange(len(omega)) % k
    return idx


def held_out_error(
    structure: str, omega: np.ndarray, log_h: np.ndarray, weight: np.ndarray, full: Fit
) -> float:
    """Mean squared log-complex error on runs held out of the fit (k-fold); each fold's fit
    starts from ``full``, the fit on all runs."""
    fold = folds(omega)
    errs = []
    for k in np.unique(fold):
        train, test = fold != k, fold == k
        if train.sum() < 4 or not test.any():
            continue
        fit = fit_structure(
            structure, omega[train], log_h[train], weight[train], full.params, full.fixed
        )
        r = (log_h[test] - log_response(structure, fit.params, omega[test])) * weight[test]
        errs.append(np.abs(r) ** 2)
    return float(np.mean(np.concatenate(errs))) if errs else float("inf")


def fit_candidates(
    omega: np.ndarray, log_h: np.ndarray, weight: np.ndarray, dipole: bool = True
) -> dict[str, Fit]:
    """Every candidate structure fitted on all the runs (``dipole=False``: no dipole)."""
    names = STRUCTURES if dipole else tuple(s for s in STRUCTURES if s != "first_order_dipole")
    return {s: fit_structure(s, omega, log_h, weight) for s in names}


def choose_structure(
    omega: np.ndarray,
    log_h: np.ndarray,
    weight: np.ndarray,
    dipole: bool = True,
    full: dict[str, Fit] | None = None,
) -> tuple[Fit, dict[str, float]]:
    """The structure the held-out error chooses (module docstring), and every structure's
    held-out error; ``dipole=False`` leaves the dipole out of the choice (the step runs
    decide it, :mod:`.slow_pair`). ``full``: the :func:`fit_candidates` of these runs, when
    the caller has them."""
    full = full or fit_candidates(omega, log_h, weight, dipole)
    names = tuple(full)
    cv = {s: held_out_error(s, omega, log_h, weight, full[s]) for s in names}
    degenerate = full["first_order"].params["tau"] <= DEGENERATE_TAU_S
    name = STRUCTURES[0]
    for richer in names[1:]:
        if richer == "first_order_dipole" and not significant_dipole(full[richer].params):
            continue
        gain = 1.0 if degenerate and name == "first_order" else ORDER_GAIN
        if cv[richer] < gain * cv[name]:
            name = richer
    return full[name], cv


def significant_dipole(p: dict[str, float]) -> bool:
    """Whether a dipole's zero and pole differ by more than :data:`DIPOLE_MIN_RATIO`."""
    return abs(np.log(p["zero"] / p["slow"])) > np.log(DIPOLE_MIN_RATIO)
