"""The named form of q: indices, the unit table, one Configuration and its edge units."""

import math

import numpy as np
import pytest

from larynx_sim.models.endoscope.configuration_space import (
    COMPONENTS,
    Q_KEYS,
    Q_NAMES,
    Q_TO_SI,
    Configuration,
    Q,
    format_q,
    q_from_edge_units,
    q_to_edge_units,
)
from larynx_sim.models.errors import ParameterError

EDGE = [12.5, -30.0, 4.0, 1.2, 90.0, -13.0]  # 1/m, deg, mm, mm, deg, mm


def test_indices_follow_the_table():
    indices = [Q.ENDOSCOPE_CURVATURE, Q.ENDOSCOPE_ROLL, Q.ENDOSCOPE_ADVANCE, Q.TENDON, Q.FIBER_ROLL, Q.FIBER_ADVANCE]
    assert indices == list(range(6)) and all(type(i) is int for i in indices)
    assert [Q_NAMES[i] for i in indices] == [c.name for c in COMPONENTS]
    assert Q_NAMES[Q.TENDON] == "tendon_displacement" and Q_KEYS[Q.TENDON] == "tendon_mm"
    assert Q_NAMES[Q.ENDOSCOPE] == Q_NAMES[:3] and Q_NAMES[Q.INSTRUMENT] == Q_NAMES[3:]
    assert [f.name for f in Configuration.__dataclass_fields__.values()] == list(Q_NAMES)


def test_factors_to_si_are_the_usual_literals_bit_for_bit():
    assert Q_TO_SI == (1.0, math.pi / 180.0, 1e-3, 1e-3, math.pi / 180.0, 1e-3)
    assert [c.edge_unit for c in COMPONENTS] == ["1/m", "deg", "mm", "mm", "deg", "mm"]
    assert [c.si_unit for c in COMPONENTS] == ["1/m", "rad", "m", "m", "rad", "m"]


def test_batches_convert_both_ways():
    edge = np.array([EDGE, [0.0] * 6])
    q = q_from_edge_units(edge)
    assert q.shape == (2, 6) and q[0, Q.TENDON] == 1.2e-3 and q[0, Q.FIBER_ROLL] == math.radians(90.0)
    np.testing.assert_allclose(q_to_edge_units(q), edge, rtol=1e-15)


def test_one_configuration_by_name_and_in_edge_units():
    c = Configuration.from_edge_units(EDGE)
    assert c.tendon_displacement == 1.2 * 1e-3 and c.fiber_advance == -13.0 * 1e-3  # as a trajectory file reads
    assert c.endoscope_roll == pytest.approx(math.radians(-30.0))
    np.testing.assert_allclose(c.to_edge_units(), EDGE, rtol=1e-15)
    np.testing.assert_array_equal(Configuration.from_array(c.as_array()).as_array(), c.as_array())
    named = Configuration.from_edge_units({"tendon_displacement": 1.2, "fiber_advance": -13.0})
    assert named == Configuration(tendon_displacement=1.2 * 1e-3, fiber_advance=-13.0 * 1e-3)
    assert str(named) == format_q(named.as_array())


def test_format_q_in_edge_units():
    assert format_q(q_from_edge_units(EDGE)) == (
        "endoscope_curvature=12.5 1/m, endoscope_roll=-30 deg, endoscope_advance=4 mm, "
        "tendon_displacement=1.2 mm, fiber_roll=90 deg, fiber_advance=-13 mm")


def test_bad_configurations_are_refused():
    with pytest.raises(ParameterError, match=r"must have 6 values .*got shape \(5,\)"):
        Configuration.from_array(np.zeros(5))
    with pytest.raises(ParameterError, match="unknown component 'tendon' of q; allowed: endoscope_curvature"):
        Configuration.from_edge_units({"tendon": 1.0})
