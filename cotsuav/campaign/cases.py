"""The cases of a robustness campaign: one row per case, drawn once from a seed.

Each case draws, independently and uniformly (seeded, :func:`sample_cases`):

* mean wind 0-8 m/s (:data:`WIND_MPS`) from any direction (deg, the direction it blows from),
  with Dryden gusts of intensity 0-2 (the gusts' ``W20`` over the mean wind;
  :mod:`cotsuav.wind`);
* a payload of 0-2 kg the stabilizer is not told about, attached at 0-10 s (an autopilot
  simulator carries it from take-off: ``payload_at_s`` is 0 for ``sitl``);
* a model error of +-30 % on ``K`` and on ``tau`` per axis: the SMC computes with the wrong
  model (the PD has none);
* a dead time of 0-0.3 s on the command (:data:`DELAY_S`), on top of the vehicle's own;
* an acceleration limit of 1-5 m/s^2 horizontally (:data:`ACCEL_MPS2`), with ArduCopter's
  default proportions for the rest: vertical ``0.4 a`` (WPNAV_ACCEL_Z 1 m/s^2 to
  WPNAV_ACCEL 2.5), jerk ``2 a`` horizontally and vertically (PSC_JERK_XY 5 m/s^3);
* a target 2-15 m away horizontally in any direction, at 1.5-6 m height (inside an
  autopilot's default +-20 m fence).

The table is the same for every vehicle; how each vehicle realises a column is in
:mod:`cotsuav.campaign.fly`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..control.design import AXES

WIND_MPS = (0.0, 8.0)
GUSTS = (0.0, 2.0)
PAYLOAD_KG = (0.0, 2.0)
PAYLOAD_AT_S = (0.0, 10.0)
MODEL_ERROR = (0.7, 1.3)
DELAY_S = (0.0, 0.3)
ACCEL_MPS2 = (1.0, 5.0)
#: Vertical acceleration limit and jerk limits as multiples of the horizontal limit.
VERTICAL_ACCEL_RATIO = 0.4
JERK_RATIO = 2.0
DISTANCE_M = (2.0, 15.0)
HEIGHT_M = (1.5, 6.0)


def sample_cases(n: int, seed: int = 0) -> pd.DataFrame:
    """The case table (module docstring): ``n`` rows, column ``case`` = 0..n-1.

    The same ``(n, seed)`` always gives the same table, and the first ``m`` cases of a larger
    table are not the same as a smaller table's: resume a campaign with its own ``n``.
    """
    rng = np.random.default_rng(seed)

    def u(bounds: tuple[float, float]) -> np.ndarray:
        return rng.uniform(*bounds, n)

    heading = rng.uniform(0, 2 * np.pi, n)
    dist = u(DISTANCE_M)
    accel = u(ACCEL_MPS2)
    cases = pd.DataFrame(
        {
            "case": np.arange(n),
            "wind_speed_mps": u(WIND_MPS),
            "wind_dir_deg": rng.uniform(0.0, 360.0, n),
            "gust_intensity": u(GUSTS),
            "payload_kg": u(PAYLOAD_KG),
            "payload_at_s": u(PAYLOAD_AT_S),
            "delay_s": u(DELAY_S),
            "accel_limit_mps2": accel,
            "accel_limit_z_mps2": VERTICAL_ACCEL_RATIO * accel,
            "jerk_limit_mps3": JERK_RATIO * accel,
            "target_x": dist * np.cos(heading),
            "target_y": dist * np.sin(heading),
            "target_z": u(HEIGHT_M),
        }
    )
    for axis in AXES:
        cases[f"k_error_{axis}"] = u(MODEL_ERROR)
        cases[f"tau_error_{axis}"] = u(MODEL_ERROR)
    return cases


def accel_limits(cases: pd.DataFrame) -> np.ndarray:
    """Per-case acceleration limits (m/s^2), shape ``(n, 3)``: x and y, then z."""
    a = cases["accel_limit_mps2"].to_numpy()
    return np.column_stack([a, a, cases["accel_limit_z_mps2"].to_numpy()])


def jerk_limits(cases: pd.DataFrame) -> np.ndarray:
    """Per-case jerk limits (m/s^3), shape ``(n, 3)``."""
    return np.repeat(cases["jerk_limit_mps3"].to_numpy()[:, None], 3, axis=1)


def model_scale(cases: pd.DataFrame) -> np.ndarray:
    """Factors on the SMC's model, shape ``(n, 2, 3)``: on ``K`` then on ``tau``, per axis."""
    return np.stack(
        [
            cases[[f"k_error_{a}" for a in AXES]].to_numpy(),
            cases[[f"tau_error_{a}" for a in AXES]].to_numpy(),
        ],
        axis=1,
    )
