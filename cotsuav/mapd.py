"""Deviation measures between an experimental and a simulated response.

MAPD is the paper's equation (Section 4.2)::

    MAPD = 100/N * sum_k | (g_exp(k) - g_sim(k)) / g_exp(k) |

The ratio is undefined where ``g_exp`` is zero and explodes where it is near zero (the
start of a step, or noise around a zero command), so samples with
``|g_exp| < near_zero * scale`` are left out and ``N`` counts the samples kept. For a
step, ``scale`` is the step height; the default threshold is :data:`NEAR_ZERO_FRACTION`.
"""

from __future__ import annotations

import numpy as np

from .dataset import START_WINDOW_S, Run, step_changes

NEAR_ZERO_FRACTION = 0.1


def mapd(
    g_exp: np.ndarray,
    g_sim: np.ndarray,
    scale: float | None = None,
    near_zero: float = NEAR_ZERO_FRACTION,
) -> float:
    """Mean absolute percentage deviation (%) of ``g_sim`` from ``g_exp``.

    Parameters
    ----------
    g_exp, g_sim : array_like
        Experimental and simulated samples (same units).
    scale : float, optional
        Reference magnitude for the near-zero cut; default ``max |g_exp|``.
    near_zero : float
        Samples with ``|g_exp| < near_zero * scale`` are excluded; 0 keeps all non-zero ones.
    """
    g_exp = np.asarray(g_exp, dtype=float)
    g_sim = np.asarray(g_sim, dtype=float)
    if g_exp.shape != g_sim.shape:
        raise ValueError("g_exp and g_sim must have the same shape")
    ref = float(np.max(np.abs(g_exp))) if scale is None else float(scale)
    keep = (np.abs(g_exp) >= near_zero * ref) & (g_exp != 0)
    if not keep.any():
        return float("nan")
    return float(100.0 * np.mean(np.abs((g_exp[keep] - g_sim[keep]) / g_exp[keep])))


def step_mapd(
    run: Run,
    sim: np.ndarray,
    levels: tuple[int, float, float],
    near_zero: float = NEAR_ZERO_FRACTION,
) -> tuple[float, int]:
    """The paper's MAPD (%) of a step run, every step in it taken from its own start level, and
    the number of samples it is taken over.

    A run holds one step (from rest or from a moving start) or several in a row: out and back
    (a reversal of twice the height) or a pulse (its release). The command's jumps cut it into
    its steps (:func:`~cotsuav.dataset.step_changes`). The paper's steps start from rest and
    its ``g`` is the velocity; a step from a moving start is taken relative to its start level,
    and so is every later step of a run: its measured response is the velocity minus its level
    where that step starts, the simulated one the simulation minus its own (the simulation's
    value there, and the measurement's as that plus its mean deviation from the simulation
    over the ``START_WINDOW_S`` before: :func:`_levels_at`). Taken
    from the run's start instead, a reversal's response passes through zero halfway, where
    the ratio explodes whatever the model. The first step's levels are ``levels``' (onset
    index, measured and model start levels, :func:`~cotsuav.dataset.step_levels`). In each
    step the samples whose measured change is below ``near_zero`` times that step's height are
    left out; the mean is over the samples kept in all of them.
    """
    g_exp, g_sim = [], []
    for exp_rel, sim_rel, height in step_responses(run, sim, levels):
        keep = (np.abs(exp_rel) >= near_zero * height) & (exp_rel != 0)
        g_exp.append(exp_rel[keep])
        g_sim.append(sim_rel[keep])
    kept_exp = np.concatenate(g_exp)
    return mapd(kept_exp, np.concatenate(g_sim), scale=1.0, near_zero=0.0), len(kept_exp)


def step_responses(
    run: Run, sim: np.ndarray, levels: tuple[int, float, float]
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Every step of a step run as ``(measured, simulated, height)``: the responses (m/s)
    from the step's start to the next one's, each relative to its own level where the step
    starts, and the step's height (m/s) (:func:`step_mapd`)."""
    onset, exp_start, sim_start = levels
    if not run.amplitude > 0:
        raise ValueError(f"run {run.run!r}: step height {run.amplitude!r} is not positive")
    later = step_changes(run.cmd, run.amplitude, onset)
    starts = [(onset, run.amplitude), *later]
    ends = [i for i, _ in later] + [len(run.t)]
    out = []
    for k, ((a, height), b) in enumerate(zip(starts, ends, strict=True)):
        if k == 0:
            e0, s0 = exp_start, sim_start
        else:
            e0, s0 = _levels_at(run.t, run.vel, sim, starts[k - 1][0], a)
        if not (np.isfinite(e0) and np.isfinite(s0)):
            at = f"t={run.t[a]:g} s"
            raise ValueError(f"run {run.run!r}: no finite level before its step at {at}")
        out.append((run.vel[a:b] - e0, sim[a:b] - s0, height))
    return out


def _levels_at(
    t: np.ndarray, vel: np.ndarray, sim: np.ndarray, prev: int, a: int
) -> tuple[float, float]:
    """The measured and simulated levels at sample ``a``, where a step starts: the simulation's
    last value before it, and the measurement's as that plus its mean deviation from the
    simulation over the ``START_WINDOW_S`` before (within the step before, from ``prev`` on).
    A response still moving there is read where it is (the simulation, noise-free, carries the
    trend), and the measurement's noise is averaged; settled, it is the measurement's mean."""
    w = slice(min(max(prev, int(np.searchsorted(t, t[a] - START_WINDOW_S))), a - 1), a)
    s0 = float(sim[a - 1])
    return s0 + float(np.mean(vel[w] - sim[w])), s0


def nrmse_fit(g_exp: np.ndarray, g_sim: np.ndarray) -> float:
    """Normalised-RMSE fit (%): ``100 (1 - ||g_exp - g_sim|| / ||g_exp - mean(g_exp)||)``."""
    g_exp = np.asarray(g_exp, dtype=float)
    g_sim = np.asarray(g_sim, dtype=float)
    denom = np.linalg.norm(g_exp - g_exp.mean())
    if denom == 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(g_exp - g_sim) / denom))
