"""Sine-sweep and step experiments: what to fly (`campaign`) and flying it (`runner`)."""

from .campaign import Campaign, Experiment
from .runner import acquire, fly_batch, fly_timed

__all__ = ["Campaign", "Experiment", "acquire", "fly_batch", "fly_timed"]
