import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.scene import build_scene, instrument_length
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.sim.scene.configuration import SceneConfigurator, configuration_box

ANATOMY = build_phantom("phantom-1")
L = instrument_length(Design())


def _box_hull(centre, half):
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    from scipy.spatial import ConvexHull

    points = np.asarray(centre) + corners * half
    return TriangleMesh(points, ConvexHull(points).simplices)


def _configured(instrument, hulls=()):
    model = build_scene(ANATOMY, list(hulls), instrument).compile()
    return model, mujoco.MjData(model), SceneConfigurator(model, instrument)


@pytest.fixture(scope="module")
def steerable():
    return _configured("steerable")


def test_box_follows_the_protocol():
    box = configuration_box("steerable")
    np.testing.assert_allclose(box.lower, [-40, -math.radians(100), 0, 0, -2 * math.pi, 3e-3 - L])
    full = SheathKinematics(Design().sheath).tendon_full_closure
    np.testing.assert_allclose(box.upper, [40, math.radians(100), 0.02, full, 2 * math.pi, 0.02])
    traditional = configuration_box("traditional")
    assert traditional.lower[Q.TENDON] == traditional.upper[Q.TENDON] == 0.0
    u = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(box.normalize(box.denormalize(u)), u)
    assert traditional.normalize(traditional.denormalize(u))[Q.TENDON] == 0.0


def test_out_of_range_components_are_named(steerable):
    _, _, configurator = steerable
    with pytest.raises(ParameterError, match=r"endoscope_roll = 120 deg is not allowed: must be in \[-100, 100\] deg"):
        configurator.qpos([0, math.radians(120), 0, 0, 0, 0])
    with pytest.raises(ParameterError, match="fiber_advance = nan mm"):
        configurator.qpos([0, 0, 0, 0, 0, float("nan")])


def test_a_batch_sets_the_joints_by_name(steerable):
    """qpos_many on (N, 6) equals qpos row by row; the named components land on their joints."""
    model, _, configurator = steerable
    q = configurator.box.denormalize(np.random.default_rng(5).random((7, 6)))
    many = configurator.qpos_many(q)
    np.testing.assert_array_equal(many, [configurator.qpos(row) for row in q])
    adr = lambda name: model.jnt_qposadr[model.joint(name).id]  # noqa: E731
    np.testing.assert_array_equal(many[:, adr("instrument/advance")], q[:, Q.FIBER_ADVANCE])
    np.testing.assert_array_equal(many[:, adr("endoscope/roll")], q[:, Q.ENDOSCOPE_ROLL])
    with pytest.raises(ParameterError, match=r"shape \(N, 6\)"):
        configurator.qpos_many(q[:, :5])


def test_tip_pose_is_the_swaney_tip_carried_by_the_scope(steerable):
    """Straight scope: tip = channel exit + fiber roll and advance applied to T_robot."""
    model, data, configurator = steerable
    kin = SheathKinematics(Design().sheath)
    dl, roll, advance = 0.8e-3, 0.7, 2e-3
    result = configurator.query(data, [0, 0, 0.005, dl, roll, advance])
    exit_pose = np.eye(4)
    exit_pose[:3, :3] = data.site("endoscope/channel_exit").xmat.reshape(3, 3)
    exit_pose[:3, 3] = data.site("endoscope/channel_exit").xpos
    carriage = np.eye(4)
    carriage[:3, :3] = [[math.cos(roll), -math.sin(roll), 0], [math.sin(roll), math.cos(roll), 0], [0, 0, 1]]
    carriage[2, 3] = advance
    expected = exit_pose @ carriage @ kin.tip_transform(dl)
    np.testing.assert_allclose(result.tip_pose, expected, atol=2e-6)


def test_camera_pose_looks_along_the_scope_axis_behind_the_entry(steerable):
    """The lab's placement: at zero advance the tip face is 41.6 - 37.14 = 4.46 mm
    behind the entry point, the camera 1.25 mm off the axis."""
    _, data, configurator = steerable
    result = configurator.query(data, np.zeros(6))
    np.testing.assert_allclose(result.camera_pose[:3, 2], ANATOMY.entry_direction, atol=1e-12)
    offset = result.camera_pose[:3, 3] - ANATOMY.entry_point
    assert offset @ ANATOMY.entry_direction == pytest.approx(-4.46e-3, abs=1e-9)
    lateral = offset - (offset @ ANATOMY.entry_direction) * ANATOMY.entry_direction
    assert np.linalg.norm(lateral) == pytest.approx(1.25e-3)


