"""Helpers for the MAVLink tests: a simulated autopilot on 127.0.0.1 and short-flight options."""

from __future__ import annotations

import threading
from contextlib import contextmanager

import numpy as np

from cotsuav.vehicles.mavlink.peer import SimulatedAutopilot
from cotsuav.vehicles.mavlink.peer_config import PeerConfig

#: Backend options for short test flights (low take-off, short settle and hold, tight bounds).
FAST = dict(
    altitude_m=1.0,
    settle_s=0.2,
    settle_tolerance_m=0.15,
    hold_before_land_s=0.2,
    connect_timeout_s=3.0,
    estimate_timeout_s=6.0,
    takeoff_timeout_s=10.0,
    land_timeout_s=10.0,
    reset_timeout_s=10.0,
)


@contextmanager
def peer(**config):
    """A started :class:`SimulatedAutopilot` (fast heartbeats, quick climb and descent)."""
    cfg = PeerConfig(**{"heartbeat_hz": 5.0, "land_mps": 2.0, **config})
    sim = SimulatedAutopilot(cfg)
    sim.start()
    try:
        yield sim
    finally:
        sim.stop()


def velocity_setpoints(sim: SimulatedAutopilot) -> list:
    """The velocity setpoints the peer accepted (type_mask with velocity used)."""
    return [r for r in sim.setpoints() if not r.fields["type_mask"] & 0b111000]


def truth(sim: SimulatedAutopilot) -> tuple[np.ndarray, np.ndarray, np.ndarray, list, list]:
    """The peer's true trajectory: time (s), ENU position (m), ENU velocity (m/s), modes, armed."""
    rows = list(sim.truth)
    t = np.array([r[0] for r in rows]) / 1e3
    pos = np.array([r[1] for r in rows])
    vel = np.array([r[2] for r in rows])
    return t, pos, vel, [r[3] for r in rows], [r[4] for r in rows]


@contextmanager
def telemetry_holes(sim: SimulatedAutopilot, count: int, hole_s: float = 0.2, after_s: float = 0.5):
    """Pause the peer's telemetry for ``hole_s`` (s), ``after_s`` into each of the first
    ``count`` runs (a run starts at the first non-zero velocity setpoint after a ``reset()``:
    after position setpoints, or after the rest's zero-velocity ones when the vehicle was at
    the start point already); yields a list that counts the holes made."""
    made: list[int] = []
    stop = threading.Event()

    def watch() -> None:
        seen, after_position, zeros = 0, False, 0
        while not stop.is_set() and len(made) < count:
            rows = sim.setpoints()
            if seen >= len(rows):
                stop.wait(0.02)
                continue
            r, seen = rows[seen], seen + 1  # every setpoint in order, none skipped
            velocity = np.asarray(r.fields["velocity_ned"])
            zeros = zeros + 1 if not velocity.any() else 0  # exact zeros: a rest, not a sine
            if r.fields["type_mask"] & 0b111000 or zeros >= 2:  # a reset
                after_position = True
            elif after_position and np.abs(velocity).max() > 0.02:
                after_position = False
                stop.wait(after_s)
                sim.telemetry_paused = True
                stop.wait(hole_s)
                sim.telemetry_paused = False
                made.append(r.time_boot_ms)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    try:
        yield made
    finally:
        stop.set()
        thread.join(timeout=2.0)
        sim.telemetry_paused = False
