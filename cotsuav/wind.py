"""Wind: a mean wind plus Dryden turbulence (MIL-F-8785C, low-altitude form).

The one wind model of the project; every vehicle backend takes its samples through
:meth:`~cotsuav.vehicles.base.Vehicle.set_wind`.

Conventions
-----------
* ``direction_deg`` is where the wind blows **from**, clockwise from North (meteorological),
  so 0 deg is a North wind blowing towards the South: air velocity ``(0, -W, 0)`` in ENU.
* Turbulence components: ``u`` along the mean wind, ``v`` across it, ``w`` vertical.

Dryden low-altitude model (h < 1000 ft, h in ft inside the formulas)::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    H_u(s) ~ 1 / (1 + (L_u/V) s)
    H_v(s) ~ (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2     (same form for w)

``W20`` is the wind speed at 20 ft; here ``W20 = intensity * mean speed`` (``intensity`` 1 by
default, 0 for no gusts). ``V`` is the speed at which the frozen turbulence field passes the
vehicle: a hovering multirotor sees it carried by the mean wind, so ``V = max(W, 1 m/s)``.
Each filter is discretised exactly (zero-order hold) and scaled so that its stationary output
standard deviation is exactly ``sigma`` (from the discrete Lyapunov equation), which fixes the
intensity independently of the time step.
"""

from __future__ import annotations

import numpy as np

FT = 0.3048
MIN_ALTITUDE_FT = 10.0
MIN_TRANSPORT_SPEED = 1.0


def dryden_parameters(altitude_m: float, w20_mps: float) -> dict[str, tuple[float, float]]:
    """``{component: (sigma m/s, length scale m)}`` for ``u``, ``v``, ``w``."""
    h = max(altitude_m / FT, MIN_ALTITUDE_FT)
    denom = 0.177 + 0.000823 * h
    l_uv = h / denom**1.2 * FT
    l_w = h * FT
    sigma_w = 0.1 * w20_mps
    sigma_uv = sigma_w / denom**0.4
    return {"u": (sigma_uv, l_uv), "v": (sigma_uv, l_uv), "w": (sigma_w, l_w)}


def _shaping_filters(component: str, taus: np.ndarray) -> tuple[np.ndarray, ...]:
    """Continuous ``(A, B, C)`` of the Dryden shaping filter for each ``tau = L / V``.

    ``u``: ``1 / (1 + tau s)``; ``v`` and ``w``: ``(1 + sqrt(3) tau s) / (1 + tau s)^2``, in
    controllable canonical form, stacked over the batch.
    """
    n = len(taus)
    if component == "u":
        return (-1.0 / taus).reshape(n, 1, 1), np.ones((n, 1)), (1.0 / taus).reshape(n, 1)
    a = np.zeros((n, 2, 2))
    a[:, 0, 1] = 1.0
    a[:, 1, 0] = -1.0 / taus**2
    a[:, 1, 1] = -2.0 / taus
    b = np.tile([0.0, 1.0], (n, 1))
    c = np.column_stack([1.0 / taus**2, np.sqrt(3.0) / taus])
    return a, b, c


