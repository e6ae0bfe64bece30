"""The offset (s) between the local monotonic clock and the autopilot's clock since boot.

Estimated from the telemetry as the lower envelope of ``receive time - time_boot``: a sample
is never received before it is stamped, and the earliest arrival is the one the link delayed
least. The estimate creeps upward by :data:`CREEP_S` per sample so it follows a small clock
drift, and restarts from the sample when the offset rises more than :data:`RESET_S` above it
(the autopilot's clock fell behind ours at once: a paused simulator).

A simulator that runs steadily slower than real time makes the offset grow faster than the
creep (PX4 SIH ran at 0.969 of real time on an idle two-core machine: 31 ms/s, the creep is
5 ms/s at 50 samples/s), and an estimate that lags it stamps every command late. So the
offset's rate is fitted too, robustly: on the least offset of each :data:`WINDOW_S` (the
least delayed sample of each), by the Theil-Sen slope over the last :data:`RATE_WINDOWS`
windows. It is taken only when the line fits those minima (all but one within
:data:`FIT_TOLERANCE_S`), and is zero unless its 95 % interval lies above zero: a load that
delays the link for a while lifts a few windows' minima off any line, and the rate taken
before stands. Every sample below the carried estimate still lowers it, so a rate read wrongly
errs by no more than the rate times the age of the least delayed recent sample.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from scipy.stats import theilslopes

#: Upward creep (s per sample) of the estimate, so it follows a small clock drift.
CREEP_S = 1e-4
#: How far (s) the offset may rise above its estimate before the estimate restarts.
RESET_S = 0.25
#: Span (s of local time) of the windows whose least offsets the rate is fitted on.
WINDOW_S = 1.0
#: How many windows' minima the rate is fitted over (the newest), and the fewest it needs.
RATE_WINDOWS = 10
MIN_RATE_WINDOWS = 5
#: How far (s) the windows' minima may lie from the fitted line, all but one, for the rate
#: to be taken; else the rate taken before stands.
FIT_TOLERANCE_S = 0.01
#: Largest rate (s per s) followed: an autopilot clock at no less than 0 times real time. A
#: faster one (ArduCopter SITL's ``--speedup 5``, a rate of -4) lowers every sample below the
#: last, which the envelope follows by itself; no negative rate is taken.
MAX_RATE = 1.0


class ClockOffset:
    """Lower-envelope estimate of ``local time - autopilot time`` (module docstring)."""

    def __init__(self) -> None:
        #: The estimate (s) at the newest sample, None before the first or after a restart.
        self.value: float | None = None
        #: The offset's rate taken (s per s of local time): how much slower the autopilot runs.
        self.rate = 0.0
        self._at = 0.0  # local time (s) of the newest sample
        self._last = 0.0  # its offset (s)
        self._minima: deque[tuple[float, float]] = deque(maxlen=RATE_WINDOWS)
        self._window: tuple[float, float, float] | None = None  # start, least's time, least

    def reset(self) -> None:
        """Forget the estimate (the autopilot rebooted: its clock restarted)."""
        self.value = None
        self.rate = 0.0
        self._minima.clear()
        self._window = None

    def update(self, received_s: float, time_boot_s: float) -> bool:
        """Take one sample received at ``received_s`` (local, s) stamped ``time_boot_s``
        (autopilot, s); whether the estimate restarted from it (the autopilot's clock fell
        behind: a schedule kept on that clock must restart too)."""
        cand = received_s - time_boot_s
        carried = None
        if self.value is not None:
            carried = self.value + self.rate * (received_s - self._at)
        restarted = carried is not None and cand - carried > RESET_S
        if restarted:
            # A jump since the last sample (a paused simulator) starts the rate afresh too; a
            # rise that built up (a rate the fit has not taken yet) keeps the windows' minima.
            if cand - self._last > RESET_S:
                self._minima.clear()
                self._window = None
            self.rate = 0.0
            carried = None
        if carried is None or cand < carried:
            self.value = cand
        else:
            self.value = carried + CREEP_S
        self._at, self._last = received_s, cand
        self._track_minimum(received_s, cand)
        return restarted

    def _track_minimum(self, t: float, cand: float) -> None:
        """Keep each window's least offset; when a window closes, fit the rate again."""
        if self._window is None:
            self._window = (t, t, cand)
        elif t - self._window[0] >= WINDOW_S:
            self._minima.append(self._window[1:])
            self._window = (t, t, cand)
            self._fit_rate(t, cand)
        elif cand < self._window[2]:
            self._window = (self._window[0], t, cand)

    def _fit_rate(self, now: float, cand: float) -> None:
        """The rate from the windows' minima, when a line fits them; once one is taken, the
        estimate is the tightest bound they and the newest sample (``cand`` at ``now``) give,
        each carried to now along it (the estimate lagged while the rate was unknown)."""
        if len(self._minima) < MIN_RATE_WINDOWS:
            return
        t, d = (np.array(v) for v in zip(*self._minima, strict=True))
        fit = theilslopes(d, t, alpha=0.95)
        misfit = np.sort(np.abs(d - fit.intercept - fit.slope * t))[-2]
        if misfit > FIT_TOLERANCE_S:
            return  # a load moved some minima: the rate taken before stands
        self.rate = float(min(fit.slope, MAX_RATE)) if fit.low_slope > 0.0 else 0.0
        if self.rate > 0.0:
            bound = float(np.min(d + self.rate * (now - t)))
            self.value = min(bound, cand)
