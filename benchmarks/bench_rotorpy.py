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

Then the batched backend, :class:`~cotsuav.vehicles.rotorpy_batch.RotorPyBatchVehicle`, for
``n`` in :data:`BATCH_SIZES`: every vehicle of the batch flies the same case (the cost does not
depend on what they fly: the arithmetic is the same for every vehicle, and the mixer's
saturated branch is computed for the whole batch when any vehicle needs it). It prints the
cost per vehicle, its ratio to the stock step measured above, and the largest difference of
any vehicle's trajectory to stock ``Multirotor.step`` flown with the backends' own stabilizer
and mixer (the stock run above uses RotorPy's ``cmd_vel`` allocation, which clips each motor
instead of giving up yaw first, so it differs where the motors saturate). Everything runs
in one process pinned to one core, with one BLAS/OpenMP thread.

    python benchmarks/bench_rotorpy.py
"""

from __future__ import annotations

import os

# Per vehicle on one core: no thread pool on either side (set before numpy is imported).
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import time  # noqa: E402

import numpy as np  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402

from cotsuav.vehicles.rotorpy_batch import RotorPyBatchVehicle  # noqa: E402
from cotsuav.vehicles.rotorpy_params import DEFAULT_ROTORPY_PARAMS, RotorPyParams  # noqa: E402
from cotsuav.vehicles.rotorpy_vehicle import (  # noqa: E402
    CommandShaper,
    RotorPyVehicle,
    desaturate,
)

DURATION_S = 20.0
REPEAT = 3
WIND = np.array([2.0, -1.0, 0.0])
#: Batch sizes of the batched backend.
BATCH_SIZES = (1, 10, 50, 200)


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


def fly_stock_mixer(p: RotorPyParams, steps: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Stock ``Multirotor.step`` driven by the backends' stabilizer: the shaper, RotorPy's
    ``cmd_vel`` controller on a nominal ``Multirotor`` and cotsuav's yaw-first mixer."""
    stabilizer = Multirotor(p.quad_params(), control_abstraction="cmd_vel", aero=True)
    quad = Multirotor(p.quad_params(), control_abstraction="cmd_motor_speeds", aero=True)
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
            speeds = desaturate(stabilizer, stabilizer.get_cmd_motor_speeds(state, {"cmd_v": v_sp}))
            state = quad.step(state, {"cmd_motor_speeds": speeds}, h)
            state["wind"] = WIND.copy()
        pos[k], vel[k] = state["x"], state["v"]
    return pos, vel, time.perf_counter() - t0


def fly_batch(p: RotorPyParams, steps: int, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``n`` vehicles of the batched backend, each flying the manoeuvre; ``(steps, n, 3)``."""
    v = RotorPyBatchVehicle(p, n=n)
    v.set_wind(WIND)
    v.reset()
    pos, vel = np.empty((steps, n, 3)), np.empty((steps, n, 3))
    t0 = time.perf_counter()
    for k in range(steps):
        v.command(manoeuvre(k * p.dt))
        v.step()
        pos[k], vel[k] = v.true_position, v.true_velocity
    return pos, vel, time.perf_counter() - t0


def _max_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance between two trajectories (any vehicle, any step), in mm (or mm/s)."""
    return float(np.linalg.norm(a - b, axis=-1).max() * 1e3)


def main() -> None:
    if hasattr(os, "sched_setaffinity"):  # one core, for both sides of the ratio
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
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
    pos_m, vel_m, t_m = fly_stock_mixer(p, steps)
    print(
        f"stock Multirotor.step with the backends' stabilizer and mixer: {steps / t_m:8.0f} "
        f"steps/s; cotsuav rotorpy backend differs by {_max_diff(pos_a, pos_m):.2f} mm, "
        f"{_max_diff(vel_a, vel_m):.2f} mm/s"
    )
    per_step_stock = t_b / steps
    print(
        f"batched rotorpy backend (numpy), per vehicle against stock Multirotor.step "
        f"({per_step_stock * 1e6:.0f} us/step), one core:"
    )
    print("     n   ms/step  us/vehicle-step  stock/batch per vehicle  max dpos mm  max dvel mm/s")
    fly_batch(p, 50, 10)  # warm-up
    for n in BATCH_SIZES:
        pos_n, vel_n, t_n = min((fly_batch(p, steps, n) for _ in range(REPEAT)), key=lambda r: r[2])
        per_vehicle = t_n / steps / n
        print(
            f"{n:6d} {t_n / steps * 1e3:9.3f} {per_vehicle * 1e6:16.1f} "
            f"{per_step_stock / per_vehicle:23.1f}x "
            f"{_max_diff(pos_n, pos_m[:, None]):12.2f} {_max_diff(vel_n, vel_m[:, None]):14.2f}"
        )


if __name__ == "__main__":
    main()
