"""One acceleration limit per axis, whichever part of the model holds it: the shaper's limit
or, where no shaper is found, the vehicle's own authority (what is held against
WPNAV_ACCEL). The number is reported in ``accel_limit_mps2`` either way; where it is the
authority's, the simulation applies it through the authority alone."""

from __future__ import annotations

import numpy as np
import pytest

from cotsuav.errors import ModelError
from cotsuav.identification.hammerstein import axis_limits, simulate_axis
from cotsuav.identification.model_file import bound_fields
from cotsuav.report.tables import accel_cell


def test_the_limit_is_the_shapers_else_the_authoritys_least_side_and_names_its_part():
    assert bound_fields({"accel_limit_mps2": 2.5}) == {
        "accel_limit_from": "shaper",
        "accel_bound_mps2": 2.5,
        "accel_bound_from": "shaper",
    }
    # a shaper above the authority stays the limit; the bound is the authority's
    both = {"accel_limit_mps2": 2.5, "authority_up_mps2": 3.1, "authority_down_mps2": 1.9}
    assert bound_fields(both) == {
        "accel_limit_from": "shaper",
        "accel_bound_mps2": 1.9,
        "accel_bound_from": "authority",
    }
    only = {"accel_limit_mps2": None, "authority_up_mps2": 1.6, "authority_down_mps2": 1.52}
    only["ci95"] = {"authority_down_mps2": [1.47, 1.58]}
    assert bound_fields(only) == {
        "accel_limit_from": "authority",
        "accel_bound_mps2": 1.52,
        "accel_bound_from": "authority",
        "accel_limit_mps2": 1.52,
        "accel_limit_ci95": [1.47, 1.58],
    }
    assert bound_fields({"gain": 1.0})["accel_limit_from"] is None
    # filled in once, the fields hold (identify's entries may pass through again)
    filled = {**only, **bound_fields(only)}
    assert bound_fields(filled)["accel_limit_mps2"] == 1.52


def test_an_authoritys_limit_is_not_simulated_as_a_shaper_too():
    entry = {"gain": 1.0, "num": [1.0], "den": [0.3, 1.0], "authority_up_mps2": 1.5}
    entry["authority_down_mps2"] = 1.5
    filled = {**entry, **bound_fields(entry)}
    assert filled["accel_limit_mps2"] == 1.5 and axis_limits(filled) == (None, None)
    t = np.arange(0.0, 6.0, 0.02)
    u = np.where(t >= 1.0, 3.0, 0.0)
    alone, with_limit = simulate_axis(entry, t, u), simulate_axis(filled, t, u)
    np.testing.assert_array_equal(alone, with_limit)
    # the same number as a shaper in front of the authority is another model: slower
    shaped = simulate_axis({**filled, "accel_limit_from": "shaper"}, t, u)
    assert np.max(np.abs(shaped - alone)) > 0.2
    with pytest.raises(ModelError, match="accel_limit_from"):
        axis_limits({**filled, "accel_limit_from": "bogus"})


def test_the_table_names_a_limit_the_authority_holds():
    e = {"accel_limit_mps2": None, "authority_up_mps2": 1.52, "authority_down_mps2": 1.519}
    e.update(bound_fields(e))
    assert accel_cell(e) == "1.52 (authority)"
    shaper = {"accel_limit_mps2": 2.0, "ci95": {"accel_limit_mps2": [1.9, 2.1]}}
    shaper.update(bound_fields(shaper))
    assert accel_cell(shaper) == "2.00 [1.90, 2.10]"
    above = {"accel_limit_mps2": 2.5, "accel_limit_ci95": [2.4, 2.6], "authority_up_mps2": 1.9}
    above.update(bound_fields(above))
    assert accel_cell(above) == "2.50 [2.40, 2.60]; 1.90 (authority)"
