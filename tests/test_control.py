"""Sliding-mode and PD controllers: the properties the paper's design relies on."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.control import build_controller, smc_gains
from cotsuav.control.design import design_smc
from cotsuav.identification import paper_model, write_model
from cotsuav.simulation.bounds import min_time_1d
from cotsuav.simulation.fly import Environment, FlightPlan, fly_batch
from cotsuav.stages import design_controller
from cotsuav.vehicles import BuiltinVehicle, ModelVehicle

from .test_dataset_cli import _one_line_error

K, TAU = 1.16, 0.75


@pytest.fixture(scope="module")
def ctrl() -> dict:
    return design_controller(paper_model(), tune_pd_on="builtin")


def _smc_1d(ctrl, profile="unladen", u_max=None, straight=True):
    """The SMC of ``ctrl``; ``straight``: on the paper's straight surface (no braking bend),
    whose reaching-law properties the tests below check."""
    c = build_controller(ctrl, "smc", profile)
    if u_max is not None:
        c.u_max[:] = u_max
    if straight:
        c.a_brake[:] = np.inf
    return c


def test_sliding_variable_reaches_the_boundary_layer_in_finite_time(ctrl):
    """On the nominal model s' = -k_s - q s outside the layer: the reaching time is bounded
    by (1/q) ln(1 + q |s0| / k_s)."""
    c = _smc_1d(ctrl, u_max=1e3)
    veh = ModelVehicle(paper_axes(), dt=0.002)
    target = np.array([[0.6, 0.0, 0.0]])
    state = veh.reset()
    s_hist = []
    for _ in range(4000):
        veh.command(c.command(state.position, state.velocity, target))
        s_hist.append(c.s[0, 0])
        state = veh.step()
    s = np.abs(np.array(s_hist))
    lam, k_s, q, phi = c.lam[0, 0], c.k_s[0, 0], c.q[0, 0], c.phi[0, 0]
    s0 = lam * 0.6
    assert s[0] == pytest.approx(s0)
    bound = np.log(1 + q * s0 / k_s) / q
    reached = np.argmax(s <= phi) * veh.dt
    assert 0 < reached <= bound + 3 * veh.dt
    assert np.all(s[int(reached / veh.dt) :] <= phi * 1.001)  # and it stays inside


def paper_axes():
    import control as ct

    return {"x": ct.tf([K], [TAU, 1]), "y": ct.tf([K], [TAU, 1]), "z": ct.tf([0.98], [0.3, 1])}


@pytest.mark.parametrize("profile", ["unladen", "laden"])
@pytest.mark.parametrize("axis, gain, tau", [(0, K, TAU), (2, 0.98, 0.30)])
def test_constant_disturbance_below_k_s_leaves_the_designed_steady_error(
    ctrl, profile, axis, gain, tau
):
    """Inside the layer s' = -G s + d with G = q + k_s/phi: the steady error is d/(G lambda),
    below k_s/(G lambda) for any |d| < k_s (design.py)."""
    c = build_controller(ctrl, "smc", profile)
    c.a_max[:] = np.inf  # the rate bound only shapes the approach
    a, b = -1 / tau, gain / tau
    k_s, lam, q, phi = (getattr(c, n)[0, axis] for n in ("k_s", "lam", "q", "phi"))
    g = q + k_s / phi
    d = 0.9 * k_s  # acceleration disturbance on the velocity dynamics, below the bound
    p = y = 0.0
    target = np.zeros((1, 3))
    target[0, axis] = 2.0
    dt = 0.002
    errors = []
    for _ in range(int(40 / dt)):
        pos, vel = np.zeros((1, 3)), np.zeros((1, 3))
        pos[0, axis], vel[0, axis] = p, y
        u = c.command(pos, vel, target)[0, axis]
        y += dt * (a * y + b * u + d)
        p += dt * y
        errors.append(p - 2.0)
    steady = np.array(errors[-int(5 / dt) :])
    assert np.ptp(steady) < 1e-3  # settled
    assert abs(steady.mean()) == pytest.approx(d / (g * lam), rel=0.05)
    assert abs(steady).max() < k_s / (g * lam)


def test_saturation_and_rate_bound_never_exceeded(ctrl):
    # One vehicle carries 2 kg from the start: it climbs slower and is handed over later.
    env = Environment(4.0, 30.0, 2.0, np.array([2.0, 0.0]), 0.0, seed=5)
    plan = FlightPlan(target=np.array([[15.0, -8.0, 5.0], [-3.0, 2.0, 2.0]]), duration_s=30)
    for kind, profile in (("smc", "unladen"), ("smc", "laden"), ("pd", None)):
        c = build_controller(ctrl, kind, profile, n=2)
        res = fly_batch(BuiltinVehicle(n=2, seed=2), c, plan, env)
        tr = res.trajectory
        cmd = tr[["cmd_x", "cmd_y", "cmd_z"]].to_numpy()
        assert np.all(np.abs(cmd) <= c.u_max[0] + 1e-12), kind
        assert np.abs(cmd[:, 0]).max() == pytest.approx(c.u_max[0, 0]), kind  # it saturates
        if profile == "laden":
            for v in (0, 1):
                move = tr[(tr["vehicle"] == v) & (tr["phase"] == 1)]
                cmd_v = move[["cmd_x", "cmd_y", "cmd_z"]].to_numpy()
                rate = np.abs(np.diff(cmd_v, axis=0, prepend=0.0))  # from rest at hand-over
                assert np.all(rate <= c.a_max[0] * c.dt + 1e-9)


def test_nan_state_gives_hold_never_nan(ctrl):
    for kind in ("smc", "pd"):
        c = build_controller(ctrl, kind, n=3)
        pos = np.array([[1.0, 2.0, 3.0], [np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]])
        vel = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, np.inf, 0.0]])
        u = c.command(pos, vel, np.zeros((3, 3)))
        assert np.all(np.isfinite(u))
        np.testing.assert_array_equal(u[1:], 0.0)
        assert np.all(u[0] != 0.0)


def test_profiles_laden_is_gentler_than_unladen():
    smc = design_smc(paper_model())["profiles"]
    for axis in "xyz":
        assert smc["laden"][axis]["q"] < smc["unladen"][axis]["q"]
        assert smc["laden"][axis]["lambda"] < smc["unladen"][axis]["lambda"]
        assert smc["laden"][axis]["a_max"] is not None
        assert smc["unladen"][axis]["a_max"] is None


def test_time_optimal_bound_is_reached_by_bang_bang_and_not_beaten():
    d, u_max = 10.0, 3.0
    t_min = min_time_1d(d, K, TAU, u_max)
    # Simulate bang-bang with the switch solved from the bound: arrive at rest at d.
    from scipy.optimize import brentq

    def final(t1, dt=1e-4):
        p = y = 0.0
        t = 0.0
        while True:
            u = u_max if t < t1 else -u_max
            if t >= t1 and y <= 0:
                return p, t
            y += dt * (K * u - y) / TAU
            p += dt * y
            t += dt

    t1 = brentq(lambda t: final(t, 1e-3)[0] - d, 0.5, 5.0, xtol=1e-4)
    p, t = final(t1)
    assert p == pytest.approx(d, abs=0.01)
    assert t == pytest.approx(t_min, rel=0.01)
    # A 1 m move takes longer than d/V but far less than the 10 m one.
    assert 1.0 / (K * u_max) < min_time_1d(1.0, K, TAU, u_max) < t_min


def test_controller_file_with_missing_or_negative_gain_refused(tmp_path, ctrl):
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    for breaker, needle in (
        (lambda c: c["smc"]["profiles"]["unladen"]["x"].pop("k_s"), "missing gain 'k_s'"),
        (lambda c: c["smc"]["profiles"]["laden"]["z"].__setitem__("q", -1.0), "'q' must be"),
        (lambda c: c["pd"]["axes"]["y"].__setitem__("kp", -0.5), "'kp' must be > 0"),
    ):
        bad = json.loads(json.dumps(ctrl))
        breaker(bad)
        path = tmp_path / "ctrl.json"
        path.write_text(json.dumps(bad))
        out = tmp_path / "fly"
        result = CliRunner().invoke(
            app,
            [
                "fly",
                "--model",
                str(model),
                "--controller",
                "smc,pd",
                "--controller-file",
                str(path),
                "--target",
                "1,1,2",
                "--out",
                str(out),
            ],
        )
        _one_line_error(result, str(path), needle)
        assert not out.exists()


def test_paper_field_test_smc_lands(tmp_path):
    """The paper's models, 5 km/h wind with gusts, 2 kg payload, target (10, 5, 3)."""
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    out = tmp_path / "fly"
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--model",
            str(model),
            "--controller",
            "smc,pd",
            "--target",
            "10,5,3",
            "--wind-speed",
            "1.3889",
            "--gusts",
            "--payload",
            "2",
            "--seed",
            "3",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    smc = json.loads((out / "smc" / "metrics.json").read_text())
    assert smc["landed"] is True
    assert smc["settle_to_bound_ratio"] > 1.0
    assert smc["max_command_mps"]["x"] <= smc["velocity_limit_mps"]["x"]
    # The landing rule: the hold lasted hold_s, from the start of the streak to the landing.
    assert smc["land_time_s"] - smc["move_start_s"] - smc["settle_time_s"] == pytest.approx(
        5.0, abs=0.021
    )
    pd_ = json.loads((out / "pd" / "metrics.json").read_text())
    assert isinstance(pd_["landed"], bool)
    if pd_["landed"]:
        assert pd_["settle_to_bound_ratio"] > 1.0
    assert (out / "comparison.png").stat().st_size > 10_000
    traj = (out / "smc" / "trajectory.csv").read_text().splitlines()
    assert traj[0].startswith("t,px,py,pz,vx,vy,vz,cmd_x")


