"""The pipeline's stages: each reads plain files and writes plain files (README, "The
pipeline"), so each can be run, tested and replaced alone. ``cli.py`` is a thin layer over
these; the library below them (``experiments``, ``identification``, ``control``,
``simulation``, ``mission``, ``campaign``, ``report``) never imports them.

* :mod:`.identification`: ``acquire_stage`` (campaign -> dataset), ``import_stage`` (flight
  log -> dataset), ``identify_stage`` (dataset -> model file), ``validate_stage`` (model file
  + dataset -> validation metrics);
* :mod:`.design`: ``design_stage`` (model file -> controller file), ``design_controller``;
* :mod:`.flight`: ``fly_stage`` (model + controller files -> flight metrics, trajectories);
* :mod:`.mission`: ``mission_stage`` (model + controller files -> mission report);
* :mod:`.campaign`: ``campaign_stage`` (model file -> robustness campaign results);
* :mod:`.demo`: ``run_demo``, all of the above on one vehicle, then the HTML report.
"""

from .campaign import campaign_stage, read_results
from .demo import run_demo
from .design import design_controller, design_stage
from .flight import fly_stage
from .identification import acquire_stage, identify_stage, import_stage, validate_stage
from .mission import mission_stage

__all__ = [
    "acquire_stage",
    "campaign_stage",
    "design_controller",
    "design_stage",
    "fly_stage",
    "identify_stage",
    "import_stage",
    "mission_stage",
    "read_results",
    "run_demo",
    "validate_stage",
]
