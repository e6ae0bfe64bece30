"""Flying a controller on a vehicle: point-to-point flights (paper, Section 6), the
time-optimal bound they are judged against, and the PD baseline's tuning by experiments.

Modules: :mod:`.fly` (``fly_batch``, ``FlightPlan``, ``Environment``), :mod:`.bounds`
(``move_bound``, ``min_time_1d``), :mod:`.tuning` (``tune_pd``). Imported by module, not
from here: :mod:`.tuning` flies vehicles and is not needed to fly one.
"""
