"""The depth-render camera check (sim.coverage.depth_check) against occlusion rays."""

import math

import numpy as np
import pytest

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.coverage.laser import beam_rays
from larynx_sim.sim.coverage.sampler import sample_configurations
from larynx_sim.sim.render.offscreen import RenderError
from larynx_sim.sim.scene.rays import make_ray_engine, visible_from


def _check(mesh, poses, **kwargs):
    from larynx_sim.sim.coverage.depth_check import DepthCameraCheck

    try:
        return DepthCameraCheck(mesh, poses, **kwargs)
    except RenderError as exc:
        pytest.skip(f"no offscreen GL: {exc}")


def _square(z_mm, x_range=(-20, 20), y_range=(-20, 20)):
    (x0, x1), (y0, y1) = x_range, y_range
    v = np.array([[x0, y0, z_mm], [x1, y0, z_mm], [x1, y1, z_mm], [x0, y1, z_mm]], float) * 1e-3
    return TriangleMesh(vertices=v, faces=np.array([[0, 1, 2], [0, 2, 3]]))


def test_depth_image_is_metric_and_oriented_like_the_camera_pose():
    """A wall at z = 10 mm covering only x > 0 and y > 0 of a camera at the origin looking
    along +z: depth 10 mm in the bottom-right quadrant (image x right, y down), inf elsewhere."""
    with _check(_square(10, (0, 20), (0, 20)), np.eye(4)[None], size=64) as check:
        depth = check.depth_image(np.eye(4))
    assert depth.shape == (64, 64)
    quadrant = depth[36:, 36:]
    np.testing.assert_allclose(quadrant, 10e-3, rtol=1e-3)
    assert np.isinf(depth[:28, :]).all() and np.isinf(depth[:, :28]).all()


def test_point_behind_a_wall_is_hidden_and_in_front_seen():
    with _check(_square(10), np.eye(4)[None], size=64) as check:
        points = np.array([[1e-3, 1e-3, 9.5e-3], [1e-3, 1e-3, 10e-3], [1e-3, 1e-3, 12e-3], [0, 0, 2e-3],
                           [9e-3, 0, 9e-3]])
        seen = check(0, points, np.zeros(5, int))
    # in front, on the wall, behind, nearer than 3 mm, 45 deg off axis (outside 42.5 deg)
    assert seen.tolist() == [True, True, False, False, False]


def test_render_check_agrees_with_occlusion_rays_on_sampled_configurations(phantom_scenes):
    built = phantom_scenes["steerable"]
    s = sample_configurations(built, 160, seed=4)
    poses = s.camera_poses[::4]
    tips = s.tip_poses[::4]
    engine = make_ray_engine(built.anatomy.scored)
    e = built.description.endoscope
    rng = np.random.default_rng(1)
    agree = total = 0
    with _check(built.anatomy.scored, poses, endoscope=e) as check:
        for i, (tip, camera) in enumerate(zip(tips, poses)):
            o, d = beam_rays(tip, 500, math.radians(20), rng)
            hits = engine.first_hits(o, d, 3e-3)
            ok = hits.hit
            by_rays = visible_from(engine, camera[:3, 3], hits.point[ok], hits.face[ok], camera[:3, 2],
                                   e.camera_fov, e.camera_near, e.camera_far)
            by_render = check(i, hits.point[ok], hits.face[ok])
            agree += int(np.sum(by_rays == by_render))
            total += int(ok.sum())
    assert total > 3000
    assert agree / total >= 0.99


@pytest.mark.parametrize("size", [0, 20000, 64.0])
def test_bad_size_is_refused_before_any_gl(size):
    from larynx_sim.sim.coverage.depth_check import DepthCameraCheck

    with pytest.raises(ParameterError, match=f"^depth image size {size!r} is not allowed: must be an integer 1 to"):
        DepthCameraCheck(_square(10), np.eye(4)[None], size=size)
