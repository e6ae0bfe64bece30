"""The identification campaign: which sine and step experiments to fly on which axis.

The paper's campaign (Section 4): sine runs over 0.4-15 rad/s at amplitudes 0.5-5 m/s on
x/y and up to 3 m/s on z, then steps of 1-5 m/s (z: 1-3 m/s), sampled at 50 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SAMPLE_RATE_HZ = 50.0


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
    """

    run: str
    kind: str
    axis: str
    amplitude: float
    omega: float
    duration_s: float
    step_at_s: float = 0.0

    @property
    def axis_index(self) -> int:
        return "xyz".index(self.axis)

    def command(self, t: np.ndarray) -> np.ndarray:
        """Commanded velocity (m/s) on this run's axis at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        if self.kind == "sine":
            return self.amplitude * np.sin(self.omega * t)
        return np.where(t >= self.step_at_s, self.amplitude, 0.0)


@dataclass(frozen=True)
class Campaign:
    """Parameters of an identification campaign (SI units)."""

    axes: tuple[str, ...] = ("x", "y", "z")
    omegas: tuple[float, ...] = tuple(np.geomspace(0.4, 15.0, 14).round(4))
    sine_amplitudes_xy: tuple[float, ...] = (0.5, 1.5, 3.0, 5.0)
    sine_amplitudes_z: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0)
    step_heights_xy: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)
    step_heights_z: tuple[float, ...] = (1.0, 2.0, 3.0)
    #: Settling time before the periods that are analysed (s).
    settle_s: float = 5.0
    #: Settled periods recorded per sine run.
    periods: int = 4
    #: Shortest sine run (s), so fast sines still give many periods.
    min_sine_s: float = 12.0
    step_at_s: float = 1.0
    step_hold_s: float = 10.0
    sample_rate_hz: float = SAMPLE_RATE_HZ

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
                        Experiment(f"{axis}-sine-w{i:02d}-a{a:g}", "sine", axis, a, w, length)
                    )
        for axis in self.axes:
            heights = self.step_heights_z if axis == "z" else self.step_heights_xy
            for h in heights:
                out.append(
                    Experiment(
                        f"{axis}-step-{h:g}",
                        "step",
                        axis,
                        h,
                        float("nan"),
                        self.step_at_s + self.step_hold_s,
                        step_at_s=self.step_at_s,
                    )
                )
        return out
