import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.mjcf_defaults import INSTRUMENT_BIT, TISSUE_BIT
from larynx_sim.models.sheath.design import Design, SheathDesign
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import SheathModelOptions, build_sheath_spec, joint_stiffness


@pytest.fixture(scope="module")
def paper_model():
    return build_sheath_spec(Design()).compile()


def test_one_body_and_hinge_per_notch(paper_model, second_design):
    assert paper_model.njnt == 10 and paper_model.ntendon == 1 and paper_model.nu == 1
    assert [paper_model.joint(i).name for i in range(10)] == [f"notch_{i:02d}_hinge" for i in range(1, 11)]
    assert all(paper_model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    assert build_sheath_spec(second_design).compile().njnt == 6


def test_hinge_on_neutral_axis_with_closure_range_and_section_stiffness(paper_model):
    kin = SheathKinematics(SheathDesign())
    np.testing.assert_allclose(paper_model.jnt_pos[:, 0], -kin.neutral_axis)
    np.testing.assert_allclose(paper_model.jnt_range, [[-kin.notch_closure_angle, kin.notch_closure_angle]] * 10)
    s = SheathDesign()
    k = s.youngs_modulus * s.section.second_moment / s.notch_height
    assert joint_stiffness(Design()) == pytest.approx(k)
    assert k == pytest.approx(0.02276, rel=1e-3)  # E I / h with I = 1.081e-4 mm^4
    np.testing.assert_allclose(paper_model.jnt_stiffness, k)


def test_actuator_commands_displacement_up_to_full_closure(paper_model):
    kin = SheathKinematics(SheathDesign())
    np.testing.assert_allclose(paper_model.actuator_ctrlrange[0], [0.0, kin.tendon_full_closure])
    assert paper_model.actuator_trntype[0] == mujoco.mjtTrn.mjTRN_TENDON


def test_tendon_length_and_moment_arm_at_rest(paper_model):
    """Straight sheath: the tendon runs the full length; each notch's moment arm is ri + ybar,
    the Swaney relation dl = (ri + ybar) theta."""
    data = mujoco.MjData(paper_model)
    mujoco.mj_fwdPosition(paper_model, data)
    options = SheathModelOptions()
    assert data.ten_length[0] == pytest.approx(options.base_length + 10 * (0.19e-3 + 1.31e-3), rel=1e-12)
    arm = SheathKinematics(SheathDesign()).moment_arm
    eps = 1e-6
    for j in (0, 9):
        lengths = []
        for q in (eps, -eps):
            data.qpos[:] = 0.0
            data.qpos[j] = q
            mujoco.mj_fwdPosition(paper_model, data)
            lengths.append(data.ten_length[0])
        assert (lengths[0] - lengths[1]) / (2 * eps) == pytest.approx(-arm, rel=1e-6)
    assert data.actuator_force[0] == pytest.approx(0.0, abs=1e-9)  # servo idle at rest


def test_fiber_tip_site_at_laser_exit_along_beam(paper_model):
    data = mujoco.MjData(paper_model)
    mujoco.mj_fwdPosition(paper_model, data)
    tip = paper_model.site("fiber_tip").id
    np.testing.assert_allclose(data.site_xpos[tip], [0, 0, 10 * 1.5e-3 + 1.0e-3], atol=1e-12)
    np.testing.assert_allclose(data.site_xmat[tip].reshape(3, 3)[:, 2], [0, 0, 1])


def test_precurvature_sets_spring_reference_and_home_key():
    design = Design(sheath=SheathDesign(precurvature=math.radians(10)))
    model = build_sheath_spec(design).compile()
    np.testing.assert_allclose(model.qpos_spring, math.radians(1.0))
    np.testing.assert_allclose(model.key("home").qpos, math.radians(1.0))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    assert data.actuator_force[0] == pytest.approx(0.0, abs=1e-6)  # no pull at the pre-curved rest


def test_instrument_geoms_never_touch_each_other(paper_model):
    collision = paper_model.geom_group == 3
    assert collision.sum() == 10 + 3  # one per notch body, the 5 mm base tube in 2 mm pieces
    assert all(paper_model.geom_contype[collision] == INSTRUMENT_BIT)
    assert all(paper_model.geom_conaffinity[collision] == TISSUE_BIT)
    assert not (paper_model.geom_contype[~collision] | paper_model.geom_conaffinity[~collision]).any()
    data = mujoco.MjData(paper_model)
    data.qpos[:] = paper_model.jnt_range[:, 1]  # fully bent
    mujoco.mj_forward(paper_model, data)
    assert data.ncon == 0


@pytest.mark.parametrize("hold_steps", [1, 50])
def test_two_seconds_of_random_commands_stay_finite_and_warning_free(paper_model, hold_steps):
    data = mujoco.MjData(paper_model)
    rng = np.random.default_rng(1)
    top = paper_model.actuator_ctrlrange[0, 1]
    steps = int(round(2.0 / paper_model.opt.timestep))
    for i in range(steps):
        if i % hold_steps == 0:
            data.ctrl[0] = rng.uniform(0.0, top)
        mujoco.mj_step(paper_model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert all(w.number == 0 for w in data.warning)
    assert np.all(data.qpos <= paper_model.jnt_range[:, 1] + 1e-3)


@pytest.mark.parametrize("corner", [
    {"outer_diameter": 0.5e-3, "inner_diameter": 0.25e-3, "notch_width": 0.475e-3, "notch_height": 0.02e-3,
     "notch_spacing": 0.05e-3, "n_notches": 100, "density": 1000.0, "youngs_modulus": 10e9},
    {"outer_diameter": 0.5e-3, "inner_diameter": 0.45e-3, "notch_width": 0.01e-3, "notch_height": 1e-3,
     "notch_spacing": 10e-3, "n_notches": 1, "density": 1000.0, "youngs_modulus": 1000e9},
    {"outer_diameter": 1.99e-3, "inner_diameter": 0.25e-3, "notch_width": 1.9e-3, "notch_height": 0.02e-3,
     "notch_spacing": 0.05e-3, "n_notches": 1, "density": 25000.0, "youngs_modulus": 10e9, "end_cap_length": 0.0},
])
def test_designs_at_the_edges_of_their_ranges_compile_and_settle(corner):
    """Issue 24: every design in range compiles in MuJoCo (a light piece gets the inertia
    floor) and settles; before, a light thin tube failed with mjMINVAL."""
    from larynx_sim.models.sheath.design import FiberDesign
    from larynx_sim.sim.physics.sheath_sim import SheathSimulator

    sheath = SheathDesign(**corner)
    design = Design(sheath=sheath, fiber=FiberDesign(core_diameter=0.02e-3, cladding_diameter=0.05e-3))
    equilibrium = SheathSimulator(design).settle(0.5 * SheathKinematics(sheath).tendon_full_closure)
    assert 0.0 < equilibrium.bend_angle < SheathKinematics(sheath).phi_max


def test_the_inertia_floor_leaves_the_paper_design_alone():
    from larynx_sim.models.sheath.sheath_spec import MIN_PIECE_INERTIA

    model = build_sheath_spec(Design()).compile()
    assert model.body_inertia[1:].min() > MIN_PIECE_INERTIA  # the floor never applies to it
