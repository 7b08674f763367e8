import math

import numpy as np
import pytest

from larynx_sim.models.sheath.section import circular_segment, notch_section


def _grid_section(ro, ri, w, n=3001):
    """Area, ybar and I of the spine by brute-force integration on a grid."""
    xs = np.linspace(-ro, ro, n)
    x, y = np.meshgrid(xs, xs)
    r = np.hypot(x, y)
    inside = (r <= ro) & (r >= ri) & (x <= ro - w)
    da = (xs[1] - xs[0]) ** 2
    area = inside.sum() * da
    xbar = x[inside].mean()
    second = ((x[inside] - xbar) ** 2).sum() * da
    return area, -xbar, second


def test_half_disc_matches_textbook():
    r = 2.0
    seg = circular_segment(r, 0.0)
    assert seg.area == pytest.approx(math.pi * r**2 / 2)
    assert seg.centroid == pytest.approx(4 * r / (3 * math.pi))
    assert seg.second_moment == pytest.approx(math.pi * r**4 / 8)


def test_segment_beyond_the_disc_is_empty_and_before_it_is_the_disc():
    assert circular_segment(1.0, 1.0).area == 0.0
    assert circular_segment(1.0, -1.5).area == pytest.approx(math.pi)


@pytest.mark.parametrize("w", [0.05, 0.3, 0.94, 1.05])  # shallow cut ... past the inner wall
def test_spine_properties_match_numerical_integration(w):
    ro, ri = 0.55, 0.45
    area, ybar, second = _grid_section(ro, ri, w)
    section = notch_section(ro, ri, w)
    assert section.area == pytest.approx(area, rel=2e-3)
    assert section.neutral_axis == pytest.approx(ybar, rel=2e-3, abs=1e-4)
    assert section.second_moment == pytest.approx(second, rel=5e-3)


def test_paper_neutral_axis():
    section = notch_section(0.55e-3, 0.45e-3, 0.94e-3)
    assert section.neutral_axis == pytest.approx(0.466e-3, abs=0.5e-6)


def test_cut_through_the_tube_is_refused():
    with pytest.raises(ValueError, match="no material"):
        notch_section(0.55, 0.45, 1.1)
