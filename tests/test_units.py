"""Unit conversions at the edges: the paper's ounces, tenths of a millimetre and degrees."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from forcetrace import units

finite = st.floats(-1e6, 1e6, allow_nan=False)


def test_one_ounce_force_is_the_paper_constant():
    assert units.ozf_to_newtons(1.0) == 0.278013851
    assert np.isclose(units.newtons_to_ozf(0.278013851 * 15), 15.0, rtol=0, atol=1e-12)


def test_tenth_of_a_millimetre():
    assert np.isclose(units.metres_to_tenths_mm(0.0001), 1.0, rtol=0, atol=1e-12)
    assert np.isclose(units.tenths_mm_to_metres(3000), 0.3, rtol=0, atol=1e-15)


@given(finite)
def test_round_trips(value):
    assert np.isclose(units.newtons_to_ozf(units.ozf_to_newtons(value)), value, rtol=1e-12, atol=1e-12)
    assert np.isclose(units.tenths_mm_to_metres(units.metres_to_tenths_mm(value)), value, rtol=1e-12, atol=1e-12)
    assert np.isclose(units.radians_to_degrees(units.degrees_to_radians(value)), value, rtol=1e-12, atol=1e-9)
