"""95 % intervals by bootstrap over runs: resample the sine runs with replacement, refit.

Each draw refits the chosen structure from the point estimate (one start), so a draw costs one
small least-squares problem. Percentile intervals (2.5 %, 97.5 %) are reported for every
parameter and for the model's magnitude (dB) and phase (deg) on a frequency grid (the band the
Bode figure shades).

A fit on the sines and the steps together (the first order led by the steps through the
limiter, :mod:`.steps_led`) is resampled over both, the sine runs among the sine runs and the
step runs among the step runs, each draw one Gauss-Newton step from the estimate on the
least squares linearized there (:class:`Linearized`): a refit from the estimate simulates the
limiter on every step run at each of its iterations. Before, its intervals were the sines'
alone, centred on their own first order: on ArduCopter SITL at ``WPNAV_ACCEL=600`` they
missed the estimate (K 1.013 against 0.90-0.99, tau 0.99 s against 0.80-0.94 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .entry import named
from .fit import Fit, fit_structure, log_response, unpack


@dataclass(frozen=True)
class Linearized:
    """A least squares at its solution: the packed parameters ``x`` (the structure's first
    ``n``, then any others fitted with them, such as the limits), the residuals ``fun`` and
    their Jacobian ``jac`` there, the run each residual belongs to (``groups``, 0-based; the
    first ``sine_runs`` groups are sine runs, the others step runs) and the bounds. ``extra``
    names the model-file fields of the parameters after the first ``n`` that are logs of
    what the bootstrap reports an interval for (:mod:`.authority`'s bounds)."""

    x: np.ndarray
    n: int
    fun: np.ndarray
    jac: np.ndarray
    groups: np.ndarray
    sine_runs: int
    lo: np.ndarray
    hi: np.ndarray
    extra: tuple[str, ...] = ()


DEFAULT_DRAWS = 100
BAND_POINTS = 40


def bootstrap(
    fit: Fit,
    omega: np.ndarray,
    log_h: np.ndarray,
    weight: np.ndarray,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
) -> dict:
    """Intervals of ``fit``'s parameters by resampling the runs ``(omega, log_h, weight)``.

    Returns
    -------
    dict
        ``ci95``: ``{name: [lo, hi]}`` for ``gain``, ``time_constant_s``, ``delay_s`` (and
        ``natural_frequency_rad_s``, ``damping`` for the second order, ``fast_time_constant_s``,
        ``dipole_pole_s``, ``dipole_zero_s`` for the dipole; the linearization's ``extra``
        fields, such as the authority); ``band``: the 95 % band
        of the model response, ``omega`` (rad/s), ``gain_db`` and ``phase_deg`` as
        ``[low, high]`` lists; ``draws``.
    """
    rng = np.random.default_rng(seed)
    n = len(omega)
    grid = np.geomspace(float(np.min(omega)), float(np.max(omega)), BAND_POINTS)
    samples: dict[str, list[float]] = {}
    curves = []
    lin = fit.linearized if isinstance(fit.linearized, Linearized) else None
    centre = None if lin is None else _gauss_newton(lin, 1.0)
    for _ in range(draws):
        if lin is not None:
            f, x = _one_step(fit, lin, rng, centre)
            for i, name in enumerate(lin.extra):
                samples.setdefault(name, []).append(float(np.exp(x[lin.n + i])))
        else:
            pick = rng.integers(0, n, n)
            if np.unique(omega[pick]).size < 3:  # a degenerate draw cannot fit a curve
                continue
            f = fit_structure(
                fit.structure, omega[pick], log_h[pick], weight[pick], fit.params, fit.fixed
            )
        for k, v in named(f).items():
            samples.setdefault(k, []).append(v)
        curves.append(log_response(f.structure, f.params, grid))
    ci = {
        k: [float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))] for k, v in samples.items()
    }
    c = np.array(curves)
    mag, ph = 20 / np.log(10) * c.real, np.degrees(c.imag)
    band = {
        "omega": [float(w) for w in grid],
        "gain_db": [list(np.percentile(mag, 2.5, axis=0)), list(np.percentile(mag, 97.5, axis=0))],
        "phase_deg": [list(np.percentile(ph, 2.5, axis=0)), list(np.percentile(ph, 97.5, axis=0))],
    }
    band = {
        k: [float(x) for x in v] if k == "omega" else [[float(x) for x in row] for row in v]
        for k, v in band.items()
    }
    return {"ci95": ci, "band": band, "draws": len(curves)}


def _one_step(
    fit: Fit, lin: Linearized, rng: np.random.Generator, centre: np.ndarray | None = None
) -> tuple[Fit, np.ndarray]:
    """One draw of a linearized fit: the sine runs and the step runs resampled each among
    their own, and one Gauss-Newton step from the estimate with the residuals weighed by how
    often their run was drawn, less ``centre``, the step on all the runs as drawn once
    (nought at the least squares' own solution; a fit found another way, :mod:`.slow_pair`'s
    alternated one, is so resampled about itself), kept inside the bounds; and its whole
    parameter vector."""
    groups = int(lin.groups.max()) + 1
    pick = np.concatenate(
        [
            first + rng.integers(0, end - first, end - first)
            for first, end in ((0, lin.sine_runs), (lin.sine_runs, groups))
            if end > first
        ]
    )
    w = np.bincount(pick, minlength=groups)[lin.groups].astype(float)
    if centre is None:
        centre = _gauss_newton(lin, 1.0)
    x = np.clip(lin.x + _gauss_newton(lin, w) - centre, lin.lo, lin.hi)
    return Fit(fit.structure, unpack(fit.structure, x[: lin.n]), fit.mse, fit.fixed), x


def _gauss_newton(lin: Linearized, w: np.ndarray | float) -> np.ndarray:
    """The Gauss-Newton step of ``lin``'s least squares with its residuals weighed ``w``."""
    wj = lin.jac * np.broadcast_to(w, lin.fun.shape)[:, None]
    return np.linalg.lstsq(lin.jac.T @ wj, -(wj.T @ lin.fun), rcond=None)[0]