def test_notches_inside_the_channel_stay_straight(steerable):
    model, _, configurator = steerable
    qpos = configurator.qpos([0, 0, 0, 1.0e-3, 0, 3e-3 - L])  # only 3 mm out of the channel
    notches = np.array([qpos[model.jnt_qposadr[model.joint(f"instrument/notch_{i:02d}_hinge").id]]
                        for i in range(1, 11)])
    assert np.count_nonzero(notches) == 1  # the last notch alone is past the exit ...
    kin = SheathKinematics(Design().sheath)
    assert notches[-1] == pytest.approx(kin.notch_closure_angle)  # ... and takes the tendon up to its stop


FACE = 4.46e-3  # the tip face sits this far behind the entry point at zero advance


def test_collision_with_a_hull_in_front_of_the_fiber():
    tip_dir = ANATOMY.entry_direction
    block = _box_hull(ANATOMY.entry_point + (L - FACE + 10e-3) * tip_dir, 2e-3)
    model, data, configurator = _configured("traditional", [block])
    assert not configurator.query(data, [0, 0, 0, 0, 0, 0]).collides  # tip 10 mm short of the block's centre
    assert configurator.query(data, [0, 0, 0.01, 0, 0, 0]).collides  # 10 mm further: inside the block


def test_the_scope_is_checked_from_its_base_to_its_tip_face():
    axis, entry = ANATOMY.entry_direction, ANATOMY.entry_point
    ahead = _box_hull(entry + 3e-3 * axis + np.cross(axis, [1.0, 0, 0]) * 3.5e-3, 1e-3)  # beside the tip face
    model, data, configurator = _configured("traditional", [ahead])
    assert not configurator.query(data, [0, 0, 0, 0, 0, 0]).collides  # the face is 4.46 mm short of it
    assert configurator.query(data, [0, 0, 0.009, 0, 0, 0]).collides  # the scope body reaches it
    behind = _box_hull(entry - (41.6e-3 + 10e-3) * axis, 4e-3)  # 10 mm behind the base, around the axis
    model, data, configurator = _configured("traditional", [behind])
    assert not configurator.query(data, [0, 0, 0, 0, 0, 0]).collides  # the shaft pieces there are not counted
    assert configurator.penetration(data, [0, 0, 0, 0, 0, 0]) == 0.0


def test_ctrl_holds_the_configuration(steerable):
    model, _, configurator = steerable
    q = np.array([10.0, 0.2, 0.004, 0.5e-3, -0.3, 0.001])
    ctrl = configurator.ctrl(q)
    assert ctrl[model.actuator("instrument/tendon").id] == pytest.approx(0.5e-3)
    assert ctrl[model.actuator("endoscope/curvature").id] == pytest.approx(10.0)
    assert ctrl[model.actuator("instrument/advance").id] == pytest.approx(0.001)


def test_a_tip_face_inside_a_tissue_hull_always_collides(phantom_scenes):
    """Truth: the camera or channel-exit point lies inside one of the convex tissue hulls
    (half-space test); the scope's collision geoms then touch that hull."""
    from scipy.spatial import ConvexHull

    built = phantom_scenes["steerable"]
    configurator, data = built.configurator, built.new_data()
    planes = [ConvexHull(h.vertices).equations for h in built.hulls.hulls]
    rng = np.random.default_rng(3)
    inside_count = 0
    for q in configurator.box.denormalize(rng.random((300, 6))):
        answer = configurator.query(data, q)
        points = np.array([data.site_xpos[model_site] for model_site in
                           (built.model.site("endoscope/camera").id, built.model.site("endoscope/channel_exit").id)])
        inside = any(np.any(np.all(points @ p[:, :3].T + p[:, 3] <= -1e-5, axis=1)) for p in planes)
        inside_count += inside
        assert answer.collides or not inside
    assert inside_count >= 10  # random q push the scope tip into the wall often enough to test
    assert not configurator.query(data, built.start_configuration).collides


def test_the_tissue_mask_is_every_geom_but_the_scope_s_and_the_instrument_s(steerable):
    model, _, configurator = steerable
    names = [model.body(model.geom_bodyid[g]).name for g in range(model.ngeom)]
    expected = [not n.startswith(("instrument/", "endoscope/")) for n in names]
    np.testing.assert_array_equal(configurator.is_tissue, expected)
    assert 0 < configurator.is_tissue.sum() < model.ngeom
