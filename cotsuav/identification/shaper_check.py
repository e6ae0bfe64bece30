"""A shaper the steps do better without is set aside.

The limits' fit (:mod:`.limits`) scores its candidates by the steps' squared error, which can
pin an acceleration limit no step reaches where the onsets are merely rounded: PX4 SIH at a
stiff z tune (seed 2726, 1.15 kg) took a "shaper" of 10.1 m/s^2 and 74 m/s^3 above every
step's peak (5.4-6.9 m/s^2) at 0.0126 against 0.0124 without it, and its steps validated at
5.3 / 9.6 % MAPD with it, 3.6 / 5.2 % without. So the final entry's steps are scored the way
``validate`` scores them, with its shaper and without (the rest of the entry as it is), and
the shaper is set aside where its mean MAPD without is below :data:`SHAPER_MAPD_GAIN` of it
with. On every ArduCopter recording on hand a shaper that is there costs the steps 4-50 x
their MAPD when left out.

A limit no step reaches, set by the onsets (``limits_evidence.set_by_onsets``), must earn its
place instead: it is kept only where the steps' mean MAPD with it is below
:data:`SHAPER_MAPD_GAIN` of it without. PX4 SIH's x (`px4_sih_x_echo`) took 40.7 m/s^2 so,
for 2.92 % against 2.93; ArduCopter SITL at ``PSC_JERK_Z=2.92``
(``arducopter_sitl_z_slow_shaper``) took 4.88 m/s^2 (4.96) for 0.71 % against 9.62.
"""

from __future__ import annotations

import numpy as np

from ..dataset import Run
from .step_score import steps_mapd

#: The shaper is set aside where the steps' mean MAPD without it is below this fraction of
#: their mean MAPD with it.
SHAPER_MAPD_GAIN = 0.8
#: The entry's fields of a shaper.
SHAPER_KEYS = ("accel_limit_mps2", "jerk_limit_mps3")


def steps_mean_mapd(entry: dict, runs: list[Run]) -> float:
    """Mean MAPD (%) of the step runs under the entry, each from its measured start level (as
    ``validate`` scores them)."""
    return float(np.mean([score for score, _ in steps_mapd(entry, runs)]))


def shaper_set_aside(entry: dict, runs: list[Run]) -> dict | None:
    """The entry's limit fields with its shaper set aside, where the steps do better without it
    (module docstring); None where it has no shaper, no step runs, or keeps it."""
    if entry.get("accel_limit_mps2") is None or not runs:
        return None
    without = {k: v for k, v in entry.items() if k not in SHAPER_KEYS}
    with_mapd, without_mapd = steps_mean_mapd(entry, runs), steps_mean_mapd(without, runs)
    evidence = dict(entry.get("limits_evidence") or {})
    onsets = bool(evidence.get("set_by_onsets"))
    if onsets and with_mapd < SHAPER_MAPD_GAIN * without_mapd:
        return None
    if not onsets and not without_mapd < SHAPER_MAPD_GAIN * with_mapd:
        return None
    found = float(entry["accel_limit_mps2"])
    evidence["shaper_found_mps2"] = found
    evidence["note"] = (
        f"a shaper of {found:.3g} m/s^2 was found"
        + (" (not reached: from the onsets)" if onsets else "")
        + f", but the steps' mean MAPD is {with_mapd:.2f} % with it and {without_mapd:.2f} % "
        "without"
    )
    cleared = dict.fromkeys(k for k in entry if k.startswith(("accel_limit", "jerk_limit")))
    seen = evidence.get("max_accel_seen_mps2")
    return {**cleared, "accel_limit_lower_bound_mps2": seen, "limits_evidence": evidence}
