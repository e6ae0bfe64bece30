"""The fence guard counts on the braking the autopilot shapes a velocity command with, read
back from it (ArduCopter's WPNAV_ACCEL), where that is slower than its own 4 m/s^2; the
option fence_brake_mps2 overrides both."""

from __future__ import annotations

import warnings

import pytest

from cotsuav.errors import ConfigError
from cotsuav.experiments.fence_guard import BRAKE_MPS2, fence_brake_mps2
from cotsuav.vehicles.mavlink.options import MavlinkOptions, parse_vehicle_name
from cotsuav.vehicles.mavlink.peer_config import AUTOPILOT_PARAMS
from cotsuav.vehicles.mavlink.vehicle import MavlinkVehicle

from .mavlink_peer import FAST, peer


def _counted_reads(vehicle: MavlinkVehicle) -> list[str]:
    """Count the vehicle's parameter reads (the names asked, in order)."""
    asked: list[str] = []
    read = vehicle.link.get_param

    def counting(name: str, timeout: float = 2.0):
        asked.append(name)
        return read(name, timeout=timeout)

    vehicle.link.get_param = counting  # type: ignore[method-assign]
    return asked


@pytest.mark.parametrize(
    ("config", "autopilot", "guard", "warns"),
    [
        # the peer's shaping at 2.5 m/s^2, answered as WPNAV_ACCEL=250: the guard counts on it
        (dict(params=AUTOPILOT_PARAMS), 2.5, 2.5, False),
        # WPNAV_ACCEL=600 brakes faster than the guard counts on: 4 stays
        (dict(param_values={"WPNAV_ACCEL": 600.0}), 6.0, BRAKE_MPS2, False),
        # not answered or nonsense: ArduCopter's default 250 cm/s^2, with a warning
        (dict(param_values={}), 2.5, 2.5, True),
        (dict(param_values={"WPNAV_ACCEL": -5.0}), 2.5, 2.5, True),
        # PX4's OFFBOARD velocity is not shaped: nothing is read, 4
        (dict(autopilot="px4", params=AUTOPILOT_PARAMS), None, BRAKE_MPS2, False),
    ],
)
def test_the_guard_counts_on_the_autopilots_own_braking_where_slower(
    config, autopilot, guard, warns
):
    with peer(**config) as sim:
        v = MavlinkVehicle(sim.url, **FAST)
        try:
            asked = _counted_reads(v)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                v.reset()  # read here, before the run clock starts
            said = [str(w.message) for w in caught if "WPNAV_ACCEL not read back" in str(w.message)]
            assert len(said) == (1 if warns else 0), said
            px4 = config.get("autopilot") == "px4"
            assert asked == ([] if px4 else ["WPNAV_ACCEL"])
            assert v.fence_brake_mps2 is None  # no option given
            for _ in range(3):  # then kept: no read during a run
                assert v.autopilot_brake_mps2 == (
                    None if autopilot is None else pytest.approx(autopilot)
                )
            assert fence_brake_mps2(v) == pytest.approx(guard)
            assert len(asked) == (0 if px4 else 1)
        finally:
            v.close()


def test_the_option_overrides_the_autopilots_braking():
    with peer(params=AUTOPILOT_PARAMS) as sim:
        url, options = parse_vehicle_name(f"mavlink:{sim.url}?fence_brake_mps2=1.5")
        v = MavlinkVehicle(url, **{**FAST, **options})
        try:
            assert v.autopilot_brake_mps2 == pytest.approx(2.5)
            assert v.fence_brake_mps2 == 1.5 and fence_brake_mps2(v) == 1.5
        finally:
            v.close()
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="fence_brake_mps2 must be > 0"):
            MavlinkOptions(fence_brake_mps2=bad)
    assert parse_vehicle_name("mavlink:tcp:127.0.0.1:5760?fence_brake_mps2=none")[1] == {
        "fence_brake_mps2": None
    }


@pytest.mark.parametrize(
    ("config", "limits"),
    [
        # ArduCopter: WPNAV_ACCEL each way horizontally, WPNAV_ACCEL_Z vertically (cm/s^2)
        (dict(param_values={"WPNAV_ACCEL": 300.0, "WPNAV_ACCEL_Z": 120.0}), (3.0, 3.0, 1.2)),
        # PX4: MPC_ACC_HOR, and the least of MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX (m/s^2)
        (
            dict(
                autopilot="px4",
                param_values={"MPC_ACC_HOR": 4.0, "MPC_ACC_UP_MAX": 3.0, "MPC_ACC_DOWN_MAX": 2.0},
            ),
            (4.0, 4.0, 2.0),
        ),
        # one parameter unanswered: no limits reported (the model's then stand)
        (dict(param_values={"WPNAV_ACCEL": 300.0}), None),
    ],
)
def test_an_autopilot_over_mavlink_reports_its_configured_limits_to_the_stages(config, limits):
    # mavlink:URL (a real autopilot) reports them as a launched SITL does: the flight's
    # braking surface and time-optimal bound follow the autopilot as configured now.
    from cotsuav.stages.flight import accel_limits

    with peer(**config) as sim:
        v = MavlinkVehicle(sim.url, **FAST)
        try:
            v.reset()
            got = v.accel_limits_mps2
            assert got == (None if limits is None else pytest.approx(limits))
            model = {"axes": {a: {"accel_limit_mps2": 9.0} for a in "xyz"}}
            expected = (9.0, 9.0, 9.0) if limits is None else limits
            assert accel_limits(model, v) == pytest.approx(expected)
        finally:
            v.close()
