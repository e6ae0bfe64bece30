"""Where the tests find the autopilot binaries: the ``shared/sitl`` folder beside the repo."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2] / "shared" / "sitl"
ARDUCOPTER = SHARED / "arducopter"
PX4 = SHARED / "px4" / "bin" / "px4"

BINARIES = {"arducopter": ARDUCOPTER, "px4": PX4}

# A test that runs an autopilot: skipped where its binary is absent, and kept on one pytest-xdist
# worker with every other test of that autopilot (see conftest.py), so that two instances of one
# autopilot never compete for the 2 cores (and for its ports) at once.
needs_arducopter = pytest.mark.autopilot("arducopter")
needs_px4 = pytest.mark.autopilot("px4")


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


def sigint_at_default() -> None:
    """``preexec_fn`` of a CLI child a test interrupts: SIGINT at its default. A test runner
    started in the background by a shell runs with SIGINT ignored, which the child would
    inherit, and its Python would then install no Ctrl-C handler: the SIGINT would do
    nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
