import numpy as np
import pytest

from larynx_sim.models.se3 import exp_twist, hat, translation_z


def _expm_series(twist, length, terms=40):
    """Matrix exponential of the 4x4 twist matrix by its Taylor series."""
    xi = np.zeros((4, 4))
    xi[:3, :3] = hat(twist[3:])
    xi[:3, 3] = twist[:3]
    a = xi * length
    out, term = np.eye(4), np.eye(4)
    for k in range(1, terms):
        term = term @ a / k
        out = out + term
    return out


@pytest.mark.parametrize("seed", range(5))
def test_closed_form_matches_series(seed):
    rng = np.random.default_rng(seed)
    twist = rng.normal(size=6)
    length = rng.uniform(0.1, 2.0)
    np.testing.assert_allclose(exp_twist(twist, length), _expm_series(twist, length), atol=1e-10)


def test_planar_arc_about_y():
    kappa, s = 50.0, 0.01  # 1/m, m: a 0.5 rad arc of radius 20 mm
    theta = kappa * s
    t = exp_twist(np.array([0, 0, 1, 0, kappa, 0.0]), s)
    np.testing.assert_allclose(t[:3, 3], [(1 - np.cos(theta)) / kappa, 0, np.sin(theta) / kappa], atol=1e-15)
    np.testing.assert_allclose(t[:3, 2], [np.sin(theta), 0, np.cos(theta)], atol=1e-15)


def test_zero_rotation_is_a_translation():
    np.testing.assert_allclose(exp_twist(np.array([0, 0, 1, 0, 0, 0.0]), 0.3), translation_z(0.3))
    assert hat(np.array([1.0, 2, 3])) @ np.array([4.0, 5, 6]) == pytest.approx(np.cross([1, 2, 3], [4, 5, 6]))
