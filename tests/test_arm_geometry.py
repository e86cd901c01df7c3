"""ArmGeometry is checked when it is made: every field a function downstream relies on (positive
links where the inverse divides by them, five limits each side with lower < upper, nonzero gear
ratios, +-1 directions, finite numbers), refused with an ArmError naming the field and what is
valid, on one line; never broadcast by numpy."""

from dataclasses import replace
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, ArmGeometry, inverse
from forcetrace.errors import ArmError, ForcetraceError

_BAD = {
    "negative upper arm": (dict(l2=-0.01), "l2 = -0.01: valid: a number > 0 and <= 10 [m]"),
    "no forearm": (dict(l3=0.0), "l3 = 0.0: valid: a number > 0 and <= 10 [m]"),
    "shoulder on the floor": (dict(l1=-0.2), "l1 = -0.2: valid: a number > 0 and <= 10 [m]"),
    "probe pointing up": (dict(l5=-0.1), "l5 = -0.1: valid: a number >= 0 and <= 10 [m]"),
    "infinite offset": (dict(l4=math.inf), "l4 = inf: valid: a number from -10 to 10 [m]"),
    "a length as text": (dict(l2="0.22"), "l2 = '0.22': valid: a number > 0 and <= 10 [m]"),
    "a link 11 m long": (dict(l3=11.0), "l3 = 11.0: valid: a number > 0 and <= 10 [m]"),
    "a length as a bool": (dict(l2=True), "l2 = True: valid"),
    "one limit for all joints": (dict(lower_rad=(-1.0,), upper_rad=(1.0,)), "lower_rad = (-1.0,): valid: five"),
    "six limits": (dict(lower_rad=(-1.0,) * 6), "lower_rad = (-1.0, -1.0, -1.0, -1.0, -1.0, -1.0): valid: five"),
    "a limit as one number": (dict(upper_rad=3.0), "upper_rad = 3.0: valid: five finite numbers [rad]"),
    "limits as text": (dict(upper_rad="12345"), "upper_rad = '12345': valid: five"),
    "NaN limit": (dict(upper_rad=(1.0, 1.0, math.nan, 1.0, 1.0)), "upper_rad[2] (elbow) = nan: valid"),
    "limits as a column": (dict(lower_rad=np.full((5, 1), -1.0)), "lower_rad = array("),
    "upper below lower": (dict(upper_rad=(3.0, 2.0, -3.0, 2.0, 3.0)),
                          "upper_rad of the elbow = -3.0 is not above lower_rad = "),
    "equal limits": (dict(lower_rad=(0.0,) * 5, upper_rad=(0.0,) * 5), "upper_rad of the waist = 0.0 is not above"),
    "zero gear": (dict(units_per_rad=(100.0, 0.0, 100.0, 100.0, 100.0)),
                  "units_per_rad[1] (shoulder) = 0.0: valid: a finite number other than 0 [units/rad]"),
    "infinite zero": (dict(zero_units=(0, -math.inf, 0, 0, 0)), "zero_units[1] (shoulder) = -inf: valid"),
    "four zeros": (dict(zero_units=(0, 0, 0, 0)), "zero_units = (0, 0, 0, 0): valid: five"),
    "direction 2": (dict(direction=(1, -1, 2, -1, 1)), "direction[2] (elbow) = 2: valid: +1 or -1"),
    "direction 0": (dict(direction=(0, -1, 1, -1, 1)), "direction[0] (waist) = 0: valid: +1 or -1"),
}


@pytest.mark.parametrize("fields, message", list(_BAD.values()), ids=list(_BAD))
def test_a_geometry_the_kinematics_cannot_use_is_refused_naming_the_field(fields, message):
    with pytest.raises(ArmError) as raised:
        replace(DEFAULT_GEOMETRY, **fields)
    assert str(raised.value).startswith(message)
    assert "\n" not in str(raised.value) and len(str(raised.value)) < 200
    assert isinstance(raised.value, ForcetraceError)


def test_the_default_geometry_is_valid_and_sequences_become_tuples():
    g = replace(DEFAULT_GEOMETRY, lower_rad=list(DEFAULT_GEOMETRY.lower_rad), upper_rad=np.asarray(DEFAULT_GEOMETRY.upper_rad))
    assert g == DEFAULT_GEOMETRY and hash(g) == hash(DEFAULT_GEOMETRY)
    assert all(isinstance(v, tuple) for v in (g.lower_rad, g.upper_rad, g.zero_units, g.units_per_rad, g.direction))


_ANY_VALUE = (st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**6, 10**6) | st.booleans()
              | st.text(max_size=4) | st.none() | st.lists(st.floats(-4, 4), max_size=7))
_FIELDS = ("l1", "l2", "l3", "l4", "l5", "lower_rad", "upper_rad", "zero_units", "units_per_rad", "direction")


@given(st.sampled_from(_FIELDS), _ANY_VALUE)
def test_any_value_of_any_field_is_accepted_as_a_usable_geometry_or_refused_in_one_line(field, value):
    """Whatever a field holds: either an ArmError (one line, naming the field), or a geometry
    whose five limits each side are ordered and which the inverse solves or refuses cleanly."""
    try:
        g = replace(DEFAULT_GEOMETRY, **{field: value})
    except ArmError as error:
        assert field in str(error) and "\n" not in str(error)
        return
    assert len(g.lower_rad) == len(g.upper_rad) == len(g.units_per_rad) == len(g.direction) == 5
    assert all(low < high for low, high in zip(g.lower_rad, g.upper_rad))
    assert 0 < g.l2 <= 10 and 0 < g.l3 <= 10 and abs(g.l4) <= 10 and 0 <= g.l5 <= 10
    assert set(g.direction) <= {1, -1} and 0 not in g.units_per_rad
    try:
        inverse(np.array([0.3, 0.0, 0.02]), g)
    except ForcetraceError:
        pass