def test_higher_order_model_falls_back_to_its_dominant_pole_with_a_warning():
    model = paper_model()
    model["axes"]["x"] |= {
        "relative_order": 2,
        "time_constants_s": [0.75, 0.1],
        "den": [0.075, 0.85, 1.0],
    }
    with pytest.warns(UserWarning, match="dominant pole K=1.16, tau=0.75"):
        smc = design_smc(model)
    assert smc["profiles"]["unladen"]["x"] == design_smc(paper_model())["profiles"]["unladen"]["x"]


def test_a_second_order_with_a_zero_is_designed_on_its_equivalent_first_order_with_a_warning():
    model = paper_model()
    k = model["axes"]["z"]["gain"]
    model["axes"]["z"] |= {
        "structure": "second_order_zero",
        "natural_frequency_rad_s": 3.4,
        "damping": 0.31,
        "zero_time_constant_s": 0.092,
        "time_constant_s": 2 * 0.31 / 3.4 - 0.092,
    }
    with pytest.warns(UserWarning, match=r"axis z: second order with a zero .*tau=0.0904"):
        smc = design_smc(model)
    z = smc["profiles"]["unladen"]["z"]
    flat = paper_model()
    flat["axes"]["z"] |= {"gain": k, "time_constant_s": 2 * 0.31 / 3.4 - 0.092}
    assert z == design_smc(flat)["profiles"]["unladen"]["z"]


