"""How far is PX4 SIH's position estimate from its truth? Reads ULogs of SIH flights (the
``logs/`` folder ``acquire`` keeps beside its dataset) and prints, over the airborne samples
(true height above 0.3 m), the height of the estimate (``vehicle_local_position``) minus the
truth (``vehicle_local_position_groundtruth``, SIH's own state), its range and its value every
tenth of the flight, and each time the vehicle touched the ground between its take-off and its
last landing (true height under 5 cm), with the estimate's height then, and the last landing's
(the estimate's height when the truth came down: a landing on a drifted estimate is a crash).

    python benchmarks/px4_estimate_truth.py LOG.ulg [LOG.ulg ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from pyulog import ULog

AIRBORNE_M = 0.3
GROUND_M = 0.05


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("logs", nargs="+")
    args = ap.parse_args()
    for path in args.logs:
        u = ULog(path, ["vehicle_local_position", "vehicle_local_position_groundtruth"])
        est = u.get_dataset("vehicle_local_position").data
        true = u.get_dataset("vehicle_local_position_groundtruth").data
        t = est["timestamp"] / 1e6
        z_true = np.interp(t, true["timestamp"] / 1e6, -true["z"])
        air = z_true > AIRBORNE_M
        if not air.any():
            print(f"{path}: never airborne")
            continue
        off = -est["z"][air] - z_true[air]
        tenths = np.linspace(0, off.size - 1, 11).astype(int)
        print(
            f"{path}: {t[air][-1] - t[air][0]:.0f} s airborne; estimate minus truth, height: "
            f"{off.min():+.2f} to {off.max():+.2f} m"
        )
        print("  by tenths: " + " ".join(f"{off[i]:+.2f}" for i in tenths))
        first, last = np.flatnonzero(air)[[0, -1]]
        down = np.zeros_like(air)
        down[first:last] = z_true[first:last] < GROUND_M
        starts = np.flatnonzero(np.diff(down.astype(int)) == 1) + 1
        for i in starts:
            print(f"  on the ground at {t[i]:.1f} s, the estimate at {-est['z'][i]:.2f} m")
        # The last landing: the estimate's height when the truth came down, and the time on
        # the ground before the log ends (a landing on a drifted estimate is a crash).
        print(
            f"  last airborne at {t[last]:.1f} s, the estimate then at {-est['z'][last]:.2f} m; "
            f"{t[-1] - t[last]:.0f} s on the ground to the log's end, the estimate's highest "
            f"there {(-est['z'][last:]).max():.2f} m"
        )


if __name__ == "__main__":
    main()
