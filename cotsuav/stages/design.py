"""The design stage: a controller file from a model file (README, "Controller file" under
"Control").

The SMC profiles come from the design rule on the model alone (:mod:`cotsuav.control.design`);
the PD baseline is tuned by experiments on a vehicle (:mod:`cotsuav.simulation.tuning`).
"""

from __future__ import annotations

import os
from contextlib import nullcontext

from ..control import DesignSpec, design_smc, model_summary, write_controller
from ..control.controller_file import check_controller
from ..errors import ConfigError
from ..identification import read_model
from ..identification.model_file import require_all_axes
from ..simulation.tuning import tune_pd
from ..vehicles import check_vehicle_name, is_sitl_name, keeps_session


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
        check_vehicle_name(tune_pd_on)
        u_max = (spec or DesignSpec()).u_max
        ctrl["pd"] = tune_pd(tune_pd_on, seed=seed, u_max=u_max, progress=progress)
    return ctrl


def design_stage(
    model_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    tune_pd_on: str | None = "builtin",
    progress=None,
) -> dict:
    """Design the SMC profiles (and tune the PD) for a model file; write the controller file.

    ``progress`` is a label -> progress-bar context factory for the PD tuning flights.
    """
    model = read_model(model_path)
    require_all_axes(model, model_path)
    if tune_pd_on is not None:
        check_vehicle_name(tune_pd_on)
        if keeps_session(tune_pd_on) and not is_sitl_name(tune_pd_on):
            raise ConfigError(
                f"--tune-pd-on {tune_pd_on}: the PD tuning flies dozens of test "
                "flights; tune on a simulator (builtin, rotorpy, sitl, px4-sih)"
            )
    bar = progress or (lambda label: nullcontext(None))
    with bar(f"tune PD on {tune_pd_on}") if tune_pd_on else nullcontext(None) as update:
        ctrl = design_controller(model, tune_pd_on=tune_pd_on, progress=update)
    ctrl["source_model"] = str(model_path)
    check_controller(ctrl, str(out))
    write_controller(ctrl, out)
    return ctrl
