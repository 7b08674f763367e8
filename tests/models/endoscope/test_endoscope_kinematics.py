"""The lab framework's endoscope frames (facts.md), by hand and against MuJoCo."""

import math

import mujoco
import numpy as np

from larynx_sim.models.endoscope.endoscope_kinematics import EndoscopeKinematics, arc_transforms, base_pose
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign

MM = 1e-3


def test_frames_match_the_hand_computation():
    """Entry E = (10, 20, 30) mm looking along +x; q = (20 1/m, 90 deg, 5 mm).

    Rodrigues with z = (0, 0, 1), axis a = (1, 0, 0): v = z x a = (0, 1, 0), c = 0,
    R0 = I + [v]x + [v]x^2 = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]; times the +90 deg turn
    about z, R = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]: base x = (0, 1, 0), y = (0, 0, 1),
    z = (1, 0, 0), origin E - 41.6 mm z = (-31.6, 20, 30) mm.
    Roll 90 deg about z: x' = base y = (0, 0, 1), y' = -base x = (0, -1, 0).
    Advance 5 mm: the bend starts at (-26.6, 20, 30) mm.
    Bend: theta = kappa L = 0.02 1/mm x 25.71 mm, radius 50 mm, in the x'-z' plane:
    end = start + 50 (1 - cos theta) x' + 50 sin theta z'; tip axis t = cos theta z' +
    sin theta x'; tip face = end + 11.43 t. The tip's y stays y' = (0, -1, 0): the camera
    is 1.25 mm along -y (at +1.25 mm world y), the channel 1.25 mm along +y.
    """
    design = EndoscopeDesign()
    entry = np.array([10.0, 20.0, 30.0]) * MM
    base = base_pose(entry, entry + np.array([1.0, 0, 0]), design)
    np.testing.assert_allclose(base[:3, :3], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(base[:3, 3], np.array([-31.6, 20, 30]) * MM, atol=1e-12)

    theta = 0.02 * 25.71
    x1, z1 = np.array([0.0, 0, 1]), np.array([1.0, 0, 0])
    start = np.array([-26.6, 20, 30])
    end = start + 50 * (1 - math.cos(theta)) * x1 + 50 * math.sin(theta) * z1
    axis = math.cos(theta) * z1 + math.sin(theta) * x1
    face = end + 11.43 * axis
    camera, channel = face + [0, 1.25, 0], face - np.array([0, 1.25, 0])

    kin = EndoscopeKinematics(base, design)
    q = np.array([[20.0, math.pi / 2, 5 * MM, 0, 0, 0]])
    tip = kin.tip(q)[0]
    np.testing.assert_allclose(tip[:3, 3] / MM, face, atol=1e-9)
    np.testing.assert_allclose(tip[:3, 2], axis, atol=1e-12)
    np.testing.assert_allclose(kin.camera(tip[None])[0, :3, 3] / MM, camera, atol=1e-9)
    np.testing.assert_allclose(kin.channel(tip[None])[0, :3, 3] / MM, channel, atol=1e-9)
    # At zero advance and curvature the tip face is 41.6 - 37.14 = 4.46 mm behind E.
    straight = kin.tip(np.zeros((1, 6)))[0]
    np.testing.assert_allclose(straight[:3, 3] / MM, [10 - 4.46, 20, 30], atol=1e-9)


def test_along_plane_puts_camera_and_channel_in_the_bending_plane():
    design = EndoscopeDesign(bending_plane="along")
    assert design.camera_position_on_tip_face == (-1.25e-3, 0.0, 0.0)
    assert design.channel_position_on_tip_face == (1.25e-3, 0.0, 0.0)
    assert EndoscopeDesign().channel_position_on_tip_face == (0.0, 1.25e-3, 0.0)


def test_axis_along_minus_z_turns_half_a_turn():
    """The phantoms look straight down -z, where the Rodrigues formula divides by zero."""
    base = base_pose(np.zeros(3), np.array([0, 0, -1.0]))
    np.testing.assert_allclose(base[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(base[:3, :3] @ base[:3, :3].T, np.eye(3), atol=1e-12)


def test_arc_is_the_limit_of_small_curvature():
    tiny, zero = arc_transforms(np.array([1e-10]), 0.02)[0], arc_transforms(np.array([0.0]), 0.02)[0]
    np.testing.assert_allclose(tiny, zero, atol=1e-9)
    np.testing.assert_allclose(zero[:3, 3], [0, 0, 0.02])


def test_backbone_runs_from_the_base_to_the_tip_face():
    design = EndoscopeDesign()
    kin = EndoscopeKinematics(np.eye(4), design)
    q = np.array([[30.0, 0.3, 12 * MM, 0, 0, 0]])
    frames = kin.backbone(q, 0.7e-3).frames()[0]
    np.testing.assert_allclose(frames[0][:3, 3], 0.0, atol=1e-15)
    np.testing.assert_allclose(frames[-1], kin.tip(q)[0], atol=1e-12)
    gaps = np.linalg.norm(np.diff(frames[:, :3, 3], axis=0), axis=1)
    assert gaps.max() <= 0.7e-3 + 1e-12


def test_mujoco_scene_follows_the_lab_kinematics(phantom_scenes):
    """The MuJoCo scope (a chain of ten coupled hinges) puts its camera, channel exit and
    tip face where the constant-curvature model does, within 0.05 mm."""
    built = phantom_scenes["steerable"]
    anatomy, design = built.anatomy, built.description.endoscope
    kin = EndoscopeKinematics(base_pose(anatomy.entry_point, anatomy.entry_point + anatomy.entry_direction, design),
                              design)
    model, data = built.model, mujoco.MjData(built.model)
    box = built.configurator.box
    rng = np.random.default_rng(4)
    for u in rng.random((20, 6)):
        q = box.denormalize(u)
        built.configurator.apply(data, q)
        tip = kin.tip(q[None])
        for site, pose in (("camera", kin.camera(tip)), ("channel_exit", kin.channel(tip)), ("tip_face", tip)):
            got = data.site_xpos[model.site(f"endoscope/{site}").id]
            assert np.linalg.norm(got - pose[0, :3, 3]) < 0.05e-3, site
        np.testing.assert_allclose(data.site_xmat[model.site("endoscope/camera").id].reshape(3, 3)[:, 2],
                                   tip[0, :3, 2], atol=1e-3)


def test_backbone_stations_are_the_frames_of_the_4x4_chain():
    """The compact stations (models.se3.Stations) are base Rz(roll) Tz(advance k / n), the
    start of the bend times arc_transforms(kappa, s), and the tip face's frames, as 4x4
    products give them; picking a station's rotation gives its frame's."""
    from larynx_sim.models.endoscope.endoscope_kinematics import arc_transforms, roll_advance

    design = EndoscopeDesign()
    base = roll_advance(0.4, 0.01) @ arc_transforms(3.0, 0.02)
    kin = EndoscopeKinematics(base, design)
    q = np.array([[30.0, 0.3, 12 * MM, 0, 0, 0], [-20.0, -1.0, 3 * MM, 0, 0, 0]])
    stations = kin.backbone(q, 0.7e-3)
    frames = stations.frames()
    n_adv = int(np.ceil(design.max_advance / 0.7e-3 - 1e-9))
    n_bend = int(np.ceil(design.bending_length / 0.7e-3 - 1e-9))
    for i in range(2):
        start = base @ roll_advance(q[i, 1], q[i, 2])
        np.testing.assert_allclose(frames[i, 3], base @ roll_advance(q[i, 1], q[i, 2] * 3 / n_adv), atol=1e-14)
        j = n_bend // 2
        np.testing.assert_allclose(frames[i, n_adv + j], start @ arc_transforms(q[i, 0], design.bending_length * j
                                                                              / n_bend), atol=1e-14)
        np.testing.assert_allclose(frames[i, -1, :3, 3], kin.tip(q[i:i + 1])[0, :3, 3], atol=1e-14)
    pick = stations.rotations(np.array([1, 0]), np.array([n_adv + 2, 5]))
    np.testing.assert_allclose(pick, [frames[1, n_adv + 2, :3, :3], frames[0, 5, :3, :3]], atol=0)
