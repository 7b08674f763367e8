"""Physics that keeps the instrument out of the wall (issue 12, item 4): the contact
parameters from the timestep, the tendon's force limit from the bending motor, and a
small version of `bench --only physics` (sim.bench.suite.physics_contact_sweep)."""

import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.mjcf_defaults import (
    CONTACT_MARGIN,
    CONTACT_SOLIMP,
    INSTRUMENT_CONTACT_PRIORITY,
    NOSLIP_ITERATIONS,
    contact_solref,
)
from larynx_sim.models.scene import TIMESTEP
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.sim.bench.suite import physics_contact_sweep
from larynx_sim.sim.physics.controller import Controller
from larynx_sim.sim.physics.sheath_sim import SheathSimulator


def _geoms(model, prefix):
    return [i for i in range(model.ngeom) if model.geom(i).name.startswith(prefix) and model.geom_contype[i]]


def test_the_tendon_pulls_at_most_the_bending_motors_stall_force(phantom_scenes):
    unit = ActuationUnit()
    assert unit.tendon_force_limit == pytest.approx(7.4e-3 * 9.80665 / 2e-3)  # 36.3 N: 7.4 kg mm on 2 mm
    assert ActuationUnit(bobbin_radius=4e-3).tendon_force_limit == pytest.approx(unit.tendon_force_limit / 2)
    model = phantom_scenes["steerable"].model
    tendon = model.actuator("instrument/tendon")
    assert tendon.forcelimited and list(tendon.forcerange) == pytest.approx([-36.3, 36.3], abs=0.05)


def test_a_stall_torque_outside_its_range_is_refused():
    with pytest.raises(ParameterError, match="bending_stall_torque = 0 N m is not allowed"):
        ActuationUnit(bending_stall_torque=0.0)


def test_contact_time_constant_is_two_timesteps():
    assert contact_solref(0.5e-3) == pytest.approx([1e-3, 1.0])
    assert contact_solref(TIMESTEP) == pytest.approx([2e-3, 1.0])


def test_instrument_contacts_follow_the_timestep(phantom_scenes):
    built = phantom_scenes["steerable"]
    model = built.model
    instrument, tissue = _geoms(model, "instrument/"), _geoms(model, "tissue/hull")
    assert instrument and tissue
    assert np.allclose(model.geom_solref[instrument], [2 * TIMESTEP, 1.0])
    assert np.all(model.geom_priority[instrument] == INSTRUMENT_CONTACT_PRIORITY)
    assert np.all(model.geom_priority[tissue] < INSTRUMENT_CONTACT_PRIORITY)
    assert np.allclose(model.geom_solimp[instrument], CONTACT_SOLIMP)
    # The margin and noslip are the scene's own (issue 24): the controller steps the scene's model.
    assert np.all(model.geom_margin[instrument] == CONTACT_MARGIN)
    assert model.opt.noslip_iterations == NOSLIP_ITERATIONS
    assert np.all(model.geom_margin[tissue] == 0.0)
    assert Controller(built).model is model
    fiber = phantom_scenes["traditional"].model  # the bare fiber gets the same contacts
    straight = _geoms(fiber, "instrument/")
    assert straight and np.allclose(fiber.geom_solref[straight], [2 * TIMESTEP, 1.0])
    assert np.all(fiber.geom_priority[straight] == INSTRUMENT_CONTACT_PRIORITY)


def test_a_small_physics_sweep_stays_out_of_the_wall(phantom_scenes):
    """100 random targets x 20 steps with the fiber started at zero advance (its tip
    then meets the wall within a few targets). Before issue 12 the same run went
    1.91 mm deep, 1,231 steps deeper than 0.2 mm."""
    built = phantom_scenes["steerable"]
    start = np.array(built.start_configuration, dtype=float)
    start[5] = 0.0
    sweep = physics_contact_sweep(built, targets=100, hold_steps=20, start=start)
    assert sweep.steps == 2000 and sweep.nans == 0 and sweep.warnings == 0
    assert sweep.touching >= 100  # the tip does lean on the wall
    assert sweep.deepest <= 0.2e-3 and sweep.over_0_2mm == 0


def test_the_tendon_follows_the_setpoint_at_the_motor_rate(phantom_scenes):
    """The force-limited servo does not crawl: with the fiber out of the channel, a ramp
    to half closure at the bending motor's rate keeps the tendon within 0.15 mm of the
    setpoint (a 36 N servo against the old 2e4 N s/m damping would fall 0.8 mm behind),
    and the sheath settles where the standalone quasi-static sheath does (same statics)."""
    built = phantom_scenes["steerable"]
    controller, data = Controller(built), built.new_data()
    q = controller.start.copy()
    q[5] = 0.0  # every notch beyond the channel exit
    built.configurator.apply(data, q)
    controller.reset(q)
    tendon = built.model.actuator("instrument/tendon").id
    controller.step(data, 5)
    rest = data.actuator_length[tendon]
    q[3] = 0.5 * controller.box.upper[3]
    controller.set_target(q)
    lags = []
    for _ in range(80):
        controller.step(data, 1)
        lags.append(controller.setpoint[3] - (data.actuator_length[tendon] - rest))
    assert max(np.abs(lags)) < 0.15e-3 and abs(lags[-1]) < 1e-6
    hinges = [built.model.joint(f"instrument/notch_{i + 1:02d}_hinge").qposadr[0] for i in range(10)]
    expected = SheathSimulator(built.description.design).settle(q[3]).bend_angle
    assert np.degrees(data.qpos[hinges].sum()) == pytest.approx(np.degrees(expected), abs=0.05)


def test_a_tip_pressed_on_the_wall_settles_without_creeping(phantom_scenes):
    """Tendon 0 -> 0.85 mm at fiber advance +5 mm on phantom-1: the tip bends onto the
    wall and must come to rest (within 0.05 mm of where it is 6 s later) within 0.3 s
    of the setpoint arriving (71 steps here; 3,013 with the stiff impedance of an
    earlier tuning, whose tip crept along the wall)."""
    import mujoco

    built = phantom_scenes["steerable"]
    controller, data = Controller(built), built.new_data()
    tip = mujoco.mj_name2id(built.model, mujoco.mjtObj.mjOBJ_SITE, "instrument/fiber_tip")
    target = controller.start.copy()
    target[5] = 5e-3
    controller.set_target(target)
    while not controller.at_target:
        controller.step(data, 1)
    controller.step(data, 3000)
    target[3] = 0.85e-3
    controller.set_target(target)
    tips, arrived = [], None
    while arrived is None or len(tips) < arrived + 6000:
        controller.step(data, 1)
        tips.append(data.site_xpos[tip].copy())
        if arrived is None and controller.at_target:
            arrived = len(tips)
    error = np.linalg.norm(np.array(tips) - tips[-1], axis=1)
    assert data.ncon > 0  # it does lean on the wall
    settled = int(np.nonzero(error > 0.05e-3)[0][-1]) + 1
    assert settled - arrived < 300, (settled, arrived)