def test_braking_is_limited_to_what_the_autopilot_reports():
    c = build_controller(design_controller(paper_model(), tune_pd_on=None), "smc")
    assert c.a_brake[0].tolist() == pytest.approx([1.6, 1.6, 0.8])  # 0.8 x the defaults
    c.limit_braking(np.array([1.0, np.nan, 3.0]))
    # Slower where known (0.8 of 1.0), unchanged where unknown or already gentler.
    assert c.a_brake[0].tolist() == pytest.approx([0.8, 1.6, 0.8])


def test_a_slow_autopilot_tune_is_flown_with_its_own_braking():
    """An autopilot re-tuned to 1.0 / 0.5 m/s^2 and 2 m/s^3 behind 0.2 s of dead time: the SMC
    designed for the default limits (braking at 1.6 m/s^2) overshoots its surface again and
    again; braking at the limits the vehicle reports lands in little more than half the time."""
    import dataclasses

    from cotsuav.vehicles.builtin import DEFAULT_PARAMS

    slow = dataclasses.replace(
        DEFAULT_PARAMS, delay_s=0.2, rate_limit_mps2=(1.0, 1.0, 0.5), jerk_limit_mps3=(2.0,) * 3
    )
    ctrl = design_controller(paper_model(), tune_pd_on=None)
    plan = FlightPlan(np.array([10.0, 5.0, 3.0]), duration_s=60.0)
    env = Environment(wind_speed_mps=1.39, gust_intensity=1.0, seed=1)

    class Unreported(BuiltinVehicle):
        accel_limits_mps2 = None  # an autopilot that does not say its limits

    settle = {}
    for cls in (BuiltinVehicle, Unreported):
        veh = cls(n=1, params=slow, seed=1)
        m = fly_batch(veh, build_controller(ctrl, "smc", dt=veh.dt), plan, env, record=False)
        settle[cls] = m.metrics[0]["settle_time_s"] if m.metrics[0]["landed"] else np.inf
    assert settle[BuiltinVehicle] < 20.0
    assert settle[BuiltinVehicle] < 0.6 * settle[Unreported]


