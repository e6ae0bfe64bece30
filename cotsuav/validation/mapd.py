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


def nrmse_fit(g_exp: np.ndarray, g_sim: np.ndarray) -> float:
    """Normalised-RMSE fit (%): ``100 (1 - ||g_exp - g_sim|| / ||g_exp - mean(g_exp)||)``."""
    g_exp = np.asarray(g_exp, dtype=float)
    g_sim = np.asarray(g_sim, dtype=float)
    denom = np.linalg.norm(g_exp - g_exp.mean())
    if denom == 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(g_exp - g_sim) / denom))
