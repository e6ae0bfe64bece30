"""Position controllers on the identified model: sliding mode (the paper) and PD (baseline)."""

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
    "design_controller",
    "design_smc",
    "model_summary",
    "read_controller",
    "smc_gains",
    "write_controller",
]


def design_controller(
    model: dict,
    tune_pd_on: str | None = "builtin",
    spec: DesignSpec | None = None,
    seed: int = 0,
    progress=None,
) -> dict:
    """A whole controller file from a model dict: SMC profiles by the design rule and, if
    ``tune_pd_on`` names a vehicle backend, the PD baseline tuned on it by experiments
    (``progress(done, total)`` counts them)."""
    ctrl = {
        "schema": "cotsuav.controller/1",
        "model": model_summary(model),
        "smc": design_smc(model, spec),
        "source_model": model.get("source"),
    }
    if tune_pd_on is not None:
        from ..vehicles import check_vehicle_name
        from .tuning import tune_pd

        check_vehicle_name(tune_pd_on)
        u_max = (spec or DesignSpec()).u_max
        ctrl["pd"] = tune_pd(tune_pd_on, seed=seed, u_max=u_max, progress=progress)
    return ctrl