def test_design_brakes_from_the_models_acceleration_limit():
    model = paper_model()
    model["axes"]["x"]["accel_limit_mps2"] = 1.0
    prof = design_smc(model)["profiles"]
    assert prof["unladen"]["x"]["a_brake"] == pytest.approx(0.8)  # 0.8 x the model's limit
    assert prof["laden"]["x"]["a_brake"] == pytest.approx(0.5)
    assert prof["unladen"]["y"]["a_brake"] == pytest.approx(1.6)  # default 2.0 m/s^2
    # The loop delay is never below 0.3 s: G = 0.5 / 0.3, lambda = min(2 / tau, G).
    assert prof["unladen"]["x"]["lambda"] == pytest.approx(min(2 / TAU, 0.5 / 0.3))


def test_time_optimal_bound_under_an_acceleration_limit():
    # Long move: accelerate to V = K u_max, cruise, brake: D / V + V / a.
    assert min_time_1d(10.0, 1.0, 1e-3, 3.0, accel_limit=2.5) == pytest.approx(
        10 / 3 + 3 / 2.5, rel=1e-3
    )
    # Short move: V is never reached, 2 sqrt(D / a).
    assert min_time_1d(1.0, 1.0, 1e-3, 3.0, accel_limit=2.5) == pytest.approx(
        2 * (1 / 2.5) ** 0.5, rel=1e-3
    )
    # A slow first-order vehicle is bounded by its own lag, not by a generous limit.
    lag = min_time_1d(10.0, K, TAU, 3.0)
    assert min_time_1d(10.0, K, TAU, 3.0, accel_limit=100.0) == pytest.approx(lag)


def test_braking_limit_survives_a_profile_switch():
    ctrl = design_controller(paper_model(), tune_pd_on=None)
    c = build_controller(ctrl, "smc", "unladen")
    c.limit_braking(np.array([1.0, 1.0, 0.5]))
    c.set_gains(smc_gains(ctrl, "laden"))  # laden brakes at 0.5 x 2.0 = 1.0 on x/y
    assert c.a_brake[0].tolist() == pytest.approx([0.8, 0.8, 0.4])


