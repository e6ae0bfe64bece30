"""The identification campaign: which sine and step experiments to fly on which axis.

The paper's campaign (Section 4): sine runs over 0.4-15 rad/s at amplitudes 0.5-5 m/s on
x/y and up to 3 m/s on z, then steps of 1-5 m/s (z: 1-3 m/s), sampled at 50 Hz.

:meth:`Campaign.for_autopilot` sizes the same frequency range for a real (or SITL) autopilot
flown in one session inside a geofence: smaller amplitudes, every run started where its
travel stays centred on the middle of the flight volume, and steps that go out and back.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

SAMPLE_RATE_HZ = 50.0
#: Step heights of :meth:`Campaign.for_autopilot` (m/s), out and back: 0.9 of the backend's
#: default horizontal speed limit and 0.6 of its vertical one at most (room for the off-axis
#: hold), and the smallest large enough to stand above the noise. On z the noise is an
#: autopilot's vertical velocity estimate wandering by a few hundredths of a m/s, a share of
#: the step that falls with it: over 18-20 PX4 SIH z recordings the steps of 1, 1.125 and
#: 1.25 m/s validated at 4.41, 3.95 and 3.76 % MAPD on average, and one random PX4 tune's z
#: (seed 300 of the note on issue 10) at 5.25 / 7.74 % mean / max, its 1 m/s step 7.74 %;
#: flown again with these steps, 4.24 / 6.42 %, the steps 3.0-4.0 %. The way back, -1.5 m/s,
#: is the descent speed limit (PX4's ``MPC_Z_VEL_MAX_DN``, ArduCopter's ``WPNAV_SPEED_DN``).
AUTOPILOT_STEPS_XY = (2.0, 3.0, 4.5)
AUTOPILOT_STEPS_Z = (1.25, 1.375, 1.5)
#: The z reversal of :meth:`Campaign.for_autopilot` (m/s): up at the first, then down at the
#: second. A reversal is the largest change of velocity a run can ask for, and z's is bounded
#: by the climb and descent speed limits (PX4's ``MPC_Z_VEL_MAX_UP`` 3 and ``_DN`` 1.5 m/s,
#: ArduCopter's ``WPNAV_SPEED_UP`` 2.5 and ``_DN`` 1.5): 4 m/s of change. Behind a jerk limit
#: ``j`` the acceleration reaches at most ``sqrt(dv j)``, so with ``PSC_JERK_Z`` at its
#: default and floor of 5 m/s^3 the symmetric 1.25 m/s step's 2.5 m/s reversal peaks at
#: 3.5 m/s^2 and this one at 4.5.
AUTOPILOT_REVERSAL_Z = (2.5, 1.5)
#: Its way up climbs in two stairs, held 1.2 and 1.6 s, and its way down passes a stair
#: halfway for :data:`REVERSAL_STAIR_S`: one step each way asked more thrust than a heavy
#: vehicle without a shaper has (PX4 SIH at 1.5 kg rose at 2.2 m/s^2 where its model asked for
#: far more, and braked late: 21.9 % MAPD on that run; 11.4 % with the stairs up), each jump
#: up about the campaign's largest z step; the second stair outlasts its jerk-limited rise
#: at 5 m/s^3 (0.95 s for its 1.125 m/s) and ArduCopter's z lag (about 0.3 s). A shaper
#: still ramping sees one reversal. The way down holds until it is back at its start.
AUTOPILOT_REVERSAL_Z_HOLDS_S = (1.2, 1.6)
#: The first stair's share of the reversal's climb, and the hold (s) of the stair halfway
#: down.
STAIR_FRACTION = 0.55
REVERSAL_STAIR_S = 0.4


@dataclass(frozen=True)
class Experiment:
    """One run: a sine or a step of the velocity command on one axis.

    Attributes
    ----------
    run : str
        Run id.
    kind : {"sine", "step"}
    axis : {"x", "y", "z"}
    amplitude : float
        Sine amplitude or step height (m/s).
    omega : float
        Sine frequency (rad/s); NaN for steps.
    duration_s : float
        Length of the run (s).
    step_at_s : float
        Time of the step (s), steps only.
    back_at_s : float
        Time the step reverses to ``-amplitude`` (s), steps only; infinite: a plain step.
    stairs : tuple of (float, float)
        A step run's command as ``(time s, command m/s)`` pairs in time order, each held from
        its time on (zero before the first); empty: the step of ``step_at_s`` and
        ``back_at_s``. ``amplitude`` is then the largest command's size.
    start_m : tuple of float, optional
        Start point of the run (ENU, m, from the vehicle's origin); None: the vehicle's
        default (session vehicles only: batched simulations always start at the origin).
    """

    run: str
    kind: str
    axis: str
    amplitude: float
    omega: float
    duration_s: float
    step_at_s: float = 0.0
    back_at_s: float = float("inf")
    stairs: tuple[tuple[float, float], ...] = ()
    start_m: tuple[float, float, float] | None = None

    @property
    def axis_index(self) -> int:
        return "xyz".index(self.axis)

    def command(self, t: np.ndarray) -> np.ndarray:
        """Commanded velocity (m/s) on this run's axis at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        if self.kind == "sine":
            return self.amplitude * np.sin(self.omega * t)
        a = self.amplitude
        if not self.stairs:
            return np.where(t >= self.back_at_s, -a, np.where(t >= self.step_at_s, a, 0.0))
        out = np.zeros_like(t)
        for at, level in self.stairs:
            out = np.where(t >= at, level, out)
        return out

    def travel_m(self) -> float:
        """Nominal travel (m) along the axis from the start point, for a unit-gain vehicle:
        ``2 A / omega`` for a sine started at rest (it swings from 0 to that and back), the
        height times the hold for a step (out and back, or out only)."""
        if self.kind == "sine":
            return 2.0 * self.amplitude / self.omega
        if self.stairs:  # the farthest it gets from its start
            times = [at for at, _ in self.stairs] + [self.duration_s]
            moves = [v * (b - a) for (a, v), b in zip(self.stairs, times[1:], strict=True)]
            return float(np.max(np.abs(np.cumsum(moves))))
        hold = min(self.back_at_s, self.duration_s) - self.step_at_s
        return self.amplitude * hold


@dataclass(frozen=True)
class Campaign:
    """Parameters of an identification campaign (SI units)."""

    axes: tuple[str, ...] = ("x", "y", "z")
    omegas: tuple[float, ...] = tuple(np.geomspace(0.4, 15.0, 14).round(4))
    sine_amplitudes_xy: tuple[float, ...] = (0.5, 1.5, 3.0, 5.0)
    sine_amplitudes_z: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0)
    step_heights_xy: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)
    step_heights_z: tuple[float, ...] = (1.0, 2.0, 2.5)
    #: Settling time before the periods that are analysed (s).
    settle_s: float = 5.0
    #: Settled periods recorded per sine run.
    periods: int = 4
    #: Shortest sine run (s), so fast sines still give many periods.
    min_sine_s: float = 12.0
    step_at_s: float = 1.0
    step_hold_s: float = 10.0
    #: Hold of the z steps (s); None: ``step_hold_s``.
    step_hold_z_s: float | None = None
    #: Longest travel (m) of an x/y step each way: a larger step holds for less than
    #: ``step_hold_s``. None: every x/y step holds ``step_hold_s``.
    step_travel_m: float | None = None
    sample_rate_hz: float = SAMPLE_RATE_HZ
    #: Steps go out and back: ``+h`` for ``step_hold_s``, then ``-h`` for as long.
    step_out_and_back: bool = False
    #: A z run up at the first speed (m/s) and back down at the second until it is back at
    #: its start, each way in two stairs; None: no such run.
    step_reversal_z: tuple[float, float] | None = None
    #: Holds (s) of ``step_reversal_z``'s two stairs up.
    step_reversal_z_holds_s: tuple[float, float] = AUTOPILOT_REVERSAL_Z_HOLDS_S
    #: Height (m) of the centre of the flight volume; when set, every run starts offset from
    #: ``(0, 0, start_height_m)`` along its axis by half its travel, so that it swings about
    #: that centre (session vehicles). None: every run starts at the vehicle's default.
    start_height_m: float | None = None

    @classmethod
    def for_autopilot(
        cls, axes: tuple[str, ...] = ("x", "y", "z"), quick: bool = False
    ) -> Campaign:
        """The campaign for a real or SITL autopilot flown in one session (one take-off).

        Frequencies: the paper's range 0.4-15 rad/s (10 of them; ``quick``: 6 over 0.4-8
        rad/s, the fewest ``identify`` accepts: above that an autopilot's own limits leave
        nothing linear to measure). Sines of 0.5 and 1 m/s on x/y, 0.3 and 0.6 m/s on z (two
        amplitudes, so the LTI gate can see a limiter lower the larger one's gain), each
        resting ``settle_s`` = 10 s before its analysed periods. Steps out and back of
        :data:`AUTOPILOT_STEPS_XY` (2-4.5 m/s) and :data:`AUTOPILOT_STEPS_Z` (1.25-1.5 m/s): the
        reversal asks for twice the height, so the acceleration limit shows, and the largest
        holds it long enough to tell it from the jerk limit (the 4.5 m/s step's 9 m/s
        reversal holds ArduCopter's 6 m/s^2 with 6 m/s^3 for 0.5 s; a 3 m/s step left
        ``WPNAV_ACCEL`` 400-600 barely reached, read 9-22 % low). On z the climb and descent
        speed limits bound a symmetric reversal (2.5 m/s, whose peak behind ``PSC_JERK_Z`` 5
        is 3.5 m/s^2), so z also flies :data:`AUTOPILOT_REVERSAL_Z`, up at 2.5 m/s then down
        at 1.5 m/s back to its start, each way in two stairs
        (:data:`AUTOPILOT_REVERSAL_Z_HOLDS_S`; 4 m/s of change: without it
        ``WPNAV_ACCEL_Z=450`` went unfound). x/y steps hold 10 s
        each way, or 30 m of travel (the 4.5 m/s step: 6.6 s), because a velocity loop with an
        integrator creeps for seconds after its fast rise (PX4's PID on SIH's drag: a
        pole-zero pair near 6.5 and 4.5 s); z steps 4 s (its pair is near 2.3 and 2 s). The
        steps are no smaller because an autopilot's velocity estimate wanders by a few
        hundredths of a m/s for seconds, which no model follows: the smaller the step, the
        larger its share (the README's "x steps of 2-3 m/s", "z steps as large as the height
        allows" and "A larger x/y step" give the flights).

        Every run is centred on a point 5 m above the take-off point: nothing goes further than
        15 m from it horizontally (default geofence +-20 m) or outside 2-8 m of height
        (fence 0.5-10 m; the 1.5 m/s z step and the z reversal, 2.0-8.0 and 2.1-7.9 m for a
        vehicle without lag), and no command
        exceeds 4.5 m/s (limits 5 m/s horizontal, 3 m/s vertical). Flight time:
        :meth:`flight_time_s`, plus the return to the start point and
        the rest there before each run.
        """
        common = dict(
            axes=axes,
            step_at_s=1.0,
            step_out_and_back=True,
            start_height_m=5.0,
            settle_s=10.0,
            step_hold_s=10.0,
            step_hold_z_s=4.0,
            step_travel_m=30.0,
            step_reversal_z=AUTOPILOT_REVERSAL_Z,
        )
        if quick:
            return cls(
                omegas=tuple(np.geomspace(0.4, 8.0, 6).round(4)),
                sine_amplitudes_xy=(0.5, 1.0),
                sine_amplitudes_z=(0.3, 0.6),
                step_heights_xy=AUTOPILOT_STEPS_XY,
                step_heights_z=AUTOPILOT_STEPS_Z,
                periods=2,
                min_sine_s=8.0,
                **common,
            )
        return cls(
            omegas=tuple(np.geomspace(0.4, 15.0, 10).round(4)),
            sine_amplitudes_xy=(0.5, 1.0),
            sine_amplitudes_z=(0.3, 0.6),
            step_heights_xy=AUTOPILOT_STEPS_XY,
            step_heights_z=AUTOPILOT_STEPS_Z,
            periods=4,
            min_sine_s=12.0,
            **common,
        )

    def within_speeds(self, horizontal: float, up: float, down: float) -> Campaign:
        """This campaign with every command within an autopilot's speed limits (m/s,
        horizontal, climb and descent; positive): each group of amplitudes (x/y sines, x/y
        steps, z sines, z steps) that has one above its limit scaled so that its largest is
        at it, and the z reversal's climb and descent each cut to its limit; an axis not
        flown is left as it is, and so is the campaign where nothing is above.

        Beyond its limits an autopilot does not fly the command asked: PX4 clips it, and
        ArduCopter's GUIDED raises its z acceleration and jerk limits by twice the ratio of
        its shaped velocity to the limit, so that the limiter the model holds is not the one
        flown. An out-and-back step goes to ``+h`` and ``-h``, and z's sines swing both
        ways: both are bounded by the lower of climb and descent.
        """
        changes = {}
        if {"x", "y"} & set(self.axes):
            changes["sine_amplitudes_xy"] = _within(self.sine_amplitudes_xy, horizontal)
            changes["step_heights_xy"] = _within(self.step_heights_xy, horizontal)
        if "z" in self.axes:
            z_both = min(up, down)
            z_steps = z_both if self.step_out_and_back else up
            changes["sine_amplitudes_z"] = _within(self.sine_amplitudes_z, z_both)
            changes["step_heights_z"] = _within(self.step_heights_z, z_steps)
            if self.step_reversal_z is not None:
                climb, descent = self.step_reversal_z
                changes["step_reversal_z"] = (min(climb, up), min(descent, down))
        return replace(self, **changes)

    def flight_time_s(self) -> float:
        """Sum of the run durations (s of vehicle time), without the returns and rests."""
        return float(sum(e.duration_s for e in self.experiments()))

    @classmethod
    def quick(cls, axes: tuple[str, ...] = ("x", "y", "z")) -> Campaign:
        """A shortened campaign for tests and the quick demo (fewer runs, shorter runs)."""
        return cls(
            axes=axes,
            omegas=tuple(np.geomspace(0.4, 15.0, 12).round(4)),
            sine_amplitudes_xy=(0.5, 2.0, 5.0),
            sine_amplitudes_z=(0.5, 1.5, 3.0),
            step_heights_xy=(1.0, 3.0, 5.0),
            step_heights_z=(1.0, 3.0),
            settle_s=4.0,
            periods=3,
            min_sine_s=8.0,
            step_hold_s=6.0,
        )

    def experiments(self) -> list[Experiment]:
        """All runs of the campaign, sines first, in a stable order with readable ids."""
        out: list[Experiment] = []
        for axis in self.axes:
            amps = self.sine_amplitudes_z if axis == "z" else self.sine_amplitudes_xy
            for i, w in enumerate(self.omegas):
                length = max(self.min_sine_s, self.settle_s + self.periods * 2 * np.pi / w)
                for a in amps:
                    out.append(
                        self._centred(
                            Experiment(f"{axis}-sine-w{i:02d}-a{a:g}", "sine", axis, a, w, length)
                        )
                    )
        for axis in self.axes:
            heights = self.step_heights_z if axis == "z" else self.step_heights_xy
            for h in heights:
                hold = self.step_hold_s
                if axis == "z" and self.step_hold_z_s is not None:
                    hold = self.step_hold_z_s
                if axis != "z" and self.step_travel_m is not None:
                    hold = min(hold, np.floor(10.0 * self.step_travel_m / h) / 10.0)  # 0.1 s
                back = self.step_at_s + hold
                end = back + (hold if self.step_out_and_back else 0.0)
                e = Experiment(
                    f"{axis}-step-{h:g}",
                    "step",
                    axis,
                    h,
                    float("nan"),
                    end,
                    step_at_s=self.step_at_s,
                    back_at_s=back if self.step_out_and_back else float("inf"),
                )
                out.append(self._centred(e))
            if axis == "z" and self.step_reversal_z is not None:
                out.append(self._centred(self._reversal_z()))
        return out

    def _reversal_z(self) -> Experiment:
        """The z run of ``step_reversal_z``: up in two stairs, held
        ``step_reversal_z_holds_s``, then down through a stair halfway until back at its
        start (nominally)."""
        up, down = self.step_reversal_z
        first, second = self.step_reversal_z_holds_s
        mid = round(self.step_at_s + first, 3)
        back = round(mid + second, 3)
        # the first stair a little over half the height, so that it is the run's onset
        # (dataset.step_onset: half the height from the start) whatever the rounding
        low = STAIR_FRACTION * up
        # down through a stair halfway, briefly: a shaper still ramping sees one reversal, a
        # vehicle without one two jumps of half the change
        half = 0.5 * (up - down)
        down_at = round(back + REVERSAL_STAIR_S, 3)
        climb = low * first + up * second + half * REVERSAL_STAIR_S
        return Experiment(
            f"z-stairs-{up:g}-back-{down:g}",
            "step",
            "z",
            up,
            float("nan"),
            round(down_at + climb / down, 2),
            step_at_s=self.step_at_s,
            back_at_s=back,
            stairs=((self.step_at_s, low), (mid, up), (back, half), (down_at, -down)),
        )

    def _centred(self, e: Experiment) -> Experiment:
        """``e`` started half its travel before the centre of the flight volume (if any)."""
        if self.start_height_m is None:
            return e
        start = np.array([0.0, 0.0, self.start_height_m])
        start[e.axis_index] -= 0.5 * e.travel_m()
        return replace(e, start_m=tuple(float(v) for v in start.round(2)))


def _within(amplitudes: tuple[float, ...], limit: float) -> tuple[float, ...]:
    """``amplitudes`` scaled so that the largest is ``limit`` where it is above it (to mm/s)."""
    top = max(amplitudes, default=0.0)
    if top <= limit:
        return amplitudes
    return tuple(round(a * limit / top, 3) for a in amplitudes)
