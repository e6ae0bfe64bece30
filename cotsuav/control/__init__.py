"""Position controllers on the identified model: sliding mode (the paper) and PD (baseline).

The design rules work on a model alone; the PD's tuning by experiments flies a vehicle, so it
lives with the flying (:mod:`cotsuav.simulation.tuning`), and the whole controller file is put
together by the design stage (:func:`cotsuav.stages.design_controller`).
"""

from .controller_file import build_controller, read_controller, smc_gains, write_controller
from .design import PROFILES, DesignSpec, design_smc, model_summary
from .pd import PDController
from .smc import SlidingModeController, SMCGains

__all__ = [
    "PROFILES",
    "DesignSpec",
    "PDController",
    "SMCGains",
    "SlidingModeController",
    "build_controller",
    "design_smc",
    "model_summary",
    "read_controller",
    "smc_gains",
    "write_controller",
]
