"""Experiments flown over MAVLink land in the dataset schema with the autopilot's time base."""

from __future__ import annotations

import numpy as np

from cotsuav.dataset import iter_runs, validate_dataset
from cotsuav.experiments import Campaign, acquire

from .mavlink_peer import FAST, peer


def test_acquire_over_mavlink_records_the_measured_time_base_in_one_flight():
    camp = Campaign(
        axes=("y",),
        omegas=(4.0,),
        sine_amplitudes_xy=(0.5,),
        step_heights_xy=(0.5,),
        settle_s=0.5,
        periods=2,
        min_sine_s=3.2,
        step_at_s=0.5,
        step_hold_s=2.5,
    )
    with peer() as sim:
        df = acquire(camp, vehicle=f"mavlink:{sim.url}", **FAST)
        arms = [c for c in sim.commands() if c.fields["command"] == 400 and c.fields["params"][0]]
        assert len(arms) == 1  # one take-off for the whole campaign
        assert not sim.armed  # landed at the end
    df = validate_dataset(df, "mavlink")  # what identify / validate read
    runs = {r.kind: r for r in iter_runs(df)}
    assert set(runs) == {"sine", "step"}
    for r in runs.values():
        assert r.t[0] == 0.0
        # The simulated autopilot stamps telemetry every 20 ms: the recorded times are its
        # time_boot_ms, not a local clock (which would not fall on that grid).
        np.testing.assert_allclose(np.round(r.t / 0.02), r.t / 0.02, atol=1e-6)
        assert 0.035 <= np.median(np.diff(r.t)) <= 0.065  # 20 Hz slots
    sine = runs["sine"]
    np.testing.assert_allclose(sine.cmd, 0.5 * np.sin(4.0 * sine.t), atol=1e-9)
    assert sine.t[-1] >= 3.1
    step = runs["step"]
    assert np.all(step.cmd[step.t < 0.5] == 0.0) and np.all(step.cmd[step.t >= 0.5] == 0.5)
    # The built-in stabilizer's steady gain is about 1.16 on y (North): the velocity read back
    # in ENU reaches it with the right sign.
    tail = step.vel[step.t > 2.2]
    assert 0.45 < tail.mean() < 0.7
