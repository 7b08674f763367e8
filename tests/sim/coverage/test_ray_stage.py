"""The batched coverage ray stage (sim.coverage.ray_stage) against the per-configuration reference
path (RayEngine.first_hits + visible_from) and across backends."""

import math

import numpy as np
import pytest

from larynx_sim.sim.coverage.laser import beam_rays
from larynx_sim.sim.coverage.ray_stage import LaserPass, cast_coverage
from larynx_sim.sim.coverage.sampler import sample_configurations
from larynx_sim.sim.scene.rays import EmbreeRayEngine, MujocoRayEngine, visible_from

RAYS, HALF_ANGLE, RANGE = 300, math.radians(20.0), 3e-3


@pytest.fixture(scope="module")
def samples(phantom_scenes):
    built = phantom_scenes["steerable"]
    return built, sample_configurations(built, 120, seed=11)


def _reference(engine, samples, rng, configs=None):
    """One configuration at a time, through the checked public calls; `configs`, if
    given, (reached, seen) (F,) counts of the configurations that reached / saw each face."""
    built, s = samples
    e = built.description.endoscope
    faces = len(engine.mesh.faces)
    hits, seen_hits = np.zeros(faces, int), np.zeros(faces, int)
    local = [None] * len(s.tip_poses)
    from larynx_sim.sim.coverage.laser import laser_directions

    directions = laser_directions(RAYS * len(s.tip_poses), HALF_ANGLE, rng).reshape(len(s.tip_poses), RAYS, 3)
    for i, (tip, camera) in enumerate(zip(s.tip_poses, s.camera_poses)):
        local[i] = directions[i] @ tip[:3, :3].T
        reached = engine.first_hits(np.broadcast_to(tip[:3, 3], local[i].shape), local[i], RANGE)
        ok = reached.hit
        np.add.at(hits, reached.face[ok], 1)
        seen = visible_from(engine, camera[:3, 3], reached.point[ok], reached.face[ok], camera[:3, 2],
                            e.camera_fov, e.camera_near, e.camera_far)
        np.add.at(seen_hits, reached.face[ok][seen], 1)
        if configs is not None:
            configs[0][np.unique(reached.face[ok])] += 1
            configs[1][np.unique(reached.face[ok][seen])] += 1
    return hits, seen_hits


def test_batched_embree_stage_matches_the_reference_path(samples):
    built, s = samples
    engine = EmbreeRayEngine(built.anatomy.scored)
    stage = cast_coverage(engine, s.tip_poses, s.camera_poses, RAYS, HALF_ANGLE, RANGE,
                          built.description.endoscope, np.random.default_rng(5))
    hits, seen_hits = _reference(engine, samples, np.random.default_rng(5))
    assert hits.sum() > 3000 and seen_hits.sum() > 1000  # the check sees real work
    assert stage.laser_rays == len(s.tip_poses) * RAYS
    assert np.abs(stage.hits - hits).sum() <= 1e-4 * hits.sum()  # float32 range cut vs float64
    assert np.abs(stage.seen_hits - seen_hits).sum() <= 1e-4 * seen_hits.sum()
    assert np.all(stage.seen_hits <= stage.hits)


def test_mujoco_backend_through_the_stage_agrees_with_embree(samples):
    built, s = samples
    args = (s.tip_poses[::3], s.camera_poses[::3], RAYS, HALF_ANGLE, RANGE, built.description.endoscope)
    embree = cast_coverage(EmbreeRayEngine(built.anatomy.scored), *args, np.random.default_rng(2))
    mujoco_ = cast_coverage(MujocoRayEngine(built.anatomy.scored), *args, np.random.default_rng(2))
    assert embree.hits.sum() > 1000
    assert np.abs(embree.hits - mujoco_.hits).sum() <= 1e-3 * embree.hits.sum()
    assert np.abs(embree.seen_hits - mujoco_.seen_hits).sum() <= 1e-3 * embree.seen_hits.sum()


