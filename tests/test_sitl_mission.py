"""The brick-wall mission over ArduCopter SITL (the shipped binary; about 40 s of wall time
at speedup 5): three red bricks placed within the gate, none dropped, landed at home."""

from __future__ import annotations

import json

import pytest

from cotsuav.identification import paper_model, write_model
from cotsuav.stages import mission_stage

from .sitl_common import needs_arducopter, sitl_name

SCENE = {
    "home": [2, 2],
    "pile": [{"colour": "red", "x": 4 + 0.5 * i, "y": 2} for i in range(4)],
    "wall": {"origin": [3, 5], "heading_deg": 0},
}


@needs_arducopter
def test_three_bricks_over_sitl_placed_within_the_gate_and_landed(tmp_path):
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(SCENE))
    with pytest.warns(UserWarning, match="set_payload has no effect"):
        report = mission_stage(
            model,
            tmp_path / "out",
            vehicle=sitl_name(5, speedup=5),
            scene_file=scene,
            bricks=3,
        )
    tot = report["totals"]
    # No fence option given: the stage chose a box that fits the scene (slots up to x = 5.3 m).
    assert report["conditions"]["fence"] == {"fence_xy_m": 20.0, "min_height_m": 0.05}
    assert tot["placed"] == 3 and tot["dropped"] == 0
    assert tot["max_abs_placement_error_m"] <= 0.08
    assert tot["landed_home"] and tot["within_30_minutes"]
    assert "telemetry" in report["measurement"]["placements"]
    times = [b["time_s"] for b in report["bricks"] if b["outcome"] == "placed"]
    assert all(5.0 < t < 60.0 for t in times)
