"""The paper's SMC over MAVLink on an autopilot that shapes its setpoints (dead time,
acceleration and jerk limits): the default design lands, also over a lossy, slow link; a
design that budgets only the model's own delay limit-cycles there, as it did on ArduCopter
SITL."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.control import build_controller
from cotsuav.control.design import DesignSpec
from cotsuav.identification import paper_model
from cotsuav.simulation.fly import FlightPlan, fly_batch
from cotsuav.stages import design_controller
from cotsuav.vehicles import make_vehicle
from cotsuav.vehicles.mavlink.peer_config import AUTOPILOT_PARAMS

from .mavlink_peer import FAST, peer, truth

#: Loop delay the design budgets for: the vehicle's and autopilot's ~0.3 s plus the link,
#: 100 ms each way.
LOOP_DELAY_S = 0.3 + 2 * 0.1


def test_smc_lands_in_the_band_with_20_percent_loss_and_100_ms_delay():
    ctrl = design_controller(paper_model(), tune_pd_on=None, spec=DesignSpec(delay_s=LOOP_DELAY_S))
    target = np.array([0.6, -0.4, 1.2])  # ENU from the start point (m): a short move
    plan = FlightPlan(target=target, takeoff_height_m=1.0, band_m=0.08, hold_s=1.0, duration_s=15)
    with peer(loss=0.2, delay_s=0.1, seed=3, params=AUTOPILOT_PARAMS) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            controller = build_controller(ctrl, "smc", dt=v.dt)
            result = fly_batch(v, controller, plan)
            t0_ms = v._t0_ms  # noqa: SLF001 - the run clock's zero on the autopilot clock
        # Both directions really lost about a fifth of the messages.
        sent = len(sim.setpoints()) + sim.dropped
        assert sim.dropped > 0.1 * sent
        t_true, p_true, *_ = truth(sim)
        home = p_true[0]
    m = result.metrics[0]
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= 0.08
    # The true position (the simulator's, not the measured one) stayed in the band too,
    # give or take the 5 mm sensor noise the landing rule saw.
    hold = (t_true >= (t0_ms / 1e3 + m["move_start_s"] + m["settle_time_s"])) & (
        t_true <= t0_ms / 1e3 + m["land_time_s"]
    )
    assert hold.sum() >= 40
    err = np.abs(p_true[hold] - home - target)
    assert err.max() <= 0.08 + 0.015, err.max(axis=0)


def _fly_peer(ctrl: dict, target: np.ndarray, duration_s: float) -> dict:
    plan = FlightPlan(
        target=target, takeoff_height_m=1.0, band_m=0.08, hold_s=2.0, duration_s=duration_s
    )
    with peer(seed=5, params=AUTOPILOT_PARAMS) as sim:
        with make_vehicle(f"mavlink:{sim.url}", **FAST) as v:
            result = fly_batch(v, build_controller(ctrl, "smc", dt=v.dt), plan)
    return result.metrics[0]


def test_default_design_lands_where_a_delay_blind_one_limit_cycles():
    """The paper model's phase delay (0.09 s) alone puts the loop budget at G = 5.6 1/s: on
    the shaped autopilot (0.2 s dead time, 2.5 m/s^2, 5 m/s^3) that loop oscillates with the
    command saturating, and never settles in the band. The default design (loop delay at least
    0.3 s, braking surface) lands."""
    target = np.array([3.0, 1.0, 1.5])
    blind = design_controller(paper_model(), tune_pd_on=None, spec=DesignSpec(delay_s=0.09))
    m_blind = _fly_peer(blind, target, duration_s=12.0)
    assert not m_blind["landed"]
    assert m_blind["max_command_mps"]["x"] == pytest.approx(3.0)  # saturating both ways
    assert m_blind["rms_error_m"]["x"] > 0.15
    m = _fly_peer(design_controller(paper_model(), tune_pd_on=None), target, duration_s=20.0)
    assert m["landed"], m
    assert max(m["max_abs_error_after_settle_m"].values()) <= 0.08
