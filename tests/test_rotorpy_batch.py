"""The batched ``rotorpy`` backend: stock RotorPy's physics, RotorPyVehicle's vehicle."""

from __future__ import annotations

import numpy as np
import pytest
from rotorpy.vehicles.multirotor import Multirotor

from cotsuav.errors import ConfigError
from cotsuav.experiments import Campaign
from cotsuav.experiments.runner import acquire
from cotsuav.identification import ModelIdentifier
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.rotorpy_batch import RotorPyBatchVehicle
from cotsuav.vehicles.rotorpy_params import DEFAULT_ROTORPY_PARAMS
from cotsuav.vehicles.rotorpy_vehicle import CommandShaper, RotorPyVehicle, desaturate

QUIET = DEFAULT_ROTORPY_PARAMS.with_noise()
#: Three cases flown side by side: wind (m/s), payload (kg) from the start, payload after
#: PICKUP_S, and a command per case (functions of time, m/s).
WINDS = np.array([[2.0, -1.0, 0.0], [0.0, 4.0, 0.5], [-3.0, 0.0, 0.0]])
PAYLOAD_0 = np.array([0.0, 2.0, 0.0])
PAYLOAD_1 = np.array([0.0, 2.0, 1.0])  # case 2 picks up 1 kg in flight
PICKUP_S = 5.0
SECONDS = 12.0


def _commands(t: float) -> np.ndarray:
    """Velocity commands (m/s, ENU) of the three cases at ``t``, shape (3, 3)."""
    return np.array(
        [
            [3.0 if 1.0 <= t < 7.0 else -1.0 if t >= 7.0 else 0.0, 1.5 * np.sin(2.0 * t), 0.0],
            # Hard steps: the mixer saturates and gives up yaw, then roll/pitch.
            [8.0 if t < 4.0 else -8.0, 0.0, 2.0 if 2.0 <= t < 6.0 else -1.0],
            [np.sin(0.8 * t), -2.0 if t >= 3.0 else 0.0, 1.0 if t < 8.0 else -2.0],
        ]
    )


