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
    model: dict, tune_pd_on: str | None = "builtin", spec: DesignSpec | None = None, seed: int = 0
) -> dict:
    """A whole controller file from a model dict: SMC profiles by the design rule and, if
    ``tune_pd_on`` names a batched vehicle backend, the PD baseline tuned on it."""
    ctrl = {
        "schema": "cotsuav.controller/1",
        "model": model_summary(model),
        "smc": design_smc(model, spec),
        "source_model": model.get("source"),
    }
    if tune_pd_on is not None:
        from ..errors import ConfigError
        from ..vehicles import BATCHED, make_vehicle
        from .tuning import tune_pd

        if tune_pd_on not in BATCHED:
            raise ConfigError(
                f"PD tuning flies many candidates at once: vehicle "
                f"{tune_pd_on!r} cannot; tune on builtin"
            )
        u_max = (spec or DesignSpec()).u_max
        ctrl["pd"] = tune_pd(lambda n: make_vehicle(tune_pd_on, n=n, seed=seed), u_max=u_max)
        ctrl["pd"]["tuning"]["vehicle"] = tune_pd_on
    return ctrl
