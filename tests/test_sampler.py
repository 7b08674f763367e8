"""RRT sampling of valid configurations (sim.sampler) on phantom-1 and a synthetic wall."""

from dataclasses import replace
import math

import numpy as np
import pytest

from models.anatomy import TriangleMesh
from models.endoscope_spec import EndoscopeDesign
from models.errors import LarynxSimError
from sim import sampler
from sim.configuration import ConfigurationQuery
from sim.rays import make_ray_engine, visible_from
from sim.sampler import REJECTION_REASONS, TipValidity, sample_configurations

N = 300


@pytest.fixture(scope="module")
def samples(phantom_scenes):
    return {inst: sample_configurations(phantom_scenes[inst], N, seed=7) for inst in ("steerable", "traditional")}


# --- TipValidity on a synthetic scene: camera at the origin looking along +z -------------

def _wall_tissue() -> TriangleMesh:
    """A square wall |x|, |y| <= 5 mm at z = 20 mm, and two tiny triangles far off the
    rays that set the bounds to (-20, -20, -10) .. (20, 20, 60) mm."""
    mm = 1e-3
    v = np.array([[-5, -5, 20], [5, -5, 20], [5, 5, 20], [-5, 5, 20],
                  [-20, -20, -10], [-19.9, -20, -10], [-20, -19.9, -10],
                  [20, 20, 60], [19.9, 20, 60], [20, 19.9, 60]], float) * mm
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 8, 9]])
    return TriangleMesh(vertices=v, faces=f)


def _query(tip_mm, collides=False, camera_pose=None) -> ConfigurationQuery:
    tip = np.eye(4)
    tip[:3, 3] = np.asarray(tip_mm, float) * 1e-3
    return ConfigurationQuery(tip_pose=tip, camera_pose=np.eye(4) if camera_pose is None else camera_pose,
                              collides=collides)


def _at(dist_mm, angle_deg):
    a = math.radians(angle_deg)
    return (dist_mm * math.sin(a), 0.0, dist_mm * math.cos(a))


@pytest.mark.parametrize("tip_mm, collides, expected", [
    ((0, 0, 10), False, None),
    ((0, 0, 10), True, "collision"),
    ((0, 0, 30), False, "hidden"),  # behind the wall
    ((1, 1, 19.9), False, None),  # just in front of it
    (_at(10, 41.5), False, None),
    (_at(10, 43.5), False, "out_of_view"),
    (_at(3.1, 0), False, None),
    (_at(2.9, 0), False, "out_of_view"),
    (_at(49, 20), False, None),  # passes beside the wall
    (_at(51, 20), False, "out_of_view"),
    ((25, 0, 35), False, "out_of_bounds"),  # 35.5 deg, 43 mm, but x > 20 mm
])
def test_validity_checks_each_protocol_condition(tip_mm, collides, expected):
    validity = TipValidity(_wall_tissue(), EndoscopeDesign())
    assert validity.reason(_query(tip_mm, collides)) == expected
    assert validity(_query(tip_mm, collides)) is (expected is None)


def test_validity_uses_the_camera_z_axis_and_position():
    validity = TipValidity(_wall_tissue(), EndoscopeDesign())
    looking_down = np.diag([1.0, -1.0, -1.0, 1.0])  # z -> -z
    assert validity.reason(_query((0, 0, 10), camera_pose=looking_down)) == "out_of_view"
    moved = np.eye(4)
    moved[:3, 3] = [0.0, 0.0, 0.015]  # 5 mm in front of the wall: the tip at 30 mm is 15 mm away, hidden
    assert validity.reason(_query((0, 0, 30), camera_pose=moved)) == "hidden"
    moved[:3, 3] = [0.0, 0.0, 0.025]  # past the wall
    assert validity.reason(_query((0, 0, 30), camera_pose=moved)) is None


# --- RRT on phantom-1 ----------------------------------------------------------------------

