"""The rest before a run: fly to the run's start point and wait there at rest.

Two ways to rest (option ``rest`` of :class:`~cotsuav.vehicles.mavlink.options.MavlinkOptions`):
on the autopilot's **position hold** (the position setpoint that flew it there), or on a
**zero-velocity command**, so the run's step starts from the same velocity loop it is flown
on. ArduCopter's GUIDED velocity mode goes on correcting the position error a zero-velocity
rest leaves (its runs then started at -0.15 m/s), so a hold is the better rest where it comes
to rest; PX4's hold can swing through the point and never rest (its velocity integrator).
"auto" rests on the hold, and once a hold has not rested within ``hold_rest_s`` it warns and
rests on zero velocity for the rest of the flight.

At rest means slower than 0.2 m/s for ``settle_s`` and slower than 0.05 m/s on average over
it. The average is for a loop that creeps: on zero velocity after braking, PX4 SIH's velocity
integrator carried the vehicle on at up to 0.25 m/s for seconds, mostly under 0.2 m/s,
and one 2 m/s x step started at 0.18 m/s and validated at 10.8 % MAPD (its own best fit 9.4 %).
"""

from __future__ import annotations

import time
import warnings
from collections import deque
from collections.abc import Callable

import numpy as np

from ...errors import NotSettled
from .link import Link
from .options import MavlinkOptions

#: At rest: slower than this (m/s) for ``settle_s`` ...
REST_SPEED_MPS = 0.2
#: ... and slower than this on average over that time (m/s): a velocity loop that creeps
#: after braking (PX4's integrator) passes the first test at 0.2 m/s and would carry that
#: into the run, 10 % of a 2 m/s step, on a pole too slow for the run to outlast.
REST_MEAN_SPEED_MPS = 0.05
#: Arrived at a start point: within the settle tolerance of it and slower than this (m/s), so
#: that braking on the zero-velocity rest stays near it (a position hold that swings through
#: the point never comes to rest on it).
ARRIVAL_SPEED_MPS = 1.0
#: While it rests on a zero-velocity command the vehicle may drift this many settle
#: tolerances from the start point (the run is a velocity command: where exactly it starts
#: matters only for the fence, which is checked with margin).
REST_DRIFT_TOLERANCES = 3.0


