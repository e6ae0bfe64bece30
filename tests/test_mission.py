"""The brick-wall mission (MBZIRC 2020 Challenge 2) on the built-in vehicle."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cotsuav.cli import app
from cotsuav.identification import paper_model, write_model
from cotsuav.mission import DEFAULT_PATTERN, Mission, MissionConfig, default_scene
from cotsuav.mission.sensors import Camera, CameraSpec
from cotsuav.stages import design_controller
from cotsuav.vehicles import BuiltinVehicle
from cotsuav.wind import DrydenWind

from .test_dataset_cli import _one_line_error


@pytest.fixture(scope="module")
def ctrl() -> dict:
    return design_controller(paper_model(), tune_pd_on=None)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("mission") / "model.json"
    write_model(paper_model(), path)
    return str(path)


def _mission(ctrl, seed=1, wind=True, **cfg):
    veh = BuiltinVehicle(seed=seed)
    w = DrydenWind(5 / 3.6, 270.0, dt=veh.dt, altitude_m=2.5, seed=seed + 1) if wind else None
    return Mission(
        veh, ctrl, default_scene(), DEFAULT_PATTERN, MissionConfig(**cfg), wind=w, seed=seed + 2
    ).run()


def test_one_layer_in_5_kmh_wind_with_gusts_places_all_21_bricks(ctrl, model_file, tmp_path):
    out = tmp_path / "m"
    result = CliRunner().invoke(
        app,
        [
            "mission",
            "--model",
            model_file,
            "--wind-speed",
            "1.3889",
            "--gusts",
            "--seed",
            "4",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "mean time per brick" in result.output
    report = json.loads((out / "mission.json").read_text())
    tot = report["totals"]
    assert tot["placed"] == 21
    assert tot["dropped"] == 0
    assert tot["skipped_reasons"] == {"orange bricks need two UAVs (no cooperative carry)": 2}
    assert tot["max_abs_placement_error_m"] <= 0.08
    assert tot["within_30_minutes"] and tot["landed_home"]
    assert 10 < tot["mean_time_per_brick_s"] < 60
    placed = [b for b in report["bricks"] if b["outcome"] == "placed"]
    assert sorted({b["colour"] for b in placed}) == ["blue", "green", "red"]
    assert all(b["time_s"] > 0 for b in placed)
    for name in ("wall.png", "timeline.png"):
        assert (out / name).stat().st_size > 10_000


def test_unladen_profile_with_a_brick_drops_it_where_laden_does_not(ctrl):
    gentle = _mission(ctrl, max_bricks=4)
    rough = _mission(ctrl, max_bricks=4, laden_profile="unladen")
    assert gentle["totals"]["dropped"] == 0 and gentle["totals"]["placed"] == 4
    assert rough["totals"]["dropped"] >= 3
    reasons = {b["reason"] for b in rough["bricks"] if b["dropped"]}
    assert reasons == {"gripper acceleration limit exceeded"}


def test_a_too_weak_magnet_drops_even_with_the_laden_profile(ctrl):
    from cotsuav.mission.sensors import Gripper

    weak = _mission(ctrl, wind=False, max_bricks=2, gripper=Gripper(limit_mps2=0.3))
    assert weak["totals"]["dropped"] == 2


def test_missed_grips_retry_then_skip_with_the_reason(ctrl):
    # A magnet that must land within 0.5 mm of the centre misses nearly always under 2 cm
    # camera noise: every attempt retries from the hover, then the brick is skipped.
    r = _mission(ctrl, wind=False, max_bricks=1, grip_tolerance_m=0.0005, max_retries=2)
    first = next(b for b in r["bricks"] if b["reason"] and "grip" in b["reason"])
    assert first["outcome"] == "skipped"
    assert first["retries"] == 3
    assert first["reason"] == "grip failed after 3 retries"
    assert r["totals"]["landed_home"]


def test_gate_hold_is_configurable(ctrl):
    quick = _mission(ctrl, wind=False, max_bricks=2, gate_hold_s=0.2)
    slow = _mission(ctrl, wind=False, max_bricks=2, gate_hold_s=3.0)
    # Two gates per brick: at least 2 x 2.8 s more per brick.
    gained = slow["totals"]["mean_time_per_brick_s"] - quick["totals"]["mean_time_per_brick_s"]
    assert gained > 5.0


def test_camera_is_late_noisy_and_drops_frames():
    spec = CameraSpec(rate_hz=10.0, noise_m=0.02, latency_s=0.1, dropout=0.2)
    cam = Camera(spec, seed=0)
    target, here = np.array([1.0, 2.0, 0.2]), np.array([0.0, 0.0, 1.0])
    estimates = []
    first = None
    for k in range(20000):
        t = k * 0.02
        est = cam.update(t, here, here, target)
        if est is not None and first is None:
            first = t
        if k % 5 == 0 and est is not None:
            estimates.append(est.copy())
    assert first == pytest.approx(0.1, abs=1e-9)  # nothing before the latency has passed
    assert cam.lost / (cam.lost + cam.frames) == pytest.approx(0.2, abs=0.02)
    err = np.array(estimates) - target[:2]
    assert err.std(axis=0) == pytest.approx([0.02, 0.02], rel=0.1)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("RRGBGRR" * 3 + "R\n", "22 letters"),
        ("RRGBGRX" + "RRGBGRR" * 2 + "\n", "unknown letter 'X'"),
        ("RRRBGRR" + "RRGBGRR" * 2 + "\n", "segment 1 has 5 R"),
        ("\n", "empty pattern"),
    ],
)
def test_malformed_pattern_refused(tmp_path, model_file, text, needle):
    path = tmp_path / "pattern.txt"
    path.write_text(text)
    out = tmp_path / "m"
    result = CliRunner().invoke(
        app, ["mission", "--model", model_file, "--pattern", str(path), "--out", str(out)]
    )
    _one_line_error(result, str(path), needle)
    assert not out.exists()


@pytest.mark.parametrize(
    "scene, needle",
    [
        ({"pile": [{"colour": "purple", "x": 1, "y": 1}]}, "unknown colour 'purple'"),
        ({"pile": [{"colour": "red", "x": 1}]}, "lacks 'y'"),
        ({"home": [80, 5]}, "outside the 50 x 60 m arena"),
        ({"wall": {"origin": [10, "north"]}}, "must be a finite number"),
        ("[1, 2", "not valid JSON"),
    ],
)
def test_malformed_scene_refused(tmp_path, model_file, scene, needle):
    path = tmp_path / "scene.json"
    path.write_text(scene if isinstance(scene, str) else json.dumps(scene))
    out = tmp_path / "m"
    result = CliRunner().invoke(
        app, ["mission", "--model", model_file, "--scene", str(path), "--out", str(out)]
    )
    _one_line_error(result, str(path), needle)
    assert not out.exists()


def test_a_slow_climb_after_a_placement_moves_on_to_the_next_brick(ctrl):
    # A climb to 10 m cannot finish within 6 s: the mission must still take the next brick,
    # not fly the one it has just placed again.
    r = _mission(ctrl, wind=False, max_bricks=2, cruise_height_m=10.0, vertical_timeout_s=6.0)
    placed = [b for b in r["bricks"] if b["outcome"] == "placed"]
    assert len(placed) == 2
    assert len({b["brick_id"] for b in placed}) == 2
    assert all(b["time_s"] < 120 for b in placed)


def test_a_stalled_descent_retries_at_most_max_retries(ctrl):
    r = _mission(ctrl, wind=False, max_bricks=1, vertical_timeout_s=1.0, max_retries=2)
    first = next(b for b in r["bricks"] if b["reason"] and "descent" in b["reason"])
    assert first["retries"] == 3
    assert first["reason"] == "descent timeout after 3 retries"


def test_placement_check_sees_the_vehicle_off_the_slot(ctrl):
    veh = BuiltinVehicle(seed=0)
    m = Mission(veh, ctrl, default_scene(), DEFAULT_PATTERN, MissionConfig(), seed=0)
    job = next(j for j in m.jobs if j.outcome == "pending")
    slot = np.array([job.slot.x, job.slot.y])
    true = np.array([*(slot + [0.15, 0.0]), job.slot.z_top])
    # A perfect camera: the slot estimate is the slot; the vehicle is 15 cm East of it.
    m._measured_xy = true[:2]
    phase, _, carrying = m._contact(job, "descend_place", true, slot.copy(), 0.0, True)
    assert (phase, carrying, job.retries, job.outcome) == ("ascend", True, 1, "pending")
    m._measured_xy = slot + [0.03, -0.02]
    phase, _, carrying = m._contact(job, "descend_place", true, slot.copy(), 1.0, True)
    assert (phase, carrying, job.outcome) == ("ascend_after", False, "placed")