def test_an_identified_delay_and_limit_go_into_the_design():
    from cotsuav.control.design import FITTED_DELAY_MARGIN_S, DesignSpec, loop_delay

    spec = DesignSpec()
    model = paper_model()
    slow = {**model["axes"]["x"], "delay_s": 0.35, "delay_fitted": True, "accel_limit_mps2": 1.5}
    model["axes"] = {**model["axes"], "x": slow}
    # A fitted dead time is known: no 0.1 s default under it, only the loop's own sampling.
    assert loop_delay(slow, spec) == pytest.approx(0.35 + FITTED_DELAY_MARGIN_S)
    assert loop_delay({**slow, "delay_s": 0.05}, spec) == pytest.approx(spec.min_loop_delay_s)
    gains = design_smc(model, spec)["profiles"]["unladen"]
    budget = 0.5 / (0.35 + FITTED_DELAY_MARGIN_S)
    assert gains["x"]["q"] == pytest.approx(0.6 * budget)
    assert gains["x"]["a_brake"] == pytest.approx(0.8 * 1.5)
    # The axis without either keeps the floor and the default limit.
    assert gains["y"]["q"] == pytest.approx(0.6 * 0.5 / spec.min_loop_delay_s)
    assert gains["y"]["a_brake"] == pytest.approx(0.8 * 2.0)


def test_the_bound_takes_the_vehicles_read_back_limits_over_the_models():
    """An owner re-tuned the autopilot after the model was identified: the bound is the
    vehicle's, so its configured limits come first, the model's estimate fills the gaps."""
    from cotsuav.simulation.bounds import min_time_3d
    from cotsuav.stages.flight import accel_limits

    model = paper_model()
    for axis, value in zip("xyz", (2.5, 2.5, 1.0), strict=True):
        model["axes"][axis]["accel_limit_mps2"] = value

    class Retuned:
        accel_limits_mps2 = (0.5, float("nan"), 0.4)  # y not reported

    class Silent:
        accel_limits_mps2 = None

    assert accel_limits(model, Retuned()).tolist() == [0.5, 2.5, 0.4]
    assert accel_limits(model, Silent()).tolist() == [2.5, 2.5, 1.0]
    batch = BuiltinVehicle(n=3, accel_limit_mps2=np.array([[0.7, 0.7, 0.3]] * 3))
    assert accel_limits(model, batch).tolist() == pytest.approx([0.7, 0.7, 0.3])
    # Slower limits give a longer bound: the read-back one is the one to beat.
    gains = np.array([model["axes"][a]["gain"] for a in "xyz"])
    taus = np.array([model["axes"][a]["time_constant_s"] for a in "xyz"])
    delta, u_max = np.array([10.0, 5.0, 3.0]), np.full(3, 3.0)
    read_back = min_time_3d(delta, gains, taus, u_max, accel_limits(model, Retuned()))
    own = min_time_3d(delta, gains, taus, u_max, accel_limits(model, Silent()))
    # x decides both. At 0.5 m/s^2, 10 m from rest to rest peaks at sqrt(10 * 0.5) = 2.2 m/s,
    # below K u_max = 1.16 * 3 m/s: accelerate half way, brake half way, 2 sqrt(10 / 0.5) s.
    # At the model's 2.5 m/s^2 the speed limit is reached: 10 / v + v / 2.5 with v = K u_max.
    v = model["axes"]["x"]["gain"] * 3.0
    assert read_back == pytest.approx(2 * np.sqrt(10.0 / 0.5), rel=1e-6)
    assert own == pytest.approx(10.0 / v + v / 2.5, rel=1e-6)


