"""The brick-wall mission: one UAV, a state machine per brick, any vehicle backend.

Per brick: take off -> fly to the pile (unladen profile) -> align over the brick by vision
-> +-8 cm gate -> descend -> grip -> ascend -> fly to the wall (laden profile) -> align over
the slot by vision -> +-8 cm gate -> descend -> release -> ascend -> next brick; home and land
at the end or when the time runs out. A grip that misses (the magnet lands more than the grip
tolerance off the brick's centre) and a placement that the camera sees off the slot retry
from the hover above; an align that times out retries, then skips the brick. While carrying,
the gripper drops the brick if the load's acceleration passes its limit: the drop is recorded
and the mission goes on. Orange bricks need two UAVs and are skipped with that reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..control import build_controller, smc_gains
from ..vehicles.base import Vehicle
from ..wind import DrydenWind
from .scene import BRICK_HEIGHT_M, BRICK_WIDTH_M, BRICKS, CHALLENGE_TIME_S, Brick, Scene, Slot
from .sensors import Camera, CameraSpec, Gripper

PHASES = (
    "takeoff",
    "goto_pile",
    "align_brick",
    "descend_grip",
    "ascend",
    "goto_wall",
    "align_slot",
    "descend_place",
    "ascend_after",
    "goto_home",
    "land",
    "done",
)
CLIMB_SPEED_MPS = 1.0
#: Height (m) over home where the mission hands the landing to the vehicle's own.
LAND_HANDOVER_M = 0.3
#: Low-pass time constant (s) of a load acceleration estimated from measured velocity.
ACCEL_FILTER_S = 0.1


@dataclass(frozen=True)
class MissionConfig:
    """Mission parameters (SI units)."""

    cruise_height_m: float = 2.5
    hover_above_m: float = 1.0
    gate_band_m: float = 0.08
    gate_hold_s: float = 1.0
    approach_radius_m: float = 0.4
    contact_m: float = 0.03
    grip_tolerance_m: float = 0.08
    max_retries: int = 3
    goto_timeout_s: float = 60.0
    align_timeout_s: float = 20.0
    vertical_timeout_s: float = 20.0
    time_limit_s: float = CHALLENGE_TIME_S
    laden_profile: str = "laden"
    unladen_profile: str = "unladen"
    layers: int = 1
    max_bricks: int | None = None
    camera: CameraSpec = field(default_factory=CameraSpec)
    gripper: Gripper = field(default_factory=Gripper)


@dataclass
class _Job:
    slot: Slot
    brick: Brick | None
    started_s: float = float("nan")
    finished_s: float = float("nan")
    retries: int = 0
    outcome: str = "pending"
    reason: str | None = None
    error_xy: tuple[float, float] | None = None


def plan_jobs(scene: Scene, pattern: tuple[str, ...], cfg: MissionConfig) -> list[_Job]:
    """Which brick goes to which slot, in building order.

    Each red, green or blue slot of the first ``cfg.layers`` layers gets the nearest free
    brick of its colour on the pile; orange slots, slots with no brick left and those past
    ``cfg.max_bricks`` are planned as skipped, with the reason.
    """
    free = list(scene.pile)
    jobs = []
    for slot in scene.slots(pattern, cfg.layers):
        if slot.colour == "orange":
            jobs.append(
                _Job(
                    slot,
                    None,
                    outcome="skipped",
                    reason="orange bricks need two UAVs (no cooperative carry)",
                )
            )
            continue
        same = [b for b in free if b.colour == slot.colour]
        if not same:
            jobs.append(_Job(slot, None, outcome="skipped", reason="no brick left on pile"))
            continue
        brick = min(same, key=lambda b: np.hypot(b.x - slot.x, b.y - slot.y))
        free.remove(brick)
        jobs.append(_Job(slot, brick))
    if cfg.max_bricks is not None:
        todo = [j for j in jobs if j.outcome == "pending"][cfg.max_bricks :]
        for j in todo:
            j.outcome, j.reason = "skipped", "not asked for (--bricks)"
    return jobs


class Mission:
    """Fly a brick-wall mission on ``vehicle`` (``n = 1``) with a controller file's SMC."""

    def __init__(
        self,
        vehicle: Vehicle,
        ctrl: dict,
        scene: Scene,
        pattern: tuple[str, ...],
        config: MissionConfig | None = None,
        wind: DrydenWind | None = None,
        seed: int | None = 0,
    ) -> None:
        if vehicle.n != 1:
            raise ValueError("a mission flies one vehicle")
        self.vehicle, self.scene, self.cfg = vehicle, scene, config or MissionConfig()
        self.wind = wind
        self.controller = build_controller(ctrl, "smc", self.cfg.unladen_profile, dt=vehicle.dt)
        self.gains = {
            p: smc_gains(ctrl, p) for p in (self.cfg.laden_profile, self.cfg.unladen_profile)
        }
        self.camera = Camera(self.cfg.camera, seed=seed)
        self.jobs = plan_jobs(scene, pattern, self.cfg)
        self.timeline: list[tuple[float, int, float, float]] = []
        self._accel = _LoadAcceleration()

    # -- flight ---------------------------------------------------------------------
    def run(self, progress: Callable[[int, int], None] | None = None) -> dict:
        cfg, veh = self.cfg, self.vehicle
        state = veh.reset(np.array([*self.scene.home, 0.0]))
        limits = getattr(veh, "accel_limits_mps2", None)  # an autopilot's, read back
        if limits is not None:
            self.controller.limit_braking(np.asarray(limits, float))
        self.controller.limit_speeds(getattr(veh, "autopilot_speeds_mps", None))
        queue = [j for j in self.jobs if j.outcome == "pending"]
        job = queue.pop(0) if queue else None
        phase, phase_t0, gate_t0, carrying = "takeoff", 0.0, None, False
        self._set_profile(False)
        dt = veh.dt
        steps = int(cfg.time_limit_s / dt) + int(120 / dt)
        for k in range(steps):
            t = state.t
            pos = state.position[0]
            true_pos = _true(veh, "true_position", state.position)[0]
            self._measured_xy = pos[:2]
            if self.wind is not None:
                veh.set_wind(self.wind.step())
            target, climb = None, None
            # --- the state machine: what to aim at now, and when to move on
            if phase == "takeoff":
                climb = cfg.cruise_height_m
                if pos[2] >= cfg.cruise_height_m - 0.15:
                    phase, phase_t0 = ("goto_home" if job is None else "goto_pile"), t
                    if job is not None:
                        job.started_s = t
            elif phase in ("goto_pile", "goto_wall", "goto_home"):
                target = self._goto_target(phase, job)
                if np.linalg.norm(pos - target) < cfg.approach_radius_m:
                    phase, phase_t0 = (
                        {
                            "goto_pile": "align_brick",
                            "goto_wall": "align_slot",
                            "goto_home": "land",
                        }[phase],
                        t,
                    )
                    self.camera.reset()
                    gate_t0 = None
                elif t - phase_t0 > cfg.goto_timeout_s:
                    phase, phase_t0 = self._fail(job, "goto timeout", carrying, t), t
                    carrying = False
            elif phase in ("align_brick", "align_slot", "descend_grip", "descend_place"):
                aim = self._aim(job, phase)
                est = self.camera.update(t, true_pos, pos, aim)
                xy = aim[:2] if est is None else est
                descending = phase.startswith("descend")
                z = aim[2] + (0.0 if descending else cfg.hover_above_m)
                target = np.array([xy[0], xy[1], z])
                if est is None and descending:
                    target[2] = pos[2]  # lost the target: hold height
                if not descending:
                    inside = est is not None and np.all(np.abs(pos - target) <= cfg.gate_band_m)
                    gate_t0 = (gate_t0 if gate_t0 is not None else t) if inside else None
                    if gate_t0 is not None and t - gate_t0 >= cfg.gate_hold_s:
                        phase, phase_t0 = (
                            ("descend_grip" if phase == "align_brick" else "descend_place"),
                            t,
                        )
                    elif t - phase_t0 > cfg.align_timeout_s:
                        job.retries += 1
                        phase_t0, gate_t0 = t, None
                        if job.retries > cfg.max_retries:
                            phase = self._fail(job, "align timeout", carrying, t)
                            carrying = False
                elif true_pos[2] <= aim[2] + cfg.contact_m:
                    phase, phase_t0, carrying = self._contact(
                        job, phase, true_pos, est, t, carrying
                    )
                    gate_t0 = None
                elif t - phase_t0 > cfg.vertical_timeout_s:
                    # The descent stalled: realign from the hover, or give the brick up.
                    job.retries += 1
                    phase_t0, gate_t0 = t, None
                    if job.retries > cfg.max_retries:
                        phase = self._fail(job, "descent timeout", carrying, t)
                        carrying = False
                    else:
                        phase = "align_brick" if phase == "descend_grip" else "align_slot"
            elif phase in ("ascend", "ascend_after"):
                target = np.array([true_pos[0], true_pos[1], cfg.cruise_height_m])
                if phase == "ascend" and job is not None and job.outcome == "pending":
                    target[:2] = self._hold_xy
                # At cruise height, or stalled below it: move on either way (the transit
                # climbs on its own); after a placement that means the next brick.
                if pos[2] >= cfg.cruise_height_m - 0.15 or t - phase_t0 > cfg.vertical_timeout_s:
                    if phase == "ascend_after":
                        job = queue.pop(0) if queue else None
                        if job is not None:
                            job.started_s = t
                    phase, phase_t0 = self._after_ascend(job, carrying, phase), t
            elif phase == "land":
                # Down to a low hover over home; the SDK's or autopilot's own landing takes
                # it from there (a real aircraft's fence floor sits above the ground).
                target = np.array([*self.scene.home, 0.0])
                if pos[2] < LAND_HANDOVER_M:
                    phase = "done"
            # --- time limit: whatever is left is skipped, go home
            if phase not in ("goto_home", "land", "done") and t > cfg.time_limit_s - 90.0:
                for j in ([job] if job is not None else []) + queue:
                    if j.outcome == "pending":
                        j.outcome, j.reason = "skipped", "time limit"
                        if carrying and j is job:
                            j.reason += " (the brick carried was set down off the wall)"
                queue, job = [], None
                if carrying:
                    carrying = False
                    veh.set_payload(0.0)
                phase, phase_t0 = "ascend_after", t
            if phase == "done":
                break
            # --- command
            if climb is not None:
                rate = np.clip(1.5 * (climb - pos[2]), -CLIMB_SPEED_MPS, CLIMB_SPEED_MPS)
                cmd = self.controller.bounded(np.array([[0.0, 0.0, rate]]))
            else:
                cmd = self.controller.command(state.position, state.velocity, target[None])
            veh.command(cmd)
            state = veh.step()
            # --- the magnet: the brick stays only while the load's acceleration is small
            accel = self._accel.update(veh, state)
            if carrying and not self.cfg.gripper.holds(accel):
                job.outcome, job.reason = "dropped", "gripper acceleration limit exceeded"
                carrying = False
                veh.set_payload(0.0)
                self._set_profile(False)
                phase, phase_t0 = "ascend_after", state.t
            if k % 5 == 0:
                self.timeline.append(
                    (
                        state.t,
                        PHASES.index(phase),
                        float(np.linalg.norm(state.velocity[0])),
                        float(veh.payload[0]) if hasattr(veh, "payload") else 0.0,
                    )
                )
            if progress is not None and k % 250 == 0:
                progress(min(k, steps), steps)
        if progress is not None:
            progress(steps, steps)
        return self._report(state.t, phase == "done")

    # -- helpers ------------------------------------------------------------------------
    def _set_profile(self, laden: bool) -> None:
        name = self.cfg.laden_profile if laden else self.cfg.unladen_profile
        self.controller.set_gains(self.gains[name])

    def _goto_target(self, phase: str, job: _Job | None) -> np.ndarray:
        cfg = self.cfg
        if phase == "goto_home" or job is None:
            return np.array([*self.scene.home, cfg.cruise_height_m])
        p = self._aim(job, "align_brick" if phase == "goto_pile" else "align_slot")
        return np.array([p[0], p[1], p[2] + cfg.hover_above_m])

    @staticmethod
    def _aim(job: _Job, phase: str) -> np.ndarray:
        """Where the magnet must go: the top of the brick, or the top of the slot."""
        if phase in ("align_brick", "descend_grip"):
            return np.array([job.brick.x, job.brick.y, BRICK_HEIGHT_M])
        return np.array([job.slot.x, job.slot.y, job.slot.z_top])

    def _contact(
        self,
        job: _Job,
        phase: str,
        true_pos: np.ndarray,
        est: np.ndarray | None,
        t: float,
        carrying: bool,
    ) -> tuple[str, float, bool]:
        self._hold_xy = true_pos[:2].copy()
        if phase == "descend_grip":
            off = true_pos[:2] - np.array([job.brick.x, job.brick.y])
            if np.all(np.abs(off) <= self.cfg.grip_tolerance_m):
                self.vehicle.set_payload(job.brick.mass_kg)
                self._set_profile(True)
                return "ascend", t, True
            job.retries += 1  # the magnet missed the plate: go up and align again
            return self._retry_or_skip(job, "grip failed", carrying, t), t, carrying
        slot_xy = np.array([job.slot.x, job.slot.y])
        # The camera sees the slot relative to the vehicle: the vehicle's offset from the slot
        # is its measured position minus the slot's estimated one.
        seen = None if est is None else self._measured_xy - est
        if seen is not None and np.all(np.abs(seen) <= self.cfg.gate_band_m):
            off = true_pos[:2] - slot_xy
            job.outcome, job.error_xy = "placed", (float(off[0]), float(off[1]))
            job.finished_s = t
            self.vehicle.set_payload(0.0)
            self._set_profile(False)
            return "ascend_after", t, False
        job.retries += 1  # the camera sees the brick off the slot: lift and realign
        return self._retry_or_skip(job, "placement off the slot", carrying, t), t, carrying

    def _retry_or_skip(self, job: _Job, reason: str, carrying: bool, t: float) -> str:
        if job.retries > self.cfg.max_retries:
            return self._fail(job, reason, carrying, t)
        return "ascend"

    def _fail(self, job: _Job | None, reason: str, carrying: bool, t: float) -> str:
        if job is not None:
            job.outcome, job.reason = "skipped", f"{reason} after {job.retries} retries"
            if carrying:
                job.reason += " (the brick carried was set down off the wall)"
        if carrying:
            self.vehicle.set_payload(0.0)
            self._set_profile(False)
        return "ascend_after"

    def _after_ascend(self, job: _Job | None, carrying: bool, phase: str) -> str:
        if job is None:
            return "goto_home"
        if phase == "ascend" and carrying:
            return "goto_wall"
        return "goto_pile" if not carrying else "align_slot"

    def _report(self, t_end: float, landed: bool) -> dict:
        bricks = []
        for j in self.jobs:
            yaw = (
                None
                if j.brick is None
                else float((j.brick.yaw_deg - j.slot.yaw_deg + 180.0) % 360.0 - 180.0)
            )
            bricks.append(
                {
                    "colour": j.slot.colour,
                    "layer": j.slot.layer,
                    "segment": j.slot.segment,
                    "index": j.slot.index,
                    "slot_xy_m": [j.slot.x, j.slot.y],
                    "size_m": [BRICKS[j.slot.colour]["length_m"], BRICK_WIDTH_M],
                    "brick_id": None if j.brick is None else j.brick.id,
                    "outcome": j.outcome,
                    "reason": j.reason,
                    "retries": j.retries,
                    "placement_error_m": None
                    if j.error_xy is None
                    else {
                        "x": j.error_xy[0],
                        "y": j.error_xy[1],
                        "horizontal": float(np.hypot(*j.error_xy)),
                    },
                    "placement_yaw_error_deg": yaw if j.outcome == "placed" else None,
                    "time_s": (getattr(j, "finished_s", np.nan) - j.started_s)
                    if j.outcome == "placed"
                    else None,
                    "dropped": j.outcome == "dropped",
                }
            )
        placed = [b for b in bricks if b["outcome"] == "placed"]
        skipped: dict[str, int] = {}
        for b in bricks:
            if b["outcome"] == "skipped":
                skipped[b["reason"]] = skipped.get(b["reason"], 0) + 1
        worst = max(
            (
                max(abs(b["placement_error_m"]["x"]), abs(b["placement_error_m"]["y"]))
                for b in placed
            ),
            default=None,
        )
        return {
            "schema": "cotsuav.mission/1",
            "bricks": bricks,
            "totals": {
                "placed": len(placed),
                "dropped": sum(b["dropped"] for b in bricks),
                "skipped": sum(skipped.values()),
                "skipped_reasons": skipped,
                "total_time_s": float(t_end),
                "mean_time_per_brick_s": float(np.mean([b["time_s"] for b in placed]))
                if placed
                else None,
                "max_abs_placement_error_m": worst,
                "within_30_minutes": bool(t_end <= CHALLENGE_TIME_S),
                "time_limit_s": self.cfg.time_limit_s,
                "within_time_limit": bool(t_end <= self.cfg.time_limit_s),
                "landed_home": bool(landed),
            },
        }


def _true(veh: Vehicle, attr: str, fallback: np.ndarray) -> np.ndarray:
    value = getattr(veh, attr, None)
    return fallback if value is None else value


class _LoadAcceleration:
    """The load's acceleration: the vehicle's own if it reports one (simulators), else the
    measured velocity's rate of change over the real time between samples, low-passed over
    :data:`ACCEL_FILTER_S` so that sensor noise is not taken for a jerk of the load."""

    def __init__(self) -> None:
        self._t: float | None = None
        self._v: np.ndarray | None = None
        self._a = np.zeros(3)

    def update(self, veh: Vehicle, state) -> np.ndarray:
        acc = getattr(veh, "acceleration", None)
        if acc is not None:
            return np.asarray(acc)[0]
        v = state.velocity[0]
        if self._t is not None and state.t > self._t:
            dt = state.t - self._t
            raw = (v - self._v) / dt
            self._a += dt / (ACCEL_FILTER_S + dt) * (raw - self._a)
        self._t, self._v = state.t, v.copy()
        return self._a
