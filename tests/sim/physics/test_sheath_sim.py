import math

import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design, SheathDesign
from larynx_sim.models.sheath.sheath_spec import joint_stiffness
from larynx_sim.sim.physics.sheath_sim import SPEED_TOLERANCE, SheathSimulator

DESIGNS = {
    "paper": Design(),
    "six_notches": Design(sheath=SheathDesign(n_notches=6, notch_height=0.25e-3, notch_spacing=1.0e-3)),
    "precurved": Design(sheath=SheathDesign(precurvature=math.radians(10))),
}


@pytest.fixture(scope="module", params=sorted(DESIGNS))
def simulator(request):
    return SheathSimulator(DESIGNS[request.param])


def test_static_equilibrium_agrees_with_swaney_over_the_whole_range(simulator):
    kin = simulator.kinematics
    for dl in np.linspace(0.0, kin.tendon_full_closure, 12):
        result = simulator.settle(float(dl))
        assert math.degrees(abs(result.bend_angle - kin.bending_angle(dl))) <= 1.0
        assert np.linalg.norm(result.tip_pose[:3, 3] - kin.tip_transform(dl)[:3, 3]) <= 0.10e-3
        tip_axis = result.tip_pose[:3, 2]
        assert math.atan2(tip_axis[0], tip_axis[2]) == pytest.approx(result.bend_angle, abs=1e-9)


def test_settle_reaches_rest_speed_quickly_and_shares_the_tendon(simulator):
    simulator.reset()
    result = simulator.settle(0.6 * simulator.kinematics.tendon_full_closure)
    assert np.max(np.abs(simulator.data.qvel)) < SPEED_TOLERANCE
    assert result.steps <= 100
    # Equal notches share equally; gravity on the milligram segments shifts the distal
    # notches by a few 1e-4 of their angle.
    np.testing.assert_allclose(result.notch_angles, result.notch_angles[0], rtol=2e-3)


def test_tendon_tension_balances_the_notch_springs(simulator):
    """Statics: tension x moment arm = stiffness x deflection from rest, per notch."""
    kin = simulator.kinematics
    result = simulator.settle(0.5 * kin.tendon_full_closure)
    k = joint_stiffness(simulator.design)
    deflection = result.notch_angles[0] - kin.rest_notch_angle
    assert result.tendon_tension == pytest.approx(k * deflection / kin.moment_arm, rel=0.02)
    assert result.tendon_tension > 0


def test_release_returns_to_rest(simulator):
    simulator.settle(simulator.kinematics.tendon_full_closure)
    result = simulator.settle(0.0)
    assert result.bend_angle == pytest.approx(simulator.design.sheath.precurvature, abs=1e-4)


def test_command_past_full_closure_is_refused():
    sim = SheathSimulator(Design())
    with pytest.raises(ParameterError, match="must be in"):
        sim.settle(2.0e-3)
