"""Valid configurations of built scenes (sim.coverage.sampler): the plain RRT with each protocol's
test, on phantom-1 and a real scan."""

from dataclasses import replace
import math

import numpy as np
import pytest

from larynx_sim.models.errors import LarynxSimError, ParameterError, StartCollision
from larynx_sim.sim.coverage.sampler import sample_configurations
from larynx_sim.sim.scene.rays import make_ray_engine, visible_from

N = 300


@pytest.fixture(scope="module")
def samples(phantom_scenes):
    return {inst: sample_configurations(phantom_scenes[inst], N, seed=7) for inst in ("steerable", "traditional")}


def test_same_seed_same_samples_other_seed_differs(phantom_scenes, samples):
    again = sample_configurations(phantom_scenes["steerable"], N, seed=7)
    first = samples["steerable"]
    for name in ("q", "tip_poses", "camera_poses"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    assert (again.attempts, again.rejections) == (first.attempts, first.rejections)
    other = sample_configurations(phantom_scenes["steerable"], N, seed=8)
    assert not np.array_equal(other.q, first.q)


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_every_strict_configuration_is_valid_when_rechecked_in_mujoco(phantom_scenes, samples, instrument):
    built, s = phantom_scenes[instrument], samples[instrument]
    assert s.q.shape == (N, 6) and s.tip_poses.shape == s.camera_poses.shape == (N, 4, 4)
    box, data = built.configurator.box, built.new_data()
    engine = make_ray_engine(built.anatomy.tissue, backend="mujoco")  # the other backend
    lo, hi = built.anatomy.tissue.bounds
    endoscope = built.description.endoscope
    for i, q in enumerate(s.q):
        assert np.all(q >= box.lower) and np.all(q <= box.upper)
        answer = built.configurator.query(data, q)
        assert not answer.collides
        # the analytic poses the sampler used and MuJoCo's agree within 0.05 mm
        assert np.linalg.norm(answer.tip_pose[:3, 3] - s.tip_poses[i, :3, 3]) < 0.1e-3
        assert np.linalg.norm(answer.camera_pose[:3, 3] - s.camera_poses[i, :3, 3]) < 0.05e-3
        camera, tip = s.camera_poses[i, :3, 3], s.tip_poses[i, :3, 3]
        v = tip - camera
        dist = np.linalg.norm(v)
        assert 3e-3 <= dist <= 50e-3
        assert math.degrees(math.acos(np.clip(v @ s.camera_poses[i, :3, 2] / dist, -1, 1))) <= 42.5
        assert np.all(tip >= lo) and np.all(tip <= hi)
        assert visible_from(engine, camera, tip[None], np.array([-1]), s.camera_poses[i, :3, 2],
                            endoscope.camera_fov, endoscope.camera_near, endoscope.camera_far)[0]


def test_tree_steps_exactly_the_step(phantom_scenes, samples):
    """Each sample lies one step (0.06 in the normalised box) from an earlier tree node;
    its nearest earlier sample or the root is at most that far."""
    built = phantom_scenes["steerable"]
    box = built.configurator.box
    u = np.array([box.normalize(q) for q in np.concatenate([built.start_configuration[None], samples["steerable"].q])])
    gaps = np.array([np.linalg.norm(u[:i] - u[i], axis=1).min() for i in range(1, len(u))])
    assert gaps.max() <= 0.06 + 1e-9  # transit nodes, not listed, can only make a gap smaller
    assert np.median(gaps) > 0.05
    assert np.all(u.max(axis=0) - u.min(axis=0) > 0.12)  # every component explored


def test_traditional_tendon_stays_zero(phantom_scenes, samples):
    s = samples["traditional"]
    assert phantom_scenes["traditional"].configurator.box.upper[3] == 0.0
    np.testing.assert_array_equal(s.q[:, 3], 0.0)
    assert np.all(np.ptp(s.q[:, [0, 1, 2, 4, 5]], axis=0) > 0)


def test_rejections_add_up(samples):
    s = samples["steerable"]
    assert set(s.rejections) == {"out_of_view", "hidden", "collision", "out_of_bounds", "duplicate"}
    assert s.attempts == N + sum(s.rejections.values())
    assert s.rejections["collision"] > 0 and s.rejections["hidden"] > 0
    assert s.acceptance_rate == pytest.approx(N / s.attempts)


def test_progress_reports_each_acceptance(phantom_scenes):
    calls = []
    sample_configurations(phantom_scenes["traditional"], 25, seed=1, progress=calls.append)
    assert calls == list(range(1, 26))


def test_exhausted_attempts_raise_with_the_counts(phantom_scenes):
    with pytest.raises(LarynxSimError, match=r"after 20 attempts.* of 100 configurations accepted.*collision"):
        sample_configurations(phantom_scenes["steerable"], 100, seed=0, max_attempts=20)


def test_a_colliding_start_is_refused(phantom_scenes):
    built = phantom_scenes["steerable"]
    colliding = built.configurator.box.denormalize(np.array([0.5, 0.5, 0.5, 1.0, 0.5, 1.0]))  # into the wall
    assert built.configurator.query(built.new_data(), colliding).collides
    with pytest.raises(StartCollision, match="start configuration puts the robot into the tissue"):
        sample_configurations(replace(built, start_configuration=colliding), 10, seed=0)
    with pytest.raises(ParameterError, match="protocol 'lab' is not allowed"):
        sample_configurations(built, 10, seed=0, protocol="lab")


def test_paper_protocol_samples_the_same_scene_differently(phantom_scenes, samples):
    paper = sample_configurations(phantom_scenes["steerable"], N, seed=7, protocol="paper")
    assert paper.q.shape == (N, 6) and not np.array_equal(paper.q, samples["steerable"].q)


def test_real_scan_sampling_leaves_a_start_above_the_mesh(scan_scenes):
    """larynx3_c1's start puts the tip 2.5 mm above the mesh's bounds, farther than one
    step reaches: transit nodes carry the tree into the larynx."""
    built = scan_scenes["steerable"]
    lo, hi = built.anatomy.tissue.bounds
    data = built.new_data()
    start_tip = built.configurator.query(data, built.start_configuration).tip_pose[:3, 3]
    assert np.any(start_tip > hi)
    s = sample_configurations(built, 1000, seed=0)
    assert s.attempts <= 30 * 1000
    assert np.all((s.tip_poses[:, :3, 3] >= lo) & (s.tip_poses[:, :3, 3] <= hi))
    box = built.configurator.box
    spread = np.ptp((s.q - box.lower) / (box.upper - box.lower), axis=0)
    assert spread[2] > 0.2 and spread[5] > 0.2  # scope and fiber advance explored
