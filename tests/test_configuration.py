import math

import mujoco
import numpy as np
import pytest

from models.anatomy import TriangleMesh
from models.design import Design
from models.errors import ParameterError
from models.kinematics import SheathKinematics
from models.phantom import build_phantom
from models.scene import build_scene, instrument_length
from sim.configuration import SceneConfigurator, configuration_box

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
    assert traditional.lower[3] == traditional.upper[3] == 0.0
    u = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(box.normalize(box.denormalize(u)), u)
    assert traditional.normalize(traditional.denormalize(u))[3] == 0.0


def test_out_of_range_components_are_named(steerable):
    _, _, configurator = steerable
    with pytest.raises(ParameterError, match=r"endoscope_roll = 120 deg is not allowed: must be in \[-100, 100\] deg"):
        configurator.qpos([0, math.radians(120), 0, 0, 0, 0])
    with pytest.raises(ParameterError, match="fiber_advance = nan mm"):
        configurator.qpos([0, 0, 0, 0, 0, float("nan")])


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


def test_camera_pose_looks_along_the_scope_axis_at_the_entry(steerable):
    _, data, configurator = steerable
    result = configurator.query(data, np.zeros(6))
    np.testing.assert_allclose(result.camera_pose[:3, 2], ANATOMY.entry_direction, atol=1e-12)
    assert np.linalg.norm(result.camera_pose[:3, 3] - ANATOMY.entry_point) == pytest.approx(1.25e-3)
    assert (result.camera_pose[:3, 3] - ANATOMY.entry_point) @ ANATOMY.entry_direction == pytest.approx(0, abs=1e-12)


def test_notches_inside_the_channel_stay_straight(steerable):
    model, _, configurator = steerable
    qpos = configurator.qpos([0, 0, 0, 1.0e-3, 0, 3e-3 - L])  # only 3 mm out of the channel
    notches = np.array([qpos[model.jnt_qposadr[model.joint(f"instrument/notch_{i:02d}_hinge").id]]
                        for i in range(1, 11)])
    assert np.count_nonzero(notches) == 1  # the last notch alone is past the exit ...
    kin = SheathKinematics(Design().sheath)
    assert notches[-1] == pytest.approx(kin.notch_closure_angle)  # ... and takes the tendon up to its stop


def test_collision_with_a_hull_in_front_of_the_fiber():
    tip_dir = ANATOMY.entry_direction
    block = _box_hull(ANATOMY.entry_point + (L + 10e-3) * tip_dir, 2e-3)
    model, data, configurator = _configured("traditional", [block])
    assert not configurator.query(data, [0, 0, 0, 0, 0, 0]).collides  # tip 16 mm out, block at 24-28 mm
    assert configurator.query(data, [0, 0, 0.01, 0, 0, 0]).collides  # 10 mm further: inside the block


def test_ctrl_holds_the_configuration(steerable):
    model, _, configurator = steerable
    q = np.array([10.0, 0.2, 0.004, 0.5e-3, -0.3, 0.001])
    ctrl = configurator.ctrl(q)
    assert ctrl[model.actuator("instrument/tendon").id] == pytest.approx(0.5e-3)
    assert ctrl[model.actuator("endoscope/curvature").id] == pytest.approx(10.0)
    assert ctrl[model.actuator("instrument/advance").id] == pytest.approx(0.001)


def test_scope_tip_probes_flag_a_tip_face_inside_a_tissue_hull(phantom_scenes):
    """Truth: the camera or channel-exit point lies inside one of the convex tissue hulls
    (half-space test). The probes (0.1 mm spheres) agree on random configurations."""
    from scipy.spatial import ConvexHull

    built = phantom_scenes["steerable"]
    configurator, data = built.configurator, built.new_data()
    planes = [ConvexHull(h.vertices).equations for h in built.hulls.hulls]
    rng = np.random.default_rng(3)
    agree = inside_count = 0
    configs = configurator.box.denormalize(rng.random((300, 6)))
    for q in configs:
        answer = configurator.query(data, q)
        points = np.array([data.site_xpos[model_site] for model_site in
                           (built.model.site("endoscope/camera").id, built.model.site("endoscope/channel_exit").id)])
        inside = any(np.any(np.all(points @ p[:, :3].T + p[:, 3] <= 0.0, axis=1)) for p in planes)
        inside_count += inside
        agree += inside == answer.scope_in_tissue
    assert inside_count >= 10  # random q push the scope tip into the wall often enough to test
    assert agree / len(configs) >= 0.97
    assert not configurator.query(data, built.start_configuration).scope_in_tissue
