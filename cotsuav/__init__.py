"""cotsuav: model-based control of commercial off-the-shelf (COTS) multirotors.

Frames and units, once for the whole package: SI units; the ENU world frame
(x East, y North, z Up) everywhere inside; NED only at the MAVLink edge.
"""

from .dataset import read_dataset, write_dataset
from .errors import ConfigError, CotsuavError, DataError, ModelError
from .identification import ModelIdentifier, load_model, read_model

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "CotsuavError",
    "DataError",
    "ModelError",
    "ModelIdentifier",
    "__version__",
    "load_model",
    "read_model",
    "read_dataset",
    "write_dataset",
]
