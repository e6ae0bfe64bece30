"""The offset (s) between the local monotonic clock and the autopilot's clock since boot.

Estimated from the telemetry as the lower envelope of ``receive time - time_boot``: a sample
is never received before it is stamped, and the earliest arrival is the one the link delayed
least. The estimate creeps upward by :data:`CREEP_S` per sample so it follows a clock drift,
and restarts from the sample when the offset rises more than :data:`RESET_S` above it (the
autopilot's clock fell behind ours: a real-time simulator slowed down, or paused).
"""

from __future__ import annotations

#: Upward creep (s per sample) of the estimate, so it follows clock drift.
CREEP_S = 1e-4
#: How far (s) the offset may rise above its estimate before the estimate restarts.
RESET_S = 0.25


class ClockOffset:
    """Lower-envelope estimate of ``local time - autopilot time`` (module docstring)."""

    def __init__(self) -> None:
        #: The estimate (s), None before the first sample or after a restart.
        self.value: float | None = None

    def reset(self) -> None:
        """Forget the estimate (the autopilot rebooted: its clock restarted)."""
        self.value = None

    def update(self, received_s: float, time_boot_s: float) -> bool:
        """Take one sample received at ``received_s`` (local, s) stamped ``time_boot_s``
        (autopilot, s); whether the estimate restarted from it (the autopilot's clock fell
        behind: a schedule kept on that clock must restart too)."""
        cand = received_s - time_boot_s
        restarted = self.value is not None and cand - self.value > RESET_S
        if restarted or self.value is None or cand < self.value:
            self.value = cand
        else:
            self.value += CREEP_S
        return restarted
