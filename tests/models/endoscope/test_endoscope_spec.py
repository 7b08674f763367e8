import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.endoscope.endoscope_spec import (
    ADVANCE_STIFFNESS,
    CURVATURE_GAIN,
    SEGMENT_MASS,
    SHAFT_MASS,
    EndoscopeDesign,
    build_endoscope_spec,
    servo_gains,
)
from larynx_sim.models.errors import ParameterError

DESIGN = EndoscopeDesign()


@pytest.fixture(scope="module")
def scope():
    model = build_endoscope_spec(DESIGN).compile()
    return model, mujoco.MjData(model)


def _tip_and_camera(model, data, curvature):
    data.qpos[:] = 0.0
    data.qpos[2:] = curvature * DESIGN.segment_length
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    np.testing.assert_allclose(data.site("camera").xpos, data.cam_xpos[0], atol=1e-12)
    return data.site("channel_exit").xpos.copy(), data.site("camera").xpos.copy(), data.cam_xmat[0].reshape(3, 3)


def test_straight_scope_tip_face_and_offsets(scope):
    model, data = scope
    channel, camera, cam_mat = _tip_and_camera(model, data, 0.0)
    # The lab's scope: 25.71 + 11.43 mm from the base, camera at -y, channel at +y.
    np.testing.assert_allclose(channel, [0, 1.25e-3, 37.14e-3], atol=1e-12)
    np.testing.assert_allclose(camera, [0, -1.25e-3, 37.14e-3], atol=1e-12)
    np.testing.assert_allclose(-cam_mat[:, 2], [0, 0, 1], atol=1e-12)  # looks along the tip axis
    assert model.cam_fovy[0] == pytest.approx(85.0)


def test_hinge_chain_approximates_constant_curvature(scope):
    """At kappa = 1/25 mm the bending section is an arc of radius 25 mm; the tip
    axis turns by kappa L and the tip face lies where the arc and straight tip end."""
    model, data = scope
    kappa = DESIGN.max_curvature
    theta = kappa * DESIGN.bending_length
    _, camera, cam_mat = _tip_and_camera(model, data, kappa)
    axis = -cam_mat[:, 2]
    np.testing.assert_allclose(axis, [math.sin(theta), 0, math.cos(theta)], atol=1e-12)
    arc_end = np.array([(1 - math.cos(theta)) / kappa, 0, math.sin(theta) / kappa])
    face_centre = arc_end + DESIGN.tip_length * axis
    centre_from_camera = camera + DESIGN.camera_offset * np.array([0, 1, 0])  # the bend keeps y
    assert np.linalg.norm(centre_from_camera - face_centre) < 0.05e-3  # chord error of 10 hinges


def test_bending_hinges_are_coupled_in_physics(scope):
    model, _ = scope
    data = mujoco.MjData(model)
    data.ctrl[:] = [0.005, 0.3, 30.0]
    for _ in range(2000):
        mujoco.mj_step(model, data)
    hinges = data.qpos[2:]
    np.testing.assert_allclose(hinges, hinges.mean(), atol=2e-3)
    assert hinges.mean() / DESIGN.segment_length == pytest.approx(30.0, rel=0.05)
    assert all(w.number == 0 for w in data.warning)


def test_ranges_follow_the_protocol(scope):
    model, _ = scope
    np.testing.assert_allclose(model.joint("advance").range, [0, 0.02])
    np.testing.assert_allclose(model.joint("roll").range, [-math.radians(100), math.radians(100)])
    np.testing.assert_allclose(model.joint("bend_01_hinge").range, np.array([-1, 1]) * 40 * DESIGN.segment_length)


def test_bad_design_is_refused():
    with pytest.raises(ParameterError, match="endoscope.bending_length"):
        EndoscopeDesign(bending_length=float("nan"))


def test_servo_gains_follow_the_timestep():
    coarse, fine = servo_gains(DESIGN, 1e-3), servo_gains(DESIGN, 0.5e-3)
    for name in ("advance", "roll", "curvature"):
        assert fine[name].damping == pytest.approx(coarse[name].damping / 2.0)
    for name in ("roll", "curvature"):
        assert fine[name].armature == pytest.approx(coarse[name].armature / 4.0)
    moved = SHAFT_MASS + DESIGN.n_segments * SEGMENT_MASS  # the advance's inertia counts the scope's mass
    assert fine["advance"].armature + moved == pytest.approx((coarse["advance"].armature + moved) / 4.0)
    assert coarse["advance"].armature + moved == pytest.approx(ADVANCE_STIFFNESS * (10 * 1e-3) ** 2)
    # The bending mode: N hinges share the servo's K = kp g^2 at w dt = 1/10, critically damped.
    gear = DESIGN.n_segments / DESIGN.bending_length
    mode_inertia, mode_damping = (DESIGN.n_segments * getattr(coarse["curvature"], f)
                                  for f in ("armature", "damping"))
    k = CURVATURE_GAIN * gear**2
    assert math.sqrt(k / mode_inertia) * 1e-3 == pytest.approx(0.1)
    assert mode_damping / (2.0 * math.sqrt(k * mode_inertia)) == pytest.approx(1.0)
    model = build_endoscope_spec(DESIGN, 0.5e-3).compile()
    assert model.dof_armature[model.joint("bend_05_hinge").dofadr[0]] == pytest.approx(fine["curvature"].armature)
    assert model.eq_solref[0, 0] == pytest.approx(2 * 0.5e-3)  # the couplings: as stiff as the step allows


@pytest.mark.parametrize("timestep", [2e-3, 1e-3, 0.5e-3])
def test_every_servo_settles_in_the_same_number_of_steps_at_any_timestep(timestep):
    model = build_endoscope_spec(DESIGN, timestep).compile()
    data = mujoco.MjData(model)
    target = np.array([0.3, 0.005, 30.0])  # roll [rad], advance [m], curvature [1/m]
    data.ctrl[:] = target[[1, 0, 2]]  # actuators: advance, roll, curvature
    errors = []
    for _ in range(120):
        mujoco.mj_step(model, data)
        reached = np.array([data.qpos[0], data.qpos[1], data.qpos[2:].mean() / DESIGN.segment_length])
        errors.append(np.abs(reached / target - 1.0))
    last_off = int(np.nonzero(np.max(errors, axis=1) > 0.01)[0].max()) + 1
    assert 55 <= last_off <= 75  # critically damped, w dt = 1/10: 1 % after about 66 steps
    np.testing.assert_allclose(data.qpos[2:], data.qpos[2:].mean(), atol=1e-6)  # coupled hinges
    assert all(w.number == 0 for w in data.warning)
