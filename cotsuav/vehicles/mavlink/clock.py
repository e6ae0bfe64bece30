"""The offset (s) between the local monotonic clock and the autopilot's clock since boot.

Estimated from the telemetry as the lower envelope of ``receive time - time_boot`` over the
last :data:`WINDOW_S`: a sample is never received before it is stamped, and the earliest
arrival is the one the link delayed least. The envelope is a line, not a level: a simulator
that runs slower than real time makes the offset grow steadily (PX4 SIH ran at 0.969 of real
time on an idle two-core machine, 31 ms/s), so the offset's rate is fitted over the window
and every sample's delay is read after taking that trend out. The estimate restarts from the
sample when the offset rises more than :data:`RESET_S` above it (the autopilot's clock fell
behind ours at once: a paused simulator).
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: Span (s of local time) of the samples the envelope is taken over.
WINDOW_S = 10.0
#: The envelope's line is fitted again this often (s of local time); in between it is
#: followed, and lowered by any sample below it. Fitting at every sample cost 0.25-1 ms each:
#: at 250 samples/s (ArduCopter SITL at ``--speedup 5``) that is a fifth of a core in the
#: I/O thread.
REFIT_S = 0.5
#: Shortest span (s) over which the offset's rate is fitted; over less it is taken as zero.
MIN_RATE_SPAN_S = 2.0
#: The rates (s per s) fitted: an autopilot clock slower than real time (0-1 times it). A
#: faster one (ArduCopter SITL at ``--speedup 5``, a rate of -4) makes every sample lower than
#: the last, which the envelope follows by itself; a line fitted through its bursts ran ahead
#: of it, and its logged pulse came out 0.14-0.2 s short of the one sent
#: (tests/test_sitl_logs.py, in two clean-clone runs of three).
RATE_RANGE = (0.0, 1.0)
#: How far (s) the offset may rise above its estimate before the estimate restarts.
RESET_S = 0.25


class ClockOffset:
    """Lower-envelope estimate of ``local time - autopilot time`` (module docstring)."""

    def __init__(self) -> None:
        #: The estimate (s) at the newest sample, None before the first or after a restart.
        self.value: float | None = None
        #: The offset's rate (s per s of local time): how much slower the autopilot runs.
        self.rate = 0.0
        self._at = 0.0  # local time (s) of ``value``
        self._fitted_at = -np.inf
        self._samples: deque[tuple[float, float]] = deque()

    def at(self, local_s: float) -> float | None:
        """The estimate at local time ``local_s`` (s): carried from the newest sample along
        the rate (a simulator at 5 times real time moves 80 ms of its clock between two
        samples 20 ms apart of ours). Each new sample is judged against this line."""
        if self.value is None:
            return None
        return self.value + self.rate * (local_s - self._at)

    def reset(self) -> None:
        """Forget the estimate (the autopilot rebooted: its clock restarted)."""
        self.value = None
        self.rate = 0.0
        self._fitted_at = -np.inf
        self._samples.clear()

    def update(self, received_s: float, time_boot_s: float) -> bool:
        """Take one sample received at ``received_s`` (local, s) stamped ``time_boot_s``
        (autopilot, s); whether the estimate restarted from it (the autopilot's clock fell
        behind: a schedule kept on that clock must restart too)."""
        cand = received_s - time_boot_s
        line = self.at(received_s)
        restarted = line is not None and cand - line > RESET_S
        if restarted:
            self.reset()
            line = None
        self._samples.append((received_s, cand))
        while received_s - self._samples[0][0] > WINDOW_S:
            self._samples.popleft()
        self.value = cand if line is None else min(line, cand)  # a sample below lowers it
        self._at = received_s
        if received_s - self._fitted_at >= REFIT_S:
            self._refit(received_s)
        return restarted

    def _refit(self, now: float) -> None:
        """The line: the offset's rate by least squares over the window, through the sample
        that lies lowest under it."""
        t, d = np.array(self._samples).T
        t = t - now
        self.rate = 0.0
        if -t[0] >= MIN_RATE_SPAN_S:
            tc = t - t.mean()
            slope = float(np.dot(tc, d - d.mean()) / np.dot(tc, tc))
            self.rate = float(np.clip(slope, *RATE_RANGE))
        # every sample's delay carried forward to now along the trend; the least is the link's
        self.value = float(np.min(d - self.rate * t))
        self._at = now
        self._fitted_at = now
