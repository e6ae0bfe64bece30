"""The least of an error table over a grid of (acceleration, jerk) limits, refined between the
grid points, and the valley of near-equal errors around it (:mod:`.limits` fills the tables
by simulating the runs; this module only reads them)."""

from __future__ import annotations

import numpy as np


def valley_estimate(
    total: np.ndarray, accels: np.ndarray, jerks: np.ndarray, ratio: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The least-error limits and the valley around them, for each of a stack of error tables.

    ``total`` (k, na, nj) are summed squared errors over ``accels`` (na,) x ``jerks`` (nj,),
    the jerk given as any positive increasing measure of it (:mod:`.limits`: the rate
    ``j / a``), ``inf`` last. Returns the acceleration (k,), that jerk measure (k,; ``inf``:
    none), the valley's ends (k, 2: the accelerations whose best jerk is within ``ratio`` of
    the least error, one connected stretch) and the fraction (k,) by which that jerk lowers
    the error at that acceleration against no jerk limit.
    """
    profile = total.min(axis=2)  # (k, na)
    best = profile.min(axis=1, keepdims=True)
    inside = profile <= ratio * best
    log_a = np.log(accels)
    # The valley around the least error (one connected stretch of the grid), its ends
    # between the grid points where the profile crosses the threshold.
    idx = np.arange(len(accels))
    low = np.argmin(profile, axis=1)[:, None]
    out_left = np.where(~inside & (idx < low), idx, -1).max(axis=1)
    out_right = np.where(~inside & (idx > low), idx, len(accels)).min(axis=1)
    first, last = out_left + 1, out_right - 1
    ends = np.stack(
        [
            crossing(log_a, profile, ratio * best[:, 0], first, -1),
            crossing(log_a, profile, ratio * best[:, 0], last, +1),
        ],
        axis=1,
    )
    # The estimate: the least error, refined by a parabola in log a.
    est = parabola(log_a, profile, low[:, 0])
    # The jerk there: the error table read between the two nearest accelerations.
    i = np.clip(np.searchsorted(log_a, est) - 1, 0, len(accels) - 2)
    w = np.clip((est - log_a[i]) / (log_a[i + 1] - log_a[i]), 0.0, 1.0)
    rows = np.arange(len(total))
    at_est = (1 - w[:, None]) * total[rows, i] + w[:, None] * total[rows, i + 1]  # (k, nj)
    ij = np.argmin(at_est, axis=1)
    jerk = jerks[ij].astype(float)
    finite = np.isfinite(jerk)
    if finite.any():  # the parabola over the finite jerks only (inf is not on the log axis)
        nf = int(np.isfinite(jerks).sum())
        ij_f = np.minimum(ij, nf - 1)
        refined = np.exp(parabola(np.log(jerks[:nf]), at_est[:, :nf], ij_f))
        jerk = np.where(finite, refined, jerk)
    least, none = at_est[rows, ij], at_est[:, -1] if np.isinf(jerks[-1]) else at_est[rows, ij]
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(none > 0, 1.0 - least / none, 0.0)
    return np.exp(est), jerk, np.exp(ends), gain


def crossing(x: np.ndarray, y: np.ndarray, level: np.ndarray, i: np.ndarray, side: int):
    """Where row ``y[k]`` crosses ``level[k]`` between index ``i[k]`` (inside) and its
    neighbour on ``side`` (outside), linearly in ``x``; ``x[i]`` at the grid's edge."""
    rows = np.arange(len(y))
    j = np.clip(i + side, 0, len(x) - 1)
    y_in, y_out = y[rows, i], y[rows, j]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(j != i, (level - y_in) / (y_out - y_in), 0.0)
    return x[i] + np.clip(np.nan_to_num(frac), 0.0, 1.0) * (x[j] - x[i])


def parabola(x: np.ndarray, y: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Minimum of the parabola through the three points of each row of ``y`` (over ``x``)
    around index ``i`` of that row; ``x[i]`` at an edge or where it opens downward."""
    n = len(x)
    mid = np.clip(i, 1, n - 2) if n >= 3 else i
    if n < 3:
        return x[i]
    rows = np.arange(len(y))
    x0, x1, x2 = x[mid - 1], x[mid], x[mid + 1]
    y0, y1, y2 = y[rows, mid - 1], y[rows, mid], y[rows, mid + 1]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / den
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.clip(-b / (2 * a), x0, x2)
    inner = (i == mid) & (a > 0)
    return np.where(inner, vertex, x[i])
