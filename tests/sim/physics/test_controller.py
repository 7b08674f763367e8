import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.models.sheath.design import Design, SheathDesign
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import notch_name
from larynx_sim.sim.physics.controller import (
    ENDOSCOPE_RATES,
    Controller,
    bend_limited_displacement,
    calibrated_description,
    max_rates,
    mean_bend_radius,
)
from larynx_sim.sim.scene.builder import SceneDescription, build

# Taller notches closer together: closed, the sheath would bend the fiber to 3.4 mm.
TIGHT = Design(sheath=SheathDesign(n_notches=8, notch_height=0.25e-3, notch_spacing=0.8e-3))
FREE_ROLL = math.pi  # with the sheath all out (FREE_ADVANCE), bending where phantom-1 leaves room
FREE_ADVANCE = 0.0  # every notch past the channel exit
PAPER_ARM = SheathKinematics(SheathDesign()).moment_arm  # m of tendon per rad
# Measured-looking calibration: 70 % of the nominal slope, 10 deg pre-curvature.
CALIBRATION = TendonCalibration(slope=0.7 / PAPER_ARM, intercept=math.radians(10.0))


@pytest.fixture(scope="module")
def scene(phantom_scenes):
    return phantom_scenes["steerable"]


def bend_angle(built, data) -> float:
    """Sum of the notch hinge angles [rad]."""
    model = built.model
    n = built.description.design.sheath.n_notches
    return float(sum(data.qpos[model.jnt_qposadr[model.joint(f"instrument/{notch_name(i)}_hinge").id]]
                     for i in range(n)))


def settle(built, controller, q, steps=5000):  # the fiber advances 13 mm from the start at 3.2 mm/s
    data = built.new_data()
    controller.set_target(q)
    controller.step(data, steps)
    assert controller.at_target
    return data


def instrument_contacts(built, data) -> int:
    model = built.model
    mine = [model.body(model.geom_bodyid[g]).name.startswith("instrument/") for g in range(model.ngeom)]
    return sum(1 for i in range(data.ncon) if mine[data.contact[i].geom[0]] or mine[data.contact[i].geom[1]])


def test_mean_bend_radius_at_closure_is_the_sheath_minimum():
    kin = SheathKinematics(SheathDesign())
    assert mean_bend_radius(kin, kin.tendon_full_closure) == pytest.approx(kin.min_bend_radius, rel=1e-12)
    assert mean_bend_radius(kin, 0.0) == math.inf
    assert mean_bend_radius(kin, 0.5e-3) > mean_bend_radius(kin, 1.0e-3) > kin.min_bend_radius


def test_bend_limit_is_inactive_for_the_paper_design():
    full = SheathKinematics(SheathDesign()).tendon_full_closure
    assert bend_limited_displacement(Design()) == full  # 6.85 mm closed > 6 mm fiber limit


def test_bend_limit_of_a_tight_design_sits_at_the_fiber_radius():
    kin = SheathKinematics(TIGHT.sheath)
    limit = bend_limited_displacement(TIGHT)
    assert kin.min_bend_radius < 3.5e-3 and limit < 0.6 * kin.tendon_full_closure
    assert mean_bend_radius(kin, limit) == pytest.approx(6.0e-3, rel=1e-9)
    assert mean_bend_radius(kin, limit * 1.01) < 6.0e-3


def test_rates_come_from_the_motors_and_the_stated_endoscope_assumption(scene):
    unit = ActuationUnit().joint_rates()
    rates = Controller(scene).rates
    assert rates == pytest.approx([*ENDOSCOPE_RATES, unit.tendon, unit.roll, unit.advance])
    assert max_rates(ActuationUnit(bending_speed=1.0))[3] == pytest.approx(unit.tendon / 2)


def test_rate_limits_hold_at_every_step(scene):
    controller = Controller(scene)
    data = scene.new_data()
    box = controller.box
    target = np.array([30.0, math.radians(60), 15e-3, 1.5e-3, math.radians(-200), 10e-3])
    controller.set_target(target)
    reach = controller.rates * controller.dt
    ids = [scene.model.actuator(name).id for name in ("endoscope/curvature", "endoscope/roll", "endoscope/advance",
                                                     "instrument/tendon", "instrument/roll", "instrument/advance")]
    lead = np.zeros(6)
    lead[3] = controller.tendon_lead  # the tendon's ctrl leads its setpoint by kv / kp x its speed
    previous_setpoint, previous_ctrl = controller.setpoint.copy(), data.ctrl[ids].copy()
    expected_steps = int(np.ceil(np.max(np.abs(target - previous_setpoint) / reach)))
    for _ in range(expected_steps - 1):
        controller.update(data)
        assert np.all(np.abs(controller.setpoint - previous_setpoint) <= reach * (1 + 1e-9))
        ctrl = data.ctrl[ids] - lead * (controller.setpoint - previous_setpoint) / controller.dt
        assert np.all(np.abs(ctrl - previous_ctrl) <= reach * (1 + 1e-9))
        previous_setpoint, previous_ctrl = controller.setpoint.copy(), ctrl
        mujoco.mj_step(scene.model, data)
    assert not controller.at_target  # the slowest joint (fiber advance, 3.2 mm/s) is still on its way
    controller.step(data, 1)
    assert controller.at_target
    assert np.all(box.lower <= controller.setpoint) and np.all(controller.setpoint <= box.upper)
    assert expected_steps == math.ceil((10e-3 - controller.start[5]) / 3.2e-3 / controller.dt)


