"""Robustness campaigns: many seeded cases (wind, gusts, payload, model error, dead time,
acceleration limits) flown on a vehicle backend, as tasks on dask.distributed.

* :mod:`~cotsuav.campaign.cases`: the case distributions;
* :mod:`~cotsuav.campaign.fly`: a chunk of cases on one backend (builtin, rotorpy, sitl);
* :mod:`~cotsuav.campaign.distributed`: chunks as Dask tasks, results streamed, resume;
* :mod:`~cotsuav.campaign.summary`: success, settle / bound, worst cases, the envelope;

The stage the CLI runs (files in, files out) is :mod:`cotsuav.stages.campaign`.
"""

from .cases import sample_cases
from .fly import fly_cases
from .summary import summarize

__all__ = ["fly_cases", "sample_cases", "summarize"]
