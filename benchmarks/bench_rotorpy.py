"""Speed and agreement of the ``rotorpy`` backend against stock RotorPy stepping.

Both fly the same 20 s manoeuvre (steps and a sine on every axis, in a steady wind) with the
same stabilizer and the same 100 Hz control rate; they differ only in how the physics is
advanced between stabilizer updates:

* **cotsuav** -- :class:`~cotsuav.vehicles.rotorpy_vehicle.RotorPyVehicle`: one RK4 step over
  RotorPy's ``Multirotor._s_dot_fn``;
* **stock** -- RotorPy's ``Multirotor.step`` (its own ``cmd_vel`` controller, then
  ``scipy.integrate.solve_ivp``, RK45 by default).

Prints the steps per second (one step = one 20 ms sample) of each, best of three, the ratio,
and the largest position and velocity difference between the two trajectories.

    python benchmarks/bench_rotorpy.py
"""

from __future__ import annotations

import time

import numpy as np
from rotorpy.vehicles.multirotor import Multirotor

from cotsuav.vehicles.rotorpy_params import DEFAULT_ROTORPY_PARAMS, RotorPyParams
from cotsuav.vehicles.rotorpy_vehicle import CommandShaper, RotorPyVehicle

DURATION_S = 20.0
REPEAT = 3
WIND = np.array([2.0, -1.0, 0.0])


def manoeuvre(t: float) -> np.ndarray:
    """Velocity command (m/s, ENU) at time ``t``: steps on x and z, a sine on y."""
    return np.array(
        [
            3.0 if 1.0 <= t < 9.0 else -1.0 if t >= 9.0 else 0.0,
            1.5 * np.sin(2.0 * t) if t >= 4.0 else 0.0,
            1.0 if 6.0 <= t < 12.0 else -0.5 if t >= 12.0 else 0.0,
        ]
    )


def fly_cotsuav(p: RotorPyParams, steps: int) -> tuple[np.ndarray, np.ndarray, float]:
    v = RotorPyVehicle(p)
    v.set_wind(WIND)
    v.reset()
    pos, vel = np.empty((steps, 3)), np.empty((steps, 3))
    t0 = time.perf_counter()
    for k in range(steps):
        v.command(manoeuvre(k * p.dt))
        v.step()
        pos[k], vel[k] = v.true_position[0], v.true_velocity[0]
    return pos, vel, time.perf_counter() - t0


def fly_stock(p: RotorPyParams, steps: int) -> tuple[np.ndarray, np.ndarray, float]:
    quad = Multirotor(p.quad_params(), control_abstraction="cmd_vel", aero=True)
    shaper = CommandShaper(p)
    state = {
        "x": np.zeros(3),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": WIND.copy(),
        "rotor_speeds": np.full(4, p.hover_rotor_speed()),
    }
    h = p.dt / p.substeps
    pos, vel = np.empty((steps, 3)), np.empty((steps, 3))
    t0 = time.perf_counter()
    for k in range(steps):
        cmd = manoeuvre(k * p.dt)
        for _ in range(p.substeps):
            v_sp = shaper.setpoint(cmd, state["v"], h)
            state = quad.step(state, {"cmd_v": v_sp}, h)
            state["wind"] = WIND.copy()
        pos[k], vel[k] = state["x"], state["v"]
    return pos, vel, time.perf_counter() - t0


def main() -> None:
    p = DEFAULT_ROTORPY_PARAMS.with_noise()
    steps = int(round(DURATION_S / p.dt))
    fly_cotsuav(p, 50)  # warm-up: imports and first-call caches out of the timing
    # Best of REPEAT: the machine is shared, the fastest run is the least disturbed one.
    pos_a, vel_a, t_a = min((fly_cotsuav(p, steps) for _ in range(REPEAT)), key=lambda r: r[2])
    pos_b, vel_b, t_b = min((fly_stock(p, steps) for _ in range(REPEAT)), key=lambda r: r[2])
    dp = np.linalg.norm(pos_a - pos_b, axis=1)
    dv = np.linalg.norm(vel_a - vel_b, axis=1)
    travel = float(np.linalg.norm(pos_b[-1]))
    print(
        f"manoeuvre: {DURATION_S:g} s simulated, {steps} steps of {p.dt * 1e3:g} ms, "
        f"{p.substeps} stabilizer updates per step"
    )
    print(
        f"cotsuav rotorpy backend (RK4): {steps / t_a:8.0f} steps/s "
        f"({t_a / DURATION_S:.3f} s per simulated s)"
    )
    print(
        f"stock Multirotor.step (solve_ivp): {steps / t_b:8.0f} steps/s "
        f"({t_b / DURATION_S:.3f} s per simulated s)"
    )
    print(f"speed-up: {t_b / t_a:.1f}x")
    print(
        f"trajectory difference: position max {dp.max() * 1e3:.2f} mm "
        f"(over {travel:.1f} m travelled), velocity max {dv.max() * 1e3:.2f} mm/s"
    )


if __name__ == "__main__":
    main()
