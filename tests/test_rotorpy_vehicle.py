"""The ``rotorpy`` backend: hover, step timing, payload, wind, shaping, and identification."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.errors import ConfigError
from cotsuav.experiments import Campaign
from cotsuav.experiments.runner import acquire, fly_one
from cotsuav.identification import ModelIdentifier
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.rotorpy_params import DEFAULT_ROTORPY_PARAMS, GRAVITY
from cotsuav.vehicles.rotorpy_vehicle import RotorPyVehicle
from cotsuav.wind import DrydenWind

# One pytest-xdist worker for the module: its campaign fixture costs 10-30 s, once.
pytestmark = pytest.mark.xdist_group("rotorpy_vehicle")
QUIET = DEFAULT_ROTORPY_PARAMS.with_noise()
#: The paper's family of time constants (s), which the default vehicle is designed into.
TAU_RANGE_XY = (0.5, 0.9)
TAU_RANGE_Z = (0.2, 0.4)


def _fly(v: RotorPyVehicle, cmd, seconds: float) -> np.ndarray:
    """True velocity after each step while ``cmd`` is held, shape (steps, 3)."""
    v.command(cmd)
    out = np.empty((int(round(seconds / v.dt)), 3))
    for k in range(len(out)):
        v.step()
        out[k] = v.true_velocity[0]
    return out


def _tilt_deg(v: RotorPyVehicle) -> float:
    qx, qy = v.attitude[0, :2]
    return float(np.degrees(2 * np.arcsin(np.hypot(qx, qy))))


def test_registered_and_one_vehicle_per_instance():
    v = make_vehicle("rotorpy", seed=1)
    assert isinstance(v, RotorPyVehicle) and v.n == 1 and v.dt == pytest.approx(0.02)
    s = v.reset(position=[1.0, 2.0, 3.0])
    assert s.position.shape == (1, 3) and s.velocity.shape == (1, 3)
    np.testing.assert_allclose(v.true_position[0], [1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="one vehicle per instance"):
        make_vehicle("rotorpy", n=2)


@pytest.mark.parametrize("payload", [0.0, 2.0])
def test_hover_is_stable_for_30_s_after_a_kick(payload):
    v = RotorPyVehicle(QUIET)
    v.set_payload(payload)
    v.reset()
    kick = _fly(v, [3.0, -2.0, 1.5], 1.0)  # a hard manoeuvre first, then let go
    hover = _fly(v, [0.0, 0.0, 0.0], 30.0)
    last = hover[-500:]  # the last 10 s
    assert np.abs(kick).max() > 1.0
    assert np.abs(last).max() < 0.01
    assert _tilt_deg(v) < 0.5
    # The rotors carry the actual mass: hover speed of the plant, not of the stabilizer's model.
    expected = np.sqrt((QUIET.mass_kg + payload) * GRAVITY / (4 * QUIET.k_eta))
    np.testing.assert_allclose(v.rotor_speeds[0], expected, rtol=0.01)


@pytest.mark.parametrize("axis, height", [(0, 1.0), (1, -2.0), (2, 1.0), (2, 3.0)])
def test_step_reaches_90_percent_within_the_documented_time(axis, height):
    v = RotorPyVehicle(QUIET)
    v.reset()
    cmd = np.zeros(3)
    cmd[axis] = height
    flown = _fly(v, cmd, 8.0)
    vel = flown[:, axis]
    final = vel[-50:].mean()
    assert final == pytest.approx(height, rel=0.06)  # unit steady-state gain, give or take drag
    t = (np.arange(len(vel)) + 1) * v.dt
    t90 = t[np.argmax(vel / final >= 0.9)]
    limit = QUIET.rise_90_s[axis]
    # Within the documented time, but a lag all the same (not a jump).
    assert 0.4 * limit < t90 <= limit
    # Nothing on the other axes worth the name.
    assert np.abs(np.delete(flown, axis, axis=1)).max() < 0.05 * abs(height)


def test_payload_changes_the_response_and_the_stabilizer_mass_stays_nominal():
    v = RotorPyVehicle(QUIET)
    v.reset()
    light = _fly(v, [2.0, 0.0, 0.0], 3.0)
    v.set_payload(2.0)
    assert v.plant.mass == pytest.approx(QUIET.mass_kg + 2.0)
    assert v.plant.inertia[0, 0] > v.stabilizer.inertia[0, 0]
    assert v.stabilizer.mass == pytest.approx(QUIET.mass_kg)  # the stabilizer is not told
    v.reset()
    heavy = _fly(v, [2.0, 0.0, 0.0], 3.0)
    # Slower on x (the stabilizer asks for the nominal mass's force) ...
    k = int(0.6 / v.dt)
    assert heavy[k, 0] < 0.92 * light[k, 0]
    # ... and on z it sinks until the integral trim has learned the weight.
    assert np.abs(light[:, 2]).max() < 0.05
    assert heavy[:, 2].min() < -0.3
    hold = _fly(v, [0.0, 0.0, 0.0], 10.0)
    assert abs(hold[-1, 2]) < 0.02
    v.set_payload(0.0)
    assert v.plant.mass == pytest.approx(QUIET.mass_kg)
    with pytest.raises(ValueError):
        v.set_payload(-1.0)


def test_steady_wind_pushes_the_vehicle_downwind_at_zero_command():
    v = RotorPyVehicle(QUIET)
    v.reset()
    v.set_wind([0.0, 4.0, 0.0])  # air moving towards North
    vel = _fly(v, [0.0, 0.0, 0.0], 3.0)
    assert v.true_position[0, 1] > 0.1
    assert abs(v.true_position[0, 0]) < 0.02
    assert vel[:, 1].max() > 0.1
    # The integral trim then wins the velocity back.
    later = _fly(v, [0.0, 0.0, 0.0], 12.0)
    assert abs(later[-1, 1]) < 0.3 * vel[:, 1].max()


def test_dryden_gusts_feed_the_vehicle_as_its_wind():
    # 5 km/h from the West (blowing towards East) with gusts, seeded; and its mean alone.
    wind = DrydenWind(5 / 3.6, direction_deg=270.0, dt=QUIET.dt, altitude_m=3.0, seed=7)
    gusty, steady = RotorPyVehicle(QUIET), RotorPyVehicle(QUIET)
    steady.set_wind(wind.mean)
    east = np.empty((250, 2))
    for k in range(len(east)):
        gusty.set_wind(wind.step())
        for i, v in enumerate((gusty, steady)):
            v.step()
            east[k, i] = v.true_position[0, 0]
    assert east[-1, 1] > 0.02 and east[-1, 0] > 0.02  # downwind, both
    assert np.abs(east[:, 0] - east[:, 1]).max() > 0.005  # the gusts moved it


def test_nan_command_holds_and_commands_saturate():
    v = RotorPyVehicle(QUIET)
    v.reset()
    held = _fly(v, [np.nan, np.nan, np.nan], 2.0)
    assert np.abs(held).max() < 1e-6
    v.reset()
    at_limit = _fly(v, [0.0, 0.0, QUIET.max_cmd_mps[2]], 2.0)
    v.reset()
    beyond = _fly(v, [0.0, 0.0, 5 * QUIET.max_cmd_mps[2]], 2.0)
    np.testing.assert_array_equal(beyond, at_limit)


def test_measurement_noise_is_seeded():
    a = RotorPyVehicle(seed=3)
    b = RotorPyVehicle(seed=3)
    c = RotorPyVehicle(seed=4)
    va = [a.step().velocity for _ in range(20)]
    vb = [b.step().velocity for _ in range(20)]
    vc = [c.step().velocity for _ in range(20)]
    np.testing.assert_array_equal(va, vb)
    assert np.abs(np.array(va) - np.array(vc)).max() > 1e-3


#: A shortened campaign: six frequencies, one amplitude, x and z (y is x by symmetry).
SHORT = Campaign(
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


@pytest.fixture(scope="module")
def short_campaign():
    calls: list[tuple[int, int]] = []
    df = acquire(
        SHORT, vehicle="rotorpy", seed=11, workers=2, progress=lambda d, n: calls.append((d, n))
    )
    return df, calls


def test_short_campaign_identifies_tau_in_the_documented_ranges(short_campaign):
    df, calls = short_campaign
    model = ModelIdentifier(settle_s=SHORT.settle_s).fit(df).model_
    x, z = model["axes"]["x"], model["axes"]["z"]
    # x/y: the attitude loop is slow enough on the 6-DOF vehicle that held-out runs may prefer
    # a second order with two real poles; its equivalent tau (2 zeta / wn) is the dominant one.
    assert z["structure"] == "first_order"
    if x["structure"] == "second_order":
        assert x["damping"] >= 1.0
        assert x["time_constants_s"][1] < 0.2 * x["time_constants_s"][0]
    assert TAU_RANGE_XY[0] <= x["time_constant_s"] <= TAU_RANGE_XY[1]
    assert TAU_RANGE_Z[0] <= z["time_constant_s"] <= TAU_RANGE_Z[1]
    for axis in (x, z):
        assert 0.8 < axis["gain"] < 1.1
    # The progress bar: monotone, ending at its total.
    done = [d for d, _ in calls]
    assert done == sorted(done) and calls[-1][0] == calls[-1][1]


def test_parallel_runs_equal_serial_runs(short_campaign):
    df, _ = short_campaign
    experiments = SHORT.experiments()
    for i in (len(experiments) - 2, len(experiments) - 1):  # the two (short) step runs
        run = fly_one("rotorpy", 11 + i, {}, experiments[i])
        logged = df[df["run"] == run.run]
        np.testing.assert_array_equal(logged["vel"].to_numpy(), run.vel)


def test_fast_descending_diagonal_move_keeps_control():
    """A descent at the acceleration limit leaves little vertical force: the lean-angle limit
    must shrink the horizontal request with it, or the vehicle tilts flat and falls."""
    from cotsuav.control import build_controller
    from cotsuav.identification import paper_model
    from cotsuav.stages import design_controller

    ctrl = design_controller(paper_model(), tune_pd_on=None)
    smc = build_controller(ctrl, "smc", "unladen")
    veh = RotorPyVehicle(seed=0)
    s = veh.reset(np.array([30.0, 40.0, 2.4]))
    target = np.array([[26.0, 25.0, 1.2]])
    heights = []
    for _ in range(500):
        veh.command(smc.command(s.position, s.velocity, target))
        s = veh.step()
        heights.append(s.position[0, 2])
    assert min(heights) > 0.6
    assert np.abs(s.position[0] - target[0]).max() < 0.1


def _identified_model_file(tmp_path):
    """The model the default rotorpy campaign identifies (README), as a model file."""
    from cotsuav.identification import write_model
    from cotsuav.identification.model_file import first_order_model

    model = {
        "axes": {
            "x": first_order_model(1.0, 0.64),
            "y": first_order_model(1.0, 0.64),
            "z": first_order_model(1.03, 0.30),
        }
    }
    path = tmp_path / "model.json"
    write_model(model, path)
    return path


def test_smc_lands_on_rotorpy_in_wind_with_a_2kg_payload(tmp_path):
    """The issue's field test on the 6-DOF vehicle, with the model the default rotorpy
    campaign identifies (README: Gx = Gy = 1.00/(1+0.64 s), Gz = 1.03/(1+0.30 s))."""
    path = _identified_model_file(tmp_path)
    out = tmp_path / "fly"
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--model",
            str(path),
            "--controller",
            "smc",
            "--vehicle",
            "rotorpy",
            "--target",
            "10,5,3",
            "--wind-speed",
            "1.3889",
            "--gusts",
            "--payload",
            "2",
            "--seed",
            "2",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["landed"] is True
    assert 1.0 < metrics["settle_to_bound_ratio"] < 3.0


def test_mixer_gives_up_yaw_before_roll_and_pitch():
    from cotsuav.vehicles.rotorpy_vehicle import desaturate

    veh = RotorPyVehicle(seed=0)
    mr = veh.stabilizer
    k = mr.k_eta
    hover = mr.mass * GRAVITY
    wrench = np.array([hover, 0.5, -0.3, 3.0])  # a yaw moment far beyond what the motors give
    speeds = np.sign(f := mr.TM_to_f @ wrench) * np.sqrt(np.abs(f) / k)
    out = desaturate(mr, speeds)
    assert np.all(out >= mr.rotor_speed_min - 1e-9) and np.all(out <= mr.rotor_speed_max + 1e-9)
    got = mr.f_to_TM @ (k * out**2)
    np.testing.assert_allclose(got[:3], wrench[:3], rtol=1e-9, atol=1e-9)  # thrust, roll, pitch
    assert 0 < got[3] < wrench[3]  # yaw reduced, same sign
    # A wrench the motors can give passes unchanged.
    easy = np.array([hover, 0.2, 0.1, 0.02])
    f = mr.TM_to_f @ easy
    np.testing.assert_allclose(desaturate(mr, np.sqrt(f / k)), np.sqrt(f / k))


def test_mission_on_rotorpy_places_bricks_in_wind(tmp_path):
    path = _identified_model_file(tmp_path)
    out = tmp_path / "mission"
    result = CliRunner().invoke(
        app,
        [
            "mission",
            "--model",
            str(path),
            "--vehicle",
            "rotorpy",
            "--bricks",
            "3",
            "--wind-speed",
            "1.3889",
            "--gusts",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    tot = json.loads((out / "mission.json").read_text())["totals"]
    assert tot["placed"] == 3 and tot["dropped"] == 0
    assert tot["max_abs_placement_error_m"] <= 0.08
