"""Robustness campaigns: many seeded cases (wind, gusts, payload, model error, dead time,
acceleration limits) flown on a vehicle backend, as tasks on dask.distributed.

* :mod:`~cotsuav.campaign.cases`: the case distributions;
* :mod:`~cotsuav.campaign.fly`: a chunk of cases on one backend (builtin, rotorpy, sitl);
* :mod:`~cotsuav.campaign.distributed`: chunks as Dask tasks, results streamed, resume;
* :mod:`~cotsuav.campaign.summary`: success, settle / bound, worst cases, the envelope;
* :mod:`~cotsuav.campaign.stage`: the stage the CLI runs (files in, files out).
"""

from .cases import sample_cases
from .fly import fly_cases
from .stage import campaign_stage, read_results
from .summary import summarize

__all__ = ["campaign_stage", "fly_cases", "read_results", "sample_cases", "summarize"]
