"""Helpers of the tests on campaigns recorded on the shipped autopilots (tests/data)."""

from __future__ import annotations

from pathlib import Path

from cotsuav.dataset import read_dataset
from cotsuav.identification import ModelIdentifier
from cotsuav.validation import validate

DATA = Path(__file__).parent / "data"


def model_of(df) -> dict:
    """The model identified from dataset ``df`` (no bootstrap: the tests read the fit)."""
    return ModelIdentifier(n_bootstrap=0).fit(df).model_


def identified(name: str, axis: str) -> tuple[dict, dict]:
    """The axis entry identified from ``tests/data/<name>.parquet``, and its validation on
    the same file's steps."""
    df = read_dataset(DATA / f"{name}.parquet")
    model = model_of(df)
    return model["axes"][axis], validate(model, df)[0]["axes"][axis]