def test_targets_outside_the_box_are_refused(scene):
    controller = Controller(scene)
    q = controller.start.copy()
    q[2] = 25e-3
    with pytest.raises(ParameterError, match=r"endoscope_advance = 25 mm is not allowed: must be in \[0, 20\] mm"):
        controller.set_target(q)


def test_nominal_tendon_follows_the_swaney_model(scene):
    controller = Controller(scene)
    q = controller.start.copy()
    q[3], q[4], q[5] = 1.0e-3, FREE_ROLL, FREE_ADVANCE
    data = settle(scene, controller, q)
    assert instrument_contacts(scene, data) == 0
    assert math.degrees(bend_angle(scene, data)) == pytest.approx(math.degrees(1.0e-3 / PAPER_ARM), abs=0.5)


def test_bend_limit_clamp_is_active_for_a_tight_design(phantom_scenes):
    built = build(SceneDescription(anatomy="phantom-1", instrument="steerable", design=TIGHT))
    controller = Controller(built)
    limit = bend_limited_displacement(TIGHT)
    assert controller.tendon_limit == pytest.approx(limit)
    q = controller.start.copy()
    q[3], q[4], q[5] = controller.box.upper[3], FREE_ROLL, FREE_ADVANCE  # ask for full closure
    controller.set_target(q)
    assert controller.target[3] == pytest.approx(limit)
    data = built.new_data()
    tendon = built.model.actuator("instrument/tendon").id
    for _ in range(1250):
        controller.step(data, 4)
        assert data.ctrl[tendon] <= limit * (1 + 1e-12)
    assert instrument_contacts(built, data) == 0
    kin = SheathKinematics(TIGHT.sheath)
    angle = bend_angle(built, data)
    assert math.degrees(angle) == pytest.approx(math.degrees(kin.bending_angle(limit)), abs=1.0)
    assert angle < kin.bending_angle(kin.tendon_full_closure) - math.radians(20)


def test_calibration_needs_the_calibrated_scene(scene, phantom_scenes):
    with pytest.raises(ParameterError, match="calibrated_description"):
        Controller(scene, CALIBRATION)
    with pytest.raises(ParameterError, match="steerable fiber only"):
        Controller(phantom_scenes["traditional"], CALIBRATION)
    assert calibrated_description(scene.description, None) is scene.description
    assert calibrated_description(scene.description, CALIBRATION).design.sheath.precurvature == pytest.approx(
        CALIBRATION.intercept)


def test_calibration_sets_the_settled_bend_angle(phantom_scenes):
    built = build(calibrated_description(SceneDescription(anatomy="phantom-1", instrument="steerable"), CALIBRATION))
    controller = Controller(built, CALIBRATION)
    q = controller.start.copy()
    q[4], q[5] = FREE_ROLL, FREE_ADVANCE
    angles = {}
    for dl in (0.0, 0.5e-3, 1.0e-3):
        q[3] = dl
        data = settle(built, controller, q)
        assert instrument_contacts(built, data) == 0
        angles[dl] = math.degrees(bend_angle(built, data))
    assert angles[0.0] == pytest.approx(10.0, abs=0.3)  # pre-curvature at zero command
    slope_deg_per_mm = (angles[1.0e-3] - angles[0.5e-3]) / 0.5
    assert slope_deg_per_mm == pytest.approx(math.degrees(CALIBRATION.slope) * 1e-3, rel=0.03)
    assert angles[1.0e-3] == pytest.approx(math.degrees(CALIBRATION.angle(1.0e-3)), abs=1.0)
    assert angles[1.0e-3] < math.degrees(1.0e-3 / PAPER_ARM) - 5.0  # nominal: 62.6 deg
    # the commanded range reaches the calibrated closure: 1.713 mm / 0.7
    assert controller.box.upper[3] == pytest.approx(
        SheathKinematics(built.description.design.sheath).tendon_full_closure / 0.7, rel=1e-9)


def test_notches_inside_the_channel_stay_straight(scene):
    """Fiber pulled back 10 mm: notches 1-7 are behind the channel exit and held by their
    equalities, so the tendon closes only the three outside (about 10.7 deg each)."""
    data = scene.new_data()
    mujoco.mj_resetDataKeyframe(scene.model, data, scene.model.key("start").id)
    controller = Controller(scene)
    q = controller.start.copy()
    q[3], q[5] = 0.5e-3, -10e-3
    controller.reset()
    controller.set_target(q)
    controller.step(data, 4000)
    angles = np.array([data.qpos[scene.model.jnt_qposadr[scene.model.joint(f"instrument/{notch_name(i)}_hinge").id]]
                       for i in range(10)])
    assert np.all(np.abs(np.degrees(angles[:7])) < 0.2)
    assert np.all(np.degrees(angles[7:]) > 9.5)
    assert data.eq_active[controller.held_equalities].tolist() == [1] * 7 + [0] * 3
