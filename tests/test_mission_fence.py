"""The mission refuses a scene outside the vehicle's geofence box before anything flies, and
a launched simulator gets a box that fits (no autopilot needed: nothing is started)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cotsuav.errors import ConfigError
from cotsuav.identification import paper_model, write_model
from cotsuav.mission.fence import fence_options, mission_extent
from cotsuav.mission.pattern import DEFAULT_PATTERN
from cotsuav.mission.runner import MissionConfig
from cotsuav.mission.scene import default_scene
from cotsuav.stages import mission_stage

REPO = Path(__file__).resolve().parents[1]
CFG = MissionConfig()


def test_default_scene_extent_is_the_last_slot_of_segment_3():
    ext = mission_extent(default_scene(), DEFAULT_PATTERN, CFG)
    # Wall from x = 30 heading East: 3 segments of 3.6 m, 1 m apart, end at x = 42.8 m; the
    # last (red, 0.3 m) slot is centred 0.15 m before.
    assert ext.xy_m == pytest.approx(42.65)
    assert "slot 3.7" in ext.where
    assert ext.fence_xy_m == 46.0
    assert ext.low_m == pytest.approx(0.2) and ext.high_m == pytest.approx(2.5)


def test_launched_simulator_gets_a_fence_that_fits_unless_the_user_set_one():
    scene = default_scene()
    chosen = fence_options("sitl?instance=5", scene, DEFAULT_PATTERN, CFG)
    assert chosen == {"fence_xy_m": 46.0, "min_height_m": 0.05}
    assert fence_options("sitl?fence_xy_m=50&min_height_m=0.1", scene, DEFAULT_PATTERN, CFG) == {}
    assert fence_options("builtin", scene, DEFAULT_PATTERN, CFG) == {}


def test_a_real_vehicle_flies_the_mission_without_its_range_floor_a_simulator_with_it():
    # Over a real brick the downward range finder reads to the brick's top, under any floor:
    # the first grip would stop the flight. A launched simulator flies over bare ground.
    scene = default_scene()
    fenced = "mavlink:tcp:127.0.0.1:9?fence_xy_m=50&min_height_m=0.05"
    assert fence_options(fenced, scene, DEFAULT_PATTERN, CFG) == {"range_floor": False}
    assert fence_options(fenced + "&range_floor=1", scene, DEFAULT_PATTERN, CFG) == {}
    assert "range_floor" not in fence_options("px4-sih?instance=5", scene, DEFAULT_PATTERN, CFG)


@pytest.mark.parametrize(
    ("vehicle", "option"),
    [
        ("mavlink:tcp:127.0.0.1:9?min_height_m=0.05", "fence_xy_m=46"),  # default +-20 m
        ("sitl?fence_xy_m=30", "fence_xy_m=46"),
        ("px4-sih?fence_xy_m=45", "fence_xy_m=46"),
        ("mavlink:tcp:127.0.0.1:9?fence_xy_m=50", "min_height_m=0.05"),  # default floor 0.5
        ("sitl?min_height_m=0.15", "min_height_m=0.05"),
        ("sitl?altitude_m=1&fence_height_m=3", "fence_height_m=4"),
    ],
)
def test_a_scene_outside_the_fence_is_refused_naming_the_option(vehicle, option):
    with pytest.raises(ConfigError) as err:
        fence_options(vehicle, default_scene(), DEFAULT_PATTERN, CFG)
    msg = str(err.value)
    assert "\n" not in msg and f"set the vehicle option {option}" in msg


@pytest.mark.parametrize(
    "vehicle",
    [
        "mavlink:tcp:127.0.0.1:9?min_height_m=0.05",  # nothing listens there
        "sitl?binary=/nonexistent/arducopter&fence_xy_m=30",  # no binary to launch
    ],
)
def test_cli_refuses_before_anything_flies(tmp_path, vehicle):
    """Neither vehicle could fly (no autopilot at the URL, no simulator binary): the refusal
    comes before the connection and the launch, so it cannot come from a flight."""
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cotsuav", "mission", "--model", str(model), "--out", str(out)]
    res = subprocess.run(
        [*cmd, "--vehicle", vehicle],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "fence_xy_m=46" in lines[0], res.stderr
    assert not (out / "mission.json").exists()


def test_a_small_scene_fits_the_default_box(tmp_path):
    scene = tmp_path / "scene.json"
    scene.write_text(
        json.dumps(
            {
                "home": [2, 2],
                "pile": [{"colour": "red", "x": 4, "y": 2}],
                "wall": {"origin": [3, 5], "heading_deg": 0},
            }
        )
    )
    model = tmp_path / "model.json"
    write_model(paper_model(), model)
    # Refused only for the floor (the default box +-20 m holds the scene): a shortened
    # mission with one brick reaches (3.15, 5) m.
    with pytest.raises(ConfigError, match="min_height_m=0.05"):
        mission_stage(
            model, tmp_path / "o", vehicle="mavlink:tcp:127.0.0.1:9", scene_file=scene, bricks=1
        )