def test_same_seed_same_samples_other_seed_differs(phantom_scenes, samples):
    again = sample_configurations(phantom_scenes["steerable"], N, seed=7)
    first = samples["steerable"]
    for name in ("q", "tip_poses", "camera_poses"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    assert (again.attempts, again.rejections) == (first.attempts, first.rejections)
    other = sample_configurations(phantom_scenes["steerable"], N, seed=8)
    assert not np.array_equal(other.q[1:], first.q[1:])


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_every_accepted_configuration_is_valid_when_rechecked(phantom_scenes, samples, instrument):
    built, s = phantom_scenes[instrument], samples[instrument]
    assert s.q.shape == (N, 6) and s.tip_poses.shape == s.camera_poses.shape == (N, 4, 4)
    assert not np.any(np.all(s.q == built.start_configuration, axis=1))  # the root is not recorded
    box, data = built.configurator.box, built.new_data()
    engine = make_ray_engine(built.anatomy.tissue, backend="mujoco")  # the other backend
    lo, hi = built.anatomy.tissue.bounds
    endoscope = built.description.endoscope
    for i, q in enumerate(s.q):
        assert np.all(q >= box.lower) and np.all(q <= box.upper)
        answer = built.configurator.query(data, q)
        assert not answer.collides
        np.testing.assert_allclose(answer.tip_pose, s.tip_poses[i], atol=1e-12)
        np.testing.assert_allclose(answer.camera_pose, s.camera_poses[i], atol=1e-12)
        camera, tip = answer.camera_pose[:3, 3], answer.tip_pose[:3, 3]
        v = tip - camera
        dist = np.linalg.norm(v)
        assert 3e-3 <= dist <= 50e-3
        assert math.degrees(math.acos(np.clip(v @ answer.camera_pose[:3, 2] / dist, -1, 1))) <= 42.5
        assert np.all(tip >= lo) and np.all(tip <= hi)
        assert visible_from(engine, camera, tip[None], np.array([-1]), answer.camera_pose[:3, 2],
                            endoscope.camera_fov, endoscope.camera_near, endoscope.camera_far)[0]


@pytest.mark.parametrize("step", [0.06, 0.02])
def test_tree_grows_in_steps_of_at_most_step(phantom_scenes, samples, step):
    built = phantom_scenes["steerable"]
    s = samples["steerable"] if step == 0.06 else sample_configurations(built, 200, seed=3, step=step)
    box = built.configurator.box
    u = np.array([box.normalize(q) for q in np.concatenate([built.start_configuration[None], s.q])])
    gaps = np.array([np.linalg.norm(u[:i] - u[i], axis=1).min() for i in range(1, len(u))])
    assert gaps.max() <= step + 1e-9
    assert np.median(gaps) > 0.5 * step  # it does step, not creep
    spread = u.max(axis=0) - u.min(axis=0)
    assert np.all(spread > 2 * step)  # every free component explored


def test_traditional_tendon_stays_zero(phantom_scenes, samples):
    s = samples["traditional"]
    assert phantom_scenes["traditional"].configurator.box.upper[3] == 0.0
    np.testing.assert_array_equal(s.q[:, 3], 0.0)
    assert np.all(np.ptp(s.q[:, [0, 1, 2, 4, 5]], axis=0) > 0)


def test_rejections_are_counted_by_reason(phantom_scenes, monkeypatch):
    seen = []
    original = TipValidity.reason

    def spy(self, query):
        why = original(self, query)
        seen.append(why)
        return why

    monkeypatch.setattr(sampler.TipValidity, "reason", spy)
    s = sample_configurations(phantom_scenes["steerable"], 200, seed=5)
    assert set(s.rejections) == set(REJECTION_REASONS)
    assert seen.count(None) == 200
    for reason in REJECTION_REASONS:
        if reason != "duplicate":
            assert s.rejections[reason] == seen.count(reason), reason
    assert s.attempts == len(seen) + s.rejections["duplicate"] == 200 + sum(s.rejections.values())
    assert s.rejections["collision"] > 0  # phantom-1 rejects many configurations
    assert s.acceptance_rate == pytest.approx(200 / s.attempts)


def test_progress_reports_each_acceptance(phantom_scenes):
    calls = []
    sample_configurations(phantom_scenes["traditional"], 25, seed=1, progress=calls.append)
    assert calls == list(range(1, 26))


def test_exhausted_attempts_raise_with_the_counts(phantom_scenes):
    with pytest.raises(LarynxSimError, match=r"after 20 attempts.* of 100 configurations accepted.*collision"):
        sample_configurations(phantom_scenes["steerable"], 100, seed=0, max_attempts=20)


def test_start_is_the_root_only_and_must_not_collide(phantom_scenes):
    """The lab's rule: a start that collides is an error; one that is merely out of
    view or out of bounds roots the tree but is not a sample."""
    built = phantom_scenes["steerable"]
    box = built.configurator.box
    colliding = box.denormalize(np.array([0.5, 0.5, 0.5, 1.0, 0.5, 1.0]))  # full tendon, fiber out: into the wall
    assert built.configurator.query(built.new_data(), colliding).collides
    with pytest.raises(LarynxSimError, match="start configuration touches the tissue"):
        sample_configurations(replace(built, start_configuration=colliding), 10, seed=0)
    validity, data = TipValidity.for_scene(built), built.new_data()
    rng = np.random.default_rng(0)
    u0 = box.normalize(built.start_configuration)
    for u in np.clip(u0 + rng.normal(0.0, 0.15, (2000, 6)), 0, 1):  # near the start: free but no sample
        outside = box.denormalize(u)
        if validity.reason(built.configurator.query(data, outside)) in ("out_of_view", "hidden"):
            break
    else:
        pytest.fail("no free but invalid configuration found")
    s = sample_configurations(replace(built, start_configuration=outside), 10, seed=0)
    assert len(s.q) == 10 and not np.any(np.all(s.q == outside, axis=1))


def test_draws_outside_every_domain_cost_no_query(phantom_scenes, monkeypatch):
    """Dynamic domains: a draw farther from its nearest node than that node's domain is
    skipped before any query, so queries == attempts - duplicates."""
    built = phantom_scenes["steerable"]
    calls = []
    original = built.configurator.query
    monkeypatch.setattr(built.configurator, "query", lambda data, q: calls.append(1) or original(data, q))
    s = sample_configurations(built, 400, seed=2, local=0.0)
    assert len(calls) == s.attempts - s.rejections["duplicate"] + 1  # and the start's query
    narrow = sample_configurations(built, 400, seed=2, local=0.0, domain=1.0)
    assert narrow.acceptance_rate > s.acceptance_rate  # smaller domains: fewer doomed steps


def test_real_scan_sampling_does_not_stall(scan_scenes):
    """On larynx3_c1, with the scope checked too, 2000 configurations come within 10
    attempts each (dynamic domains), all valid."""
    built = scan_scenes["steerable"]
    s = sample_configurations(built, 2000, seed=0)
    assert s.attempts <= 10 * 2000
    validity = TipValidity.for_scene(built)
    data = built.new_data()
    for q in s.q[::97]:
        assert validity(built.configurator.query(data, q))
    box = built.configurator.box
    spread = np.ptp((s.q - box.lower) / (box.upper - box.lower), axis=0)
    assert spread[3] > 0.3 and spread[4] > 0.5  # tendon and fiber roll explored
