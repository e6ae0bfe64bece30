"""An autopilot campaign keeps its commands within the speed limits the autopilot is
configured with, read back from it: beyond them PX4 clips the setpoint, and ArduCopter raises
its z acceleration limit (a z campaign past WPNAV_SPEED_DN validated at 12.6 / 16.3 %)."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.dataset import iter_runs
from cotsuav.experiments import Campaign, acquire
from cotsuav.vehicles.mavlink.vehicle import MavlinkVehicle

from .mavlink_peer import FAST, peer


def _peaks(campaign: Campaign) -> dict[str, tuple[float, float]]:
    """The lowest and highest command (m/s) per axis over the campaign's runs."""
    out: dict[str, tuple[float, float]] = {}
    for e in campaign.experiments():
        u = e.command(np.arange(0.0, e.duration_s, 1e-3))
        lo, hi = out.get(e.axis, (0.0, 0.0))
        out[e.axis] = (min(lo, float(u.min())), max(hi, float(u.max())))
    return out


@pytest.mark.parametrize(
    "speeds",
    [(12.0, 3.0, 1.5), (10.0, 2.5, 1.5)],  # PX4's defaults, ArduCopter's (m/s)
    ids=["px4", "arducopter"],
)
def test_the_autopilot_campaign_is_flown_as_it_is_within_the_default_speeds(speeds):
    for quick in (False, True):
        camp = Campaign.for_autopilot(quick=quick)
        assert camp.within_speeds(*speeds) == camp


def test_a_lower_climb_and_descent_scale_the_z_steps_and_cut_the_reversal():
    camp = Campaign.for_autopilot(quick=True)
    fitted = camp.within_speeds(12.0, 2.0, 1.0)
    assert fitted.step_heights_z == (0.833, 0.917, 1.0)  # 1.25, 1.375, 1.5 scaled to 1
    assert fitted.step_reversal_z == (2.0, 1.0)  # up at 2.5 and down at 1.5, cut
    assert fitted.sine_amplitudes_z == camp.sine_amplitudes_z  # 0.6 m/s: within
    assert fitted.step_heights_xy == camp.step_heights_xy
    lo, hi = _peaks(fitted)["z"]
    assert lo == pytest.approx(-1.0) and hi == pytest.approx(2.0)
    slow = camp.within_speeds(3.0, 3.0, 1.5)  # a horizontal limit below the 4.5 m/s step
    assert slow.step_heights_xy == (1.333, 2.0, 3.0) and slow.sine_amplitudes_xy == (0.5, 1.0)
    assert max(abs(v) for v in _peaks(slow)["x"]) == pytest.approx(3.0)
    y_only = Campaign(axes=("y",))  # an axis not flown is not changed (nor noted)
    assert y_only.within_speeds(12.0, 0.1, 0.1) == y_only


SMALL_Z = Campaign(
    axes=("z",),
    omegas=(4.0,),
    sine_amplitudes_z=(0.3,),
    step_heights_z=(0.5,),
    settle_s=0.5,
    periods=2,
    min_sine_s=3.2,
    step_at_s=0.5,
    step_hold_s=1.5,
    step_out_and_back=True,
)


def test_acquire_over_mavlink_flies_within_the_speeds_read_back_and_says_so():
    limits = {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_VEL_MAX_DN": 0.4}
    notes: list[str] = []
    with peer(autopilot="px4", param_values=limits) as sim:
        df = acquire(SMALL_Z, vehicle=f"mavlink:{sim.url}", note=notes.append, **FAST)
    (said,) = [n for n in notes if "speed limits" in n]
    assert "descent 0.4 m/s" in said and "z steps 0.4 m/s (asked 0.5)" in said, said
    steps = [r for r in iter_runs(df) if r.kind == "step"]
    assert [r.amplitude for r in steps] == [0.4]
    assert steps[0].cmd.min() == pytest.approx(-0.4) and steps[0].cmd.max() == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("values", "read"),
    [
        ({"WPNAV_SPEED": 500.0, "WPNAV_SPEED_UP": 150.0, "WPNAV_SPEED_DN": 80.0}, (5.0, 1.5, 0.8)),
        ({"WPNAV_SPEED": 500.0}, None),  # one unanswered: none reported, the campaign as asked
    ],
)
def test_arducopters_speed_limits_are_read_back_in_metres_per_second(values, read):
    with peer(param_values=values) as sim:
        v = MavlinkVehicle(sim.url, **FAST)
        try:
            got = v.autopilot_speeds_mps
        finally:
            v.close()
    assert got == (None if read is None else pytest.approx(read))