def _stock(case: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Case ``case`` on stock RotorPy: ``Multirotor.step`` (solve_ivp) with RotorPyVehicle's
    stabilizer (shaper, cmd_vel on the nominal mass, yaw-first mixer) at its control rate."""
    p = QUIET
    stabilizer = Multirotor(p.quad_params(), control_abstraction="cmd_vel", aero=True)

    def plant(payload: float) -> Multirotor:
        qp = p.quad_params(payload)
        return Multirotor(qp, control_abstraction="cmd_motor_speeds", aero=True)

    quad = plant(PAYLOAD_0[case])
    shaper = CommandShaper(p)
    wind = WINDS[case]
    state = {
        "x": np.zeros(3),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": wind.copy(),
        "rotor_speeds": np.full(4, p.hover_rotor_speed(PAYLOAD_0[case])),
    }
    h = p.dt / p.substeps
    pos, vel = np.empty((steps, 3)), np.empty((steps, 3))
    for k in range(steps):
        if k == int(round(PICKUP_S / p.dt)):
            quad = plant(PAYLOAD_1[case])
        cmd = _commands(k * p.dt)[case]
        for _ in range(p.substeps):
            v_sp = shaper.setpoint(cmd, state["v"], h)
            speeds = desaturate(stabilizer, stabilizer.get_cmd_motor_speeds(state, {"cmd_v": v_sp}))
            state = quad.step(state, {"cmd_motor_speeds": speeds}, h)
            state["wind"] = wind.copy()
        pos[k], vel[k] = state["x"], state["v"]
    return pos, vel


def _batch(steps: int) -> tuple[np.ndarray, np.ndarray]:
    v = RotorPyBatchVehicle(QUIET, n=3)
    v.set_wind(WINDS)
    v.set_payload(PAYLOAD_0)
    v.reset()
    pos, vel = np.empty((steps, 3, 3)), np.empty((steps, 3, 3))
    for k in range(steps):
        if k == int(round(PICKUP_S / v.dt)):
            v.set_payload(PAYLOAD_1)
        v.command(_commands(k * v.dt))
        v.step()
        pos[k], vel[k] = v.true_position, v.true_velocity
    return pos, vel


def test_batch_matches_stock_rotorpy_vehicle_by_vehicle():
    steps = int(round(SECONDS / QUIET.dt))
    pos, vel = _batch(steps)
    for case in range(3):
        ref_pos, ref_vel = _stock(case, steps)
        dp = np.linalg.norm(pos[:, case] - ref_pos, axis=1).max()
        dv = np.linalg.norm(vel[:, case] - ref_vel, axis=1).max()
        # Fixed-step RK4 against solve_ivp's adaptive RK45: measured 0.18-0.45 mm and
        # 0.55-0.65 mm/s over 24-73 m of flight. Ignoring the payload's inertia or its shift
        # of the centre of mass gives 3.6-205 mm and 6.7-139 mm/s on the laden cases.
        assert dp < 2e-3, f"case {case}: position differs by {dp * 1e3:.2f} mm"
        assert dv < 5e-3, f"case {case}: velocity differs by {dv * 1e3:.2f} mm/s"
        assert np.linalg.norm(ref_pos[-1]) > 5.0  # a real manoeuvre, not a hover
    # The cases really differ from each other, by far more than the tolerance.
    assert np.abs(pos[-1, 0] - pos[-1, 1]).max() > 1.0


def _pair(batch: RotorPyBatchVehicle, singles: list[RotorPyVehicle], steps: int, cmd) -> None:
    for k in range(steps):
        c = cmd(k * batch.dt)
        batch.command(c)
        sb = batch.step()
        for i, v in enumerate(singles):
            v.command(c[i] if np.ndim(c) == 2 else c)
            s = v.step()
            np.testing.assert_allclose(sb.position[i], s.position[0], rtol=0, atol=1e-9)
            np.testing.assert_allclose(sb.velocity[i], s.velocity[0], rtol=0, atol=1e-9)


def test_n1_agrees_with_rotorpy_vehicle_noise_payload_and_wind_included():
    a, b = RotorPyVehicle(seed=9), RotorPyBatchVehicle(seed=9, n=1)
    for v in (a, b):
        v.set_wind([1.0, 2.0, 0.0])
        v.reset(position=[1.0, -2.0, 3.0])
    _pair(b, [a], 100, lambda t: [6.0, -4.0, 3.0])  # hard: the mixer saturates
    for v in (a, b):
        v.set_payload(2.0)
    _pair(b, [a], 150, lambda t: [np.nan, 2.0 * np.sin(3.0 * t), -1.0])
    np.testing.assert_allclose(b.acceleration, a.acceleration, atol=1e-7)
    np.testing.assert_allclose(b.attitude, a.attitude, atol=1e-10)
    np.testing.assert_allclose(b.rotor_speeds, a.rotor_speeds, atol=1e-7)
    np.testing.assert_allclose(b.true_position, a.true_position, atol=1e-9)
    assert b.t == pytest.approx(a.t) and b.dt == a.dt


def test_each_vehicle_of_a_batch_is_its_own_rotorpy_vehicle():
    singles = [RotorPyVehicle(QUIET), RotorPyVehicle(QUIET)]
    batch = RotorPyBatchVehicle(QUIET, n=2)
    winds = np.array([[0.0, 3.0, 0.0], [-2.0, 0.0, 0.0]])
    batch.set_wind(winds)
    batch.set_payload([1.5, 0.0])
    for i, v in enumerate(singles):
        v.set_wind(winds[i])
        v.set_payload([1.5, 0.0][i])
    _pair(batch, singles, 150, lambda t: np.array([[2.0, 0.0, 1.0], [0.0, -3.0, -0.5]]))


def _fly(v: RotorPyBatchVehicle, cmd, seconds: float) -> np.ndarray:
    """True velocity after each step while ``cmd`` is held, shape (steps, n, 3)."""
    v.command(cmd)
    out = np.empty((int(round(seconds / v.dt)), v.n, 3))
    for k in range(len(out)):
        v.step()
        out[k] = v.true_velocity
    return out


def test_nan_holds_per_vehicle_and_axis_and_commands_saturate():
    v = RotorPyBatchVehicle(QUIET, n=3)
    v.reset()
    zmax = QUIET.max_cmd_mps[2]
    vel = _fly(v, [[np.nan] * 3, [2.0, np.nan, 0.0], [0.0, 0.0, 5 * zmax]], 2.0)
    assert np.abs(vel[:, 0]).max() < 1e-6  # all NaN: hold
    assert np.abs(vel[:, 1, 1]).max() < 1e-3 and vel[-1, 1, 0] > 1.5  # NaN on y only
    at_limit = RotorPyBatchVehicle(QUIET, n=1)
    np.testing.assert_array_equal(_fly(at_limit, [0.0, 0.0, zmax], 2.0)[:, 0], vel[:, 2])


def test_unknown_payload_makes_it_slow_and_sink_until_the_trim_learns():
    v = RotorPyBatchVehicle(QUIET, n=2)
    v.set_payload([0.0, 2.0])
    np.testing.assert_array_equal(v.payload, [0.0, 2.0])
    v.reset()
    np.testing.assert_allclose(
        v.rotor_speeds[:, 0], [QUIET.hover_rotor_speed(0.0), QUIET.hover_rotor_speed(2.0)]
    )
    vel = _fly(v, [2.0, 0.0, 0.0], 3.0)
    light, heavy = vel[:, 0], vel[:, 1]
    k = int(0.6 / v.dt)
    assert heavy[k, 0] < 0.92 * light[k, 0]  # the stabilizer asks for the nominal mass's force
    assert np.abs(light[:, 2]).max() < 0.05
    assert heavy[:, 2].min() < -0.3  # sinks: the stabilizer does not know the weight
    hold = _fly(v, [0.0, 0.0, 0.0], 10.0)
    assert np.abs(hold[-1]).max() < 0.02  # the integral trim has learned it
    with pytest.raises(ValueError):
        v.set_payload([0.0, -1.0])


def test_interface_shapes_noise_seed_and_registration():
    v = make_vehicle("rotorpy-batch", n=4, seed=3)
    assert isinstance(v, RotorPyBatchVehicle) and v.n == 4 and v.dt == pytest.approx(0.02)
    s = v.reset(position=[1.0, 2.0, 3.0])
    assert s.position.shape == (4, 3) and s.velocity.shape == (4, 3) and s.t == 0.0
    np.testing.assert_allclose(v.true_position, np.tile([1.0, 2.0, 3.0], (4, 1)))
    s = v.step()
    assert v.read() is s and s.t == pytest.approx(0.02)
    assert v.acceleration.shape == (4, 3) and np.abs(v.acceleration).max() < 1e-6
    assert np.abs(s.velocity - v.true_velocity).max() > 1e-3  # measurement noise, seeded
    w = make_vehicle("rotorpy-batch", n=4, seed=3)
    w.reset(position=[1.0, 2.0, 3.0])
    np.testing.assert_array_equal(w.step().velocity, s.velocity)
    with pytest.raises(ConfigError):
        RotorPyBatchVehicle(n=0)


def test_a_short_campaign_flown_as_one_batch_identifies_the_documented_time_constants():
    """``rotorpy-batch`` is a batched backend: the campaign runner flies every run at once."""
    short = Campaign(
        axes=("x", "z"),
        omegas=tuple(np.geomspace(0.4, 15.0, 6).round(4)),
        sine_amplitudes_xy=(2.0,),
        sine_amplitudes_z=(1.0,),
        step_heights_xy=(2.0,),
        step_heights_z=(1.0,),
        settle_s=3.0,
        periods=2,
        min_sine_s=5.0,
        step_at_s=0.5,
        step_hold_s=5.0,
    )
    df = acquire(short, vehicle="rotorpy-batch", seed=11)
    assert df["run"].nunique() == len(short.experiments())
    axes = ModelIdentifier(settle_s=short.settle_s).fit(df).model_["axes"]
    # The ranges the default vehicle is designed into (rotorpy_params: x/y 0.5-0.9 s, z 0.2-0.4 s).
    assert 0.5 <= axes["x"]["time_constant_s"] <= 0.9
    assert 0.2 <= axes["z"]["time_constant_s"] <= 0.4
    for a in ("x", "z"):
        assert 0.8 < axes[a]["gain"] < 1.1