@pytest.mark.parametrize("kind", ["smc", "pd"])
def test_commands_keep_within_the_autopilots_speeds(kind):
    """Far from the target both controllers saturate: at u_max (3, 3, 1.5 m/s) without the
    autopilot's speeds, within them (horizontal 2.0 as a vector, climb 0.6, descent 0.4)
    with them, the direction of the horizontal command kept; a gain switch keeps them."""
    ctrl = design_controller(paper_model(), tune_pd_on=None)
    limits = zip("xyz", (3.0, 3.0, 1.5), strict=True)
    ctrl["pd"] = {"axes": {a: {"kp": 2.0, "kd": 0.5, "u_max": u} for a, u in limits}}
    c = build_controller(ctrl, kind)
    pos, vel = np.zeros((1, 3)), np.zeros((1, 3))
    up, down = np.array([[30.0, 30.0, 20.0]]), np.array([[30.0, -15.0, -20.0]])
    for _ in range(400):  # the rate bound (SMC) lets the command build up
        free_up = c.command(pos, vel, up)
    assert free_up[0].tolist() == pytest.approx([3.0, 3.0, 1.5])
    c.reset()
    c.limit_speeds((2.0, 0.6, 0.4))
    for _ in range(400):
        climb = c.command(pos, vel, up)
    assert np.hypot(*climb[0, :2]) == pytest.approx(2.0)
    assert climb[0, 0] == pytest.approx(climb[0, 1])  # still towards the target
    assert climb[0, 2] == pytest.approx(0.6)
    if kind == "smc":  # a profile switch (here to the same gains) keeps the speeds
        c.set_gains(smc_gains(ctrl, "unladen"))
    for _ in range(800):
        descent = c.command(pos, vel, down)
    assert descent[0, 2] == pytest.approx(-0.4)
    assert np.hypot(*descent[0, :2]) == pytest.approx(2.0)
    c.limit_speeds(None)
    for _ in range(800):
        free = c.command(pos, vel, down)
    assert free[0, 2] == pytest.approx(-1.5)
    # The horizontal command is the free one's (each axis within u_max), scaled down to 2 m/s.
    assert descent[0, :2] == pytest.approx(free[0, :2] * 2.0 / np.hypot(*free[0, :2]))


def test_a_flight_keeps_within_the_speeds_the_vehicle_reports():
    """A vehicle that reports climb 0.5 / descent 0.4 m/s (as ArduCopter's WPNAV_SPEED_UP/_DN
    are read back) is flown at most at them, take-off included, and lands; the time-optimal
    bound is worked out at the same speeds, so it is longer than at u_max."""
    from cotsuav.stages.flight import flight_metrics

    ctrl = design_controller(paper_model(), tune_pd_on=None)
    plan = FlightPlan(np.array([1.0, 0.0, 3.5]), duration_s=60.0)

    class Reported(BuiltinVehicle):
        autopilot_speeds_mps = (10.0, 0.5, 0.4)

    out = {}
    for cls in (BuiltinVehicle, Reported):
        veh = cls(n=1, seed=1)
        res = fly_batch(veh, build_controller(ctrl, "smc", dt=veh.dt), plan, Environment(seed=1))
        traj = res.trajectory
        out[cls] = (res.metrics[0], traj, getattr(veh, "autopilot_speeds_mps", None))
    free, limited = out[BuiltinVehicle], out[Reported]
    assert free[0]["max_command_mps"]["z"] > 0.99  # the take-off climb at 1 m/s
    assert limited[0]["max_command_mps"]["z"] == pytest.approx(0.5, abs=1e-9)
    assert limited[1]["cmd_z"].min() >= -0.4 - 1e-9
    assert limited[0]["landed"]
    section = ctrl["smc"]["profiles"]["unladen"]
    free_m = flight_metrics(free[0], paper_model(), section, plan)
    lim_m = flight_metrics(limited[0], paper_model(), section, plan, speeds_mps=limited[2])
    assert lim_m["velocity_limit_mps"]["z"] == pytest.approx(0.5)
    assert free_m["velocity_limit_mps"]["z"] == pytest.approx(section["z"]["u_max"])
    # 2 m up at K_z x 0.5 m/s at most: at least 2 / (K_z 0.5) s.
    k_z = paper_model()["axes"]["z"]["gain"]
    assert lim_m["time_optimal_bound_s"] >= 2.0 / (k_z * 0.5)
    assert lim_m["time_optimal_bound_s"] > 1.5 * free_m["time_optimal_bound_s"]
