import math

from larynx_sim.models.units import deg_to_rad, m_to_mm, mm_to_m, rad_to_deg


def test_conversions_are_inverse():
    assert mm_to_m(1.5) == 1.5e-3 and m_to_mm(1.5e-3) == 1.5
    assert deg_to_rad(180.0) == math.pi and rad_to_deg(math.pi) == 180.0