def _discrete_filters(
    component: str, altitude_m: float, w20: np.ndarray, speed: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ZOH filters of one component for the whole batch, scaled to their sigma.

    Returns ``A (n,k,k)``, ``B (n,k)`` and ``C (n,k)`` (no direct feed-through under ZOH).
    """
    n = len(speed)
    params = [dryden_parameters(altitude_m, float(w)) for w in w20]
    sigma = np.array([p[component][0] for p in params])
    length = np.array([p[component][1] for p in params])
    a, b, c = _shaping_filters(component, length / np.maximum(speed, MIN_TRANSPORT_SPEED))
    k = a.shape[1]
    # Exact ZOH in closed form: both filters have one (double) pole at -1/tau, so
    # exp(A t) = exp(-t/tau) ((1 + t/tau) I + t A) for the second order and exp(-t/tau) for the
    # first; Bd = A^-1 (Ad - I) B.
    taus = length / np.maximum(speed, MIN_TRANSPORT_SPEED)
    decay = np.exp(-dt / taus)[:, None, None]
    if k == 1:
        ad = decay
    else:
        ad = decay * ((1 + dt / taus)[:, None, None] * np.eye(2) + dt * a)
    bd = np.linalg.solve(a, np.einsum("nij,nj->ni", ad - np.eye(k), b)[..., None])[..., 0]
    # Stationary covariance P = Ad P Ad' + Bd Bd', solved for the batch via Kronecker products.
    kron = np.einsum("nij,nkl->nikjl", ad, ad).reshape(n, k * k, k * k)
    rhs = np.einsum("ni,nj->nij", bd, bd).reshape(n, k * k)
    cov = np.linalg.solve(np.eye(k * k) - kron, rhs[..., None])[..., 0].reshape(n, k, k)
    std = np.sqrt(np.einsum("ni,nij,nj->n", c, cov, c))
    scale = np.divide(sigma, std, out=np.zeros(n), where=std > 0)
    return ad, bd, c * scale[:, None], cov


class DrydenWind:
    """Mean wind plus Dryden gusts for a batch of ``n`` vehicles, sampled every ``dt``.

    Parameters
    ----------
    speed_mps : float
        Mean wind speed (m/s).
    direction_deg : float
        Direction the wind blows from, degrees clockwise from North.
    n : int
        Vehicles in the batch (each gets its own gusts).
    dt : float
        Sample period (s).
    altitude_m : float
        Altitude for the turbulence scales (m); clamped below at 10 ft.
    intensity : float or array of shape (n,)
        ``W20`` over the mean speed; 0 for a steady wind.
    seed : int, optional
        Seed of the white noise driving the filters.
    """

    def __init__(
        self,
        speed_mps: float | np.ndarray,
        direction_deg: float | np.ndarray = 0.0,
        n: int = 1,
        dt: float = 0.02,
        altitude_m: float = 3.0,
        intensity: float | np.ndarray = 1.0,
        seed: int | np.random.SeedSequence | None = None,
    ) -> None:
        self.n, self.dt = n, dt
        speed = np.broadcast_to(np.asarray(speed_mps, float), (n,))
        theta = np.radians(np.broadcast_to(np.asarray(direction_deg, float), (n,)))
        # Unit vector the wind blows towards (ENU), and the horizontal normal to it.
        self._along = np.column_stack([-np.sin(theta), -np.cos(theta), np.zeros(n)])
        self._across = np.column_stack([-self._along[:, 1], self._along[:, 0], np.zeros(n)])
        self.mean = self._along * speed[:, None]
        self._rng = np.random.default_rng(seed)
        w20 = np.broadcast_to(np.asarray(intensity, float), (n,)) * speed
        # Per component, the filters of all vehicles stacked: A (n,k,k), B (n,k), C (n,k).
        filters = [_discrete_filters(c, altitude_m, w20, speed, dt) for c in "uvw"]
        self._filters = [f[:3] for f in filters]
        # Start in the stationary distribution: a gust field is already there when the flight
        # begins (from zero, the slow along-wind filter would take tens of seconds to build up).
        self._x = []
        for _, b, _, cov in filters:
            k = b.shape[1]
            chol = np.linalg.cholesky(cov + 1e-12 * np.eye(k))
            self._x.append(np.einsum("nij,nj->ni", chol, self._rng.standard_normal((n, k))))
        self.gust = np.zeros((n, 3))

    def step(self) -> np.ndarray:
        """Advance one ``dt`` and return the air velocity (m/s, ENU), shape ``(n, 3)``."""
        noise = self._rng.standard_normal((self.n, 3))
        uvw = np.empty((self.n, 3))
        for j, (a, b, c) in enumerate(self._filters):
            x = self._x[j]
            uvw[:, j] = np.einsum("nk,nk->n", c, x)
            self._x[j] = np.einsum("nij,nj->ni", a, x) + b * noise[:, [j]]
        self.gust = (
            uvw[:, [0]] * self._along + uvw[:, [1]] * self._across + uvw[:, [2]] * np.eye(3)[2]
        )
        return self.mean + self.gust
