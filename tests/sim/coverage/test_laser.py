"""Laser beam sampling: uniform over the spherical cap, deterministic, rotated to the tip."""

import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.coverage.laser import beam_rays, laser_directions, to_tip_frame

HALF = np.deg2rad(30.0)  # the paper's 60 deg beam (lab code, FP200ERT)


def _rng(seed=0):
    return np.random.default_rng(seed)


def test_unit_vectors_inside_cap():
    d = laser_directions(20_000, HALF, _rng())
    assert d.shape == (20_000, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    angle = np.arccos(np.clip(d[:, 2], -1.0, 1.0))
    assert angle.max() <= HALF + 1e-12
    assert angle.max() > 0.99 * HALF  # the cap is filled out to its rim


@pytest.mark.parametrize("half_deg", [20.0, 30.0, 90.0, 180.0])
def test_uniform_in_solid_angle(half_deg):
    half = np.deg2rad(half_deg)
    n = 200_000
    d = laser_directions(n, half, _rng(1))
    # The cap above cos = (1 + cos half) / 2 holds half the solid angle.
    inner = np.mean(d[:, 2] >= 0.5 * (1.0 + np.cos(half)))
    assert abs(inner - 0.5) < 4.0 * np.sqrt(0.25 / n)
    # Mean direction: on the axis, with z = mean of cos (uniform) = (1 + cos half) / 2.
    mean = d.mean(axis=0)
    assert np.all(np.abs(mean[:2]) < 0.01)
    assert abs(mean[2] - 0.5 * (1.0 + np.cos(half))) < 0.005
    # Azimuth uniform: each quadrant holds a quarter.
    quadrant = (d[:, 0] >= 0) * 1 + (d[:, 1] >= 0) * 2
    np.testing.assert_allclose(np.bincount(quadrant, minlength=4) / n, 0.25, atol=0.005)


def test_deterministic_for_a_seed():
    a = laser_directions(1000, HALF, _rng(7))
    b = laser_directions(1000, HALF, _rng(7))
    c = laser_directions(1000, HALF, _rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_zero_half_angle_and_zero_rays():
    d = laser_directions(5, 0.0, _rng())
    np.testing.assert_allclose(d, np.tile([0.0, 0.0, 1.0], (5, 1)))
    assert laser_directions(0, HALF, _rng()).shape == (0, 3)


@pytest.mark.parametrize("args", [(-1, HALF), (2.5, HALF), (True, HALF), (10, -0.1),
                                  (10, 4.0), (10, float("nan"))])
def test_bad_arguments(args):
    with pytest.raises(ParameterError):
        laser_directions(*args, _rng())
    with pytest.raises(ParameterError):
        laser_directions(10, HALF, np.random.RandomState(0))


def _pose(axis_angle_deg=(0.0, 90.0, 0.0), pos=(0.01, -0.02, 0.03)):
    """Rotation about y by 90 deg: the tip's z axis points along world +x."""
    a = np.deg2rad(axis_angle_deg[1])
    pose = np.eye(4)
    pose[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    pose[:3, 3] = pos
    return pose


def test_to_tip_frame_rotates_the_axis():
    pose = _pose()
    np.testing.assert_allclose(to_tip_frame(pose, [[0.0, 0.0, 1.0]]), [[1.0, 0.0, 0.0]],
                               atol=1e-15)


def test_beam_rays_in_the_tip_frame():
    pose = _pose()
    origins, dirs = beam_rays(pose, 5000, HALF, _rng(3))
    np.testing.assert_array_equal(origins, np.tile(pose[:3, 3], (5000, 1)))
    angle = np.arccos(np.clip(dirs @ pose[:3, 2], -1.0, 1.0))
    assert angle.max() <= HALF + 1e-12
    # Same draws as the local sampler, rotated.
    np.testing.assert_allclose(dirs, laser_directions(5000, HALF, _rng(3)) @ pose[:3, :3].T)


@pytest.mark.parametrize("pose", [np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]),
                                  np.full((4, 4), np.nan), 2.0 * np.eye(4)])
def test_bad_pose(pose):
    with pytest.raises(ParameterError):
        beam_rays(pose, 10, HALF, _rng())