class StartPointRest:
    """Flies to a start point and rests there (module docstring).

    Parameters
    ----------
    link : Link
        The vehicle's link (telemetry in, setpoint stream out).
    opts : MavlinkOptions
        ``rest``, ``hold_rest_s``, ``settle_s``, ``settle_tolerance_m``,
        ``reset_timeout_s``, ``telemetry_timeout_s`` are read.
    where : str
        The vehicle's name in messages (``mavlink:URL``).
    safety_stop : callable
        Called with a reason when the telemetry is lost; holds, lands and raises.
    check_flags : callable, optional
        Called whenever the link has flagged a telemetry loss or a geofence breach; holds,
        lands and raises. Every wait watches the flags: a breach while resting (PX4's soft z
        loop sinking on zero velocity) stops the flight then, not at the next run's first
        step.
    """

    def __init__(
        self,
        link: Link,
        opts: MavlinkOptions,
        where: str,
        safety_stop: Callable[[str], None],
        check_flags: Callable[[], None] | None = None,
    ) -> None:
        self.link, self.opts, self.where = link, opts, where
        self._safety_stop = safety_stop
        self._check_flags = check_flags
        #: Whether the rests are on a zero-velocity command (``rest``; "auto" turns to it
        #: when a hold swings).
        self.on_velocity = opts.rest == "velocity"

    def __call__(self, target_ned: np.ndarray) -> None:
        """Fly to ``target_ned`` (NED, m) on position setpoints and rest there for
        ``settle_s``, all within ``reset_timeout_s``. A zero-velocity rest that drifts too
        far is flown again."""
        link, o = self.link, self.opts
        deadline = time.monotonic() + o.reset_timeout_s
        while True:
            link.stream_position(target_ned)
            self.wait(self._arrived(target_ned), "at the start point", deadline)
            if not self.on_velocity:
                if self._rested_on_hold(target_ned, deadline):
                    return
                self.on_velocity = True
                warnings.warn(
                    f"{self.where}: the position hold did not come to rest at the start "
                    f"point within {o.hold_rest_s:g} s; the runs rest on a zero-velocity "
                    "command from now on",
                    stacklevel=3,
                )
            link.stream_velocity(np.zeros(3))
            outcome: list[str] = []
            still = self._at_rest(target_ned, REST_DRIFT_TOLERANCES, outcome)
            self.wait(still, "at rest at the start point", deadline)
            if outcome == ["rested"]:
                return

    def fresh(self):
        """The newest telemetry, or None when it is older than the telemetry timeout."""
        tel = self.link.telemetry
        if tel is None or time.monotonic() - tel.received > self.opts.telemetry_timeout_s:
            return None
        return tel

    def wait(self, predicate: Callable[[], bool], what: str, deadline: float) -> None:
        """Wait until ``deadline`` (monotonic s) for ``predicate``; a telemetry loss is a
        safety stop, a timeout :class:`NotSettled`."""
        if not self._wait_watched(predicate, max(0.0, deadline - time.monotonic())):
            if self.fresh() is None:
                self._safety_stop("telemetry lost while flying to the start point")
            raise NotSettled(f"{self.where}: not {what} within {self.opts.reset_timeout_s:g} s")

    def _wait_watched(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """``link.wait_for(predicate, timeout)``, ended early by a flag of the link (then
        ``check_flags`` stops the flight)."""
        link = self.link
        if self._check_flags is None:
            return link.wait_for(predicate, timeout)

        def flagged() -> bool:
            return link.telemetry_lost or link.fence_breach is not None

        done = link.wait_for(lambda: flagged() or predicate(), timeout)
        if flagged():
            self._check_flags()
        return done

    def _rested_on_hold(self, target_ned: np.ndarray, deadline: float) -> bool:
        """Wait for the position hold to rest within ``settle_tolerance_m`` of ``target_ned``
        for ``settle_s``: True once it has, False after ``hold_rest_s`` when ``rest`` is
        "auto" (and time is left); otherwise the wait runs to ``deadline``."""
        o = self.opts
        held = self._at_rest(target_ned, None, [])
        if o.rest == "auto" and deadline - time.monotonic() > o.hold_rest_s:
            if self._wait_watched(held, o.hold_rest_s):
                return True
            if self.fresh() is None:  # not a hold that swings: a lost link
                self._safety_stop("telemetry lost while resting at the start point")
            return False
        self.wait(held, "at rest at the start point", deadline)
        return True

    def _arrived(self, target_ned: np.ndarray) -> Callable[[], bool]:
        """Predicate: within ``settle_tolerance_m`` of ``target_ned`` and slower than
        :data:`ARRIVAL_SPEED_MPS`."""

        def arrived() -> bool:
            tel = self.fresh()
            if tel is None or not self._close(tel, target_ned, 1.0):
                return False
            return bool(np.linalg.norm(tel.velocity_ned) <= ARRIVAL_SPEED_MPS)

        return arrived

    def _at_rest(
        self, target_ned: np.ndarray, drift_tolerances: float | None, outcome: list[str]
    ) -> Callable[[], bool]:
        """Predicate: slower than :data:`REST_SPEED_MPS` for ``settle_s`` and slower than
        :data:`REST_MEAN_SPEED_MPS` on average over the last ``settle_s`` (``outcome``
        "rested"). On the hold (``drift_tolerances`` None) the time counts only within
        ``settle_tolerance_m`` of ``target_ned``; on zero velocity it counts anywhere, and
        further than ``drift_tolerances`` tolerances ends the wait ("drifted")."""
        since: list[int | None] = [None]
        window: deque[tuple[int, np.ndarray]] = deque()  # (time_boot_ms, velocity NED)
        settle_ms = 1e3 * self.opts.settle_s

        def at_rest() -> bool:
            tel = self.fresh()
            if tel is None:
                return False
            if drift_tolerances is not None and not self._close(tel, target_ned, drift_tolerances):
                outcome.append("drifted")
                return True
            near = drift_tolerances is not None or self._close(tel, target_ned, 1.0)
            if not (near and np.linalg.norm(tel.velocity_ned) <= REST_SPEED_MPS):
                since[0] = None
                window.clear()
                return False
            if since[0] is None:
                since[0] = tel.time_boot_ms
            if not window or window[-1][0] != tel.time_boot_ms:  # polled faster than sent
                window.append((tel.time_boot_ms, np.asarray(tel.velocity_ned, dtype=float)))
            while window[0][0] < tel.time_boot_ms - settle_ms:
                window.popleft()
            if tel.time_boot_ms - since[0] < settle_ms:
                return False
            mean = np.mean([v for _, v in window], axis=0)
            if np.linalg.norm(mean) > REST_MEAN_SPEED_MPS:
                return False
            outcome.append("rested")
            return True

        return at_rest

    def _close(self, tel, target_ned: np.ndarray, tolerances: float) -> bool:
        distance = np.linalg.norm(tel.position_ned - target_ned)
        return bool(distance <= tolerances * self.opts.settle_tolerance_m)