def test_custom_camera_check_is_called_per_configuration_with_its_hits(samples):
    built, s = samples
    calls = []

    def nobody_sees(config, points, faces):
        calls.append((config, len(points)))
        assert points.shape == (len(faces), 3) and np.all(faces >= 0)
        tip = s.tip_poses[config][:3, 3]
        assert np.all(np.linalg.norm(points - tip, axis=1) <= RANGE * (1 + 1e-4))  # its own tip's hits
        return np.zeros(len(points), bool)

    stage = cast_coverage(EmbreeRayEngine(built.anatomy.scored), s.tip_poses[:50], s.camera_poses[:50], RAYS,
                          HALF_ANGLE, RANGE, built.description.endoscope, np.random.default_rng(0),
                          camera_check=nobody_sees)
    assert stage.seen_hits.sum() == 0 and stage.hits.sum() == sum(n for _, n in calls) > 0
    assert [c for c, _ in calls] == sorted({c for c, _ in calls})


def test_same_rng_same_result_and_beam_rays_stay_in_the_cone(samples):
    built, s = samples
    engine = EmbreeRayEngine(built.anatomy.scored)
    args = (s.tip_poses[:30], s.camera_poses[:30], RAYS, HALF_ANGLE, RANGE, built.description.endoscope)
    a = cast_coverage(engine, *args, np.random.default_rng(9))
    b = cast_coverage(engine, *args, np.random.default_rng(9))
    np.testing.assert_array_equal(a.hits, b.hits)
    np.testing.assert_array_equal(a.seen_hits, b.seen_hits)
    _, d = beam_rays(s.tip_poses[0], 2000, HALF_ANGLE, np.random.default_rng(0))
    cos = d @ s.tip_poses[0][:3, 2]
    assert cos.min() >= math.cos(HALF_ANGLE) - 1e-6 and np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)


def test_incidence_counts_are_the_configurations_that_reached_each_face(samples):
    """configs_reached[f]: how many configurations lased face f (not how many rays);
    configs_seen[f]: how many saw it while lasing it (the estimators' incidence)."""
    built, s = samples
    engine = EmbreeRayEngine(built.anatomy.scored)
    stage = cast_coverage(engine, s.tip_poses, s.camera_poses, RAYS, HALF_ANGLE, RANGE,
                          built.description.endoscope, np.random.default_rng(5))
    faces = len(engine.mesh.faces)
    counts = (np.zeros(faces, int), np.zeros(faces, int))
    _reference(engine, samples, np.random.default_rng(5), counts)
    assert counts[0].max() > 1 and (stage.configs_reached < stage.hits).any()  # rays per face exceed configs
    assert np.abs(stage.configs_reached - counts[0]).sum() <= 1e-3 * counts[0].sum()  # float32 range cut
    assert np.abs(stage.configs_seen - counts[1]).sum() <= 1e-3 * counts[1].sum()
    np.testing.assert_array_equal(stage.configs_reached > 0, stage.hits > 0)
    np.testing.assert_array_equal(stage.configs_seen > 0, stage.seen_hits > 0)


def test_casting_in_steps_is_casting_at_once(samples):
    """The laser pass of a run grown in steps (the stopping rule) and its kept prefixes."""
    built, s = samples
    engine = EmbreeRayEngine(built.anatomy.scored)
    args = (engine, RAYS, HALF_ANGLE, RANGE, built.description.endoscope)
    once = cast_coverage(engine, s.tip_poses, s.camera_poses, RAYS, HALF_ANGLE, RANGE,
                         built.description.endoscope, np.random.default_rng(4))
    steps = LaserPass(*args, np.random.default_rng(4), marks=(15, 70))
    for a, b in ((0, 20), (20, 21), (21, 120)):  # cuts off the 64-configuration batches
        steps.cast(s.tip_poses[a:b], s.camera_poses[a:b])
    grown = steps.result()
    for name in ("hits", "seen_hits", "first_reached", "first_seen", "configs_reached", "configs_seen"):
        np.testing.assert_array_equal(getattr(grown, name), getattr(once, name), err_msg=name)
    prefix = cast_coverage(engine, s.tip_poses[:70], s.camera_poses[:70], RAYS, HALF_ANGLE, RANGE,
                           built.description.endoscope, np.random.default_rng(4))
    np.testing.assert_array_equal(steps.prefix_counts[70][0], prefix.configs_reached)
    np.testing.assert_array_equal(steps.prefix_counts[70][1], prefix.configs_seen)
    assert set(steps.prefix_counts) == {15, 70}
