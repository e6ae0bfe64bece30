"""The paper's COTS rotorcraft modelling framework (Section 4), one module per step."""

from .frequency_response import frequency_response, sine_response
from .identify import ModelIdentifier
from .lti import LTIThresholds, lti_check, lti_gate
from .model_file import (
    AxisModel,
    load_axes,
    load_model,
    paper_model,
    read_model,
    transfer_functions,
    write_model,
)
from .paper import fit_axis_paper
from .structure import decide_structure

__all__ = [
    "AxisModel",
    "load_axes",
    "LTIThresholds",
    "ModelIdentifier",
    "decide_structure",
    "fit_axis_paper",
    "frequency_response",
    "load_model",
    "lti_check",
    "lti_gate",
    "paper_model",
    "read_model",
    "sine_response",
    "transfer_functions",
    "write_model",
]
