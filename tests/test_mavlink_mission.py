"""A one-brick mission over MAVLink on the simulated autopilot (real time: about 40 s)."""

from __future__ import annotations

import json

import pytest

from cotsuav.identification import paper_model, write_model
from cotsuav.stages import mission_stage

from .mavlink_peer import peer

SCENE = {
    "home": [5, 5],
    "pile": [{"colour": "red", "x": 8, "y": 5}],
    "wall": {"origin": [7, 9], "heading_deg": 0},
}


def test_one_brick_mission_over_mavlink_places_it_and_lands(tmp_path):
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(SCENE))
    with peer() as sim:
        # The fence floor must sit below the grip height (README).
        url = (
            f"mavlink:{sim.url}?min_height_m=0.05&altitude_m=1.0&settle_s=0.2"
            "&hold_before_land_s=0.2"
        )
        with pytest.warns(UserWarning, match="set_payload has no effect"):
            report = mission_stage(model, tmp_path / "out", vehicle=url, scene_file=scene, bricks=1)
        assert not sim.armed  # landed and disarmed at the end
    tot = report["totals"]
    assert tot["placed"] == 1 and tot["dropped"] == 0
    assert tot["max_abs_placement_error_m"] <= 0.08
    assert tot["landed_home"]
