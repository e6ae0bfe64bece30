"""Where the tests find the autopilot binaries: the ``shared/sitl`` folder beside the repo."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared" / "sitl"
ARDUCOPTER = SHARED / "arducopter"
PX4 = SHARED / "px4" / "bin" / "px4"

needs_arducopter = pytest.mark.skipif(
    not os.access(ARDUCOPTER, os.X_OK), reason=f"ArduCopter SITL binary not found at {ARDUCOPTER}"
)
needs_px4 = pytest.mark.skipif(not os.access(PX4, os.X_OK), reason=f"PX4 binary not found at {PX4}")


def sitl_name(instance: int, **options: object) -> str:
    """A ``sitl?...`` vehicle name on the shared binary."""
    query = "&".join(
        f"{k}={v}" for k, v in {"binary": ARDUCOPTER, "instance": instance, **options}.items()
    )
    return f"sitl?{query}"


def px4_name(instance: int, **options: object) -> str:
    """A ``px4-sih?...`` vehicle name on the shared binary."""
    query = "&".join(
        f"{k}={v}" for k, v in {"binary": PX4, "instance": instance, **options}.items()
    )
    return f"px4-sih?{query}"
