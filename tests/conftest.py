"""Shared fixtures: small datasets made once per session."""

from __future__ import annotations

import os

import control as ct
import numpy as np
import pandas as pd
import pytest

from cotsuav.dataset import runs_to_frame
from cotsuav.experiments import Campaign, fly_batch
from cotsuav.experiments.runner import acquire
from cotsuav.vehicles import ModelVehicle

from .sitl_common import BINARIES


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the groups
def pytest_collection_modifyitems(config, items):
    """``autopilot(name)``: skip where the binary is absent, else group the test by autopilot;
    the autopilot tests first."""
    for item in items:
        mark = item.get_closest_marker("autopilot")
        if mark is None:
            continue
        name = mark.args[0]
        binary = BINARIES[name]
        if not os.access(binary, os.X_OK):
            item.add_marker(pytest.mark.skip(reason=f"{name} binary not found at {binary}"))
        item.add_marker(pytest.mark.xdist_group(name))
    # The autopilot groups are the longest units of work: handed out first (pytest-xdist deals
    # groups in the order of their first test), they do not end the run alone on one worker.
    rank = {name: i for i, name in enumerate(BINARIES)}
    items.sort(key=lambda item: rank.get(_autopilot(item), len(rank)))


def _autopilot(item) -> str | None:
    mark = item.get_closest_marker("autopilot")
    return None if mark is None else mark.args[0]


def tf_dataset(
    models: dict, campaign: Campaign | None = None, noise: float = 0.02, seed: int = 1, **vehicle_kw
) -> pd.DataFrame:
    """Fly a campaign on per-axis transfer functions (an exact model vehicle)."""
    exps = (campaign or Campaign.quick()).experiments()
    veh = ModelVehicle(models, n=len(exps), vel_noise_mps=noise, seed=seed, **vehicle_kw)
    return runs_to_frame(fly_batch(veh, exps))


def first_order(k: float, tau: float) -> ct.TransferFunction:
    return ct.tf([k], [tau, 1.0])


@pytest.fixture(scope="session")
def quick_builtin() -> pd.DataFrame:
    """The quick campaign on the default built-in vehicle."""
    return acquire(Campaign.quick(), vehicle="builtin", seed=3)


@pytest.fixture(scope="session")
def quick_builtin_file(tmp_path_factory, quick_builtin) -> str:
    from cotsuav.dataset import write_dataset

    path = tmp_path_factory.mktemp("data") / "quick.parquet"
    write_dataset(quick_builtin, path)
    return str(path)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
