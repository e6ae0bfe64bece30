from __future__ import annotations

import numpy as np
import pytest

from cotsuav.errors import ConfigError
from cotsuav.vehicles import BuiltinParams, BuiltinVehicle, ModelVehicle, make_vehicle

from .conftest import first_order

QUIET = BuiltinParams(vel_noise_mps=0.0, pos_noise_m=0.0)


def _fly(v, cmd, steps):
    v.reset()
    v.command(cmd)
    return np.array([v.step().velocity for _ in range(steps)])


def test_batch_equals_single_vehicles():
    cmds = np.array([[1.0, 0, 0], [0, -2.0, 0], [0, 0, 0.5]])
    batch = _fly(BuiltinVehicle(n=3, params=QUIET), cmds, 200)
    for i in range(3):
        single = _fly(BuiltinVehicle(n=1, params=QUIET), cmds[i], 200)
        np.testing.assert_allclose(batch[:, i], single[:, 0], atol=1e-12)


def test_steady_state_gain_and_delay_of_the_default_vehicle():
    v = BuiltinVehicle(params=QUIET)
    vel = _fly(v, [1.0, 1.0, 1.0], 1500)[:, 0]
    # PI stabilizer: the final value is the maker's command scaling.
    np.testing.assert_allclose(vel[-1], QUIET.stabilizer_gain, rtol=1e-3)
    delay_steps = int(round(QUIET.delay_s / QUIET.dt))
    # The command acts after the transport delay: exactly delay_steps samples still at rest.
    assert np.all(vel[:delay_steps] == 0.0)
    assert np.all(vel[delay_steps] > 0.0)
    # The slight overshoot the paper saw (the PI's slow pole-zero pair): a few per cent.
    overshoot = vel.max(axis=0) / vel[-1] - 1
    assert np.all((overshoot > 0.01) & (overshoot < 0.10))
    # Nearly first order: 63 % of the final value after about tau (from the end of the dead
    # time), tau = 0.75 s on x/y and 0.30 s on z.
    t63 = (np.argmax(vel >= 0.632 * vel[-1], axis=0) * QUIET.dt) - QUIET.delay_s
    np.testing.assert_allclose(t63, [0.75, 0.75, 0.30], atol=0.06)


def test_payload_slows_the_vehicle_the_stabilizer_does_not_know():
    v = BuiltinVehicle(params=QUIET)
    light = _fly(v, [1.0, 0, 0], 100)[:, 0, 0]
    v.set_payload(2.0)
    heavy = _fly(v, [1.0, 0, 0], 100)[:, 0, 0]
    assert heavy[30] < 0.85 * light[30]
    assert v.payload[0] == 2.0
    # On z the unknown weight makes the vehicle sink while the integrator catches up.
    sink = _fly(v, [0, 0, 0], 200)[:, 0, 2]
    assert sink.min() < -0.3


def test_wind_pushes_downwind_at_zero_command():
    v = BuiltinVehicle(params=QUIET)
    v.reset()
    v.set_wind([0.0, 3.0, 0.0])  # wind blowing towards North
    for _ in range(150):
        s = v.step()
    assert s.position[0, 1] > 0.1
    assert abs(s.position[0, 0]) < 1e-9


def test_nan_command_is_a_hold():
    v = BuiltinVehicle(params=QUIET)
    vel = _fly(v, [np.nan, np.nan, np.nan], 100)
    assert np.all(vel == 0.0)


def test_saturation_limits_the_command():
    v = ModelVehicle({a: first_order(1.0, 0.1) for a in "xyz"}, max_cmd_mps=(2.0, 2.0, 1.0))
    vel = _fly(v, [10.0, -10.0, 10.0], 200)
    np.testing.assert_allclose(vel[-1, 0], [2.0, -2.0, 1.0], rtol=1e-6)


def test_noise_is_seeded():
    a = _fly(BuiltinVehicle(seed=4), [1, 0, 0], 50)
    b = _fly(BuiltinVehicle(seed=4), [1, 0, 0], 50)
    c = _fly(BuiltinVehicle(seed=5), [1, 0, 0], 50)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3


def test_unknown_vehicle_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown vehicle"):
        make_vehicle("nope")


def test_model_vehicle_takes_transfer_functions_not_a_file(tmp_path):
    with pytest.raises(ConfigError, match="mapping axis -> transfer function"):
        make_vehicle("model", models=str(tmp_path / "model.json"))
    v = make_vehicle("model", models={a: first_order(1.0, 0.1) for a in "xyz"})
    v.reset()
    v.command(np.array([[1.0, 0.0, 0.0]]))
    for _ in range(50):  # 1 s, ten time constants
        s = v.step()
    assert abs(s.velocity[0, 0] - 1.0) < 0.01
