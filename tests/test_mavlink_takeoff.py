"""Taking off over a lossy link: a resent take-off that the autopilot refuses because it is
taking off already is not a refusal."""

from __future__ import annotations

import pytest

from cotsuav.vehicles.mavlink.vehicle import MavlinkVehicle

from .mavlink_peer import FAST, peer


def test_a_take_off_whose_ack_was_lost_is_not_taken_for_a_refusal():
    # The ACK of NAV_TAKEOFF lost: the command is resent, and ArduCopter (as the peer)
    # refuses a take-off once it is taking off. The vehicle climbs, so the flight goes on.
    takeoff = 22  # MAV_CMD_NAV_TAKEOFF
    with peer(lose_first_ack=(takeoff,)) as sim:
        v = MavlinkVehicle(sim.url, **FAST)
        try:
            state = v.reset()
            asked = [c for c in sim.commands() if c.fields["command"] == takeoff]
            assert [c.fields["result"] for c in asked] == [0, 4]  # ACCEPTED, then FAILED
            assert state.position[0, 2] == pytest.approx(FAST["altitude_m"], abs=0.2)
        finally:
            v.close()
