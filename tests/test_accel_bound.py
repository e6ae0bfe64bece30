"""One number per axis for the acceleration bound, whichever part of the model holds it: the
shaper's limit or the vehicle's own authority (what is held against WPNAV_ACCEL)."""

from __future__ import annotations

from cotsuav.identification.model_file import bound_fields
from cotsuav.report.tables import accel_cell


def test_the_bound_is_the_least_of_the_shaper_and_the_authority_and_names_its_part():
    assert bound_fields({"accel_limit_mps2": 2.5}) == {
        "accel_bound_mps2": 2.5,
        "accel_bound_from": "shaper",
    }
    both = {"accel_limit_mps2": 2.5, "authority_up_mps2": 3.1, "authority_down_mps2": 1.9}
    assert bound_fields(both) == {"accel_bound_mps2": 1.9, "accel_bound_from": "authority"}
    only_up = {"accel_limit_mps2": None, "authority_up_mps2": 1.52, "authority_down_mps2": None}
    assert bound_fields(only_up) == {"accel_bound_mps2": 1.52, "accel_bound_from": "authority"}
    assert bound_fields({"gain": 1.0}) == {"accel_bound_mps2": None, "accel_bound_from": None}


def test_the_table_names_a_bound_the_authority_holds():
    e = {"accel_limit_mps2": None, "authority_up_mps2": 1.52, "authority_down_mps2": 1.519}
    e.update(bound_fields(e))
    assert accel_cell(e) == "-; 1.52 (authority)"
    shaper = {"accel_limit_mps2": 2.0, "ci95": {"accel_limit_mps2": [1.9, 2.1]}}
    shaper.update(bound_fields(shaper))
    assert accel_cell(shaper) == "2.00 [1.90, 2.10]"
