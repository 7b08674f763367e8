import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.endoscope.instrument_mount import (
    ADVANCE_STIFFNESS,
    ROLL_STIFFNESS,
    SERVO_DAMPING_RATIO,
    SERVO_STEPS,
    InstrumentMount,
    servo_dynamics,
)
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.traditional_fiber_spec import build_traditional_fiber_spec


def test_protocol_range_from_instrument_length():
    mount = InstrumentMount.for_length(16e-3)
    assert mount.min_advance == pytest.approx(3e-3 - 16e-3)
    assert mount.max_advance == pytest.approx(20e-3)


def test_empty_range_is_refused():
    with pytest.raises(ParameterError, match="must be increasing"):
        InstrumentMount(min_advance=0.03)
    with pytest.raises(ParameterError, match="timestep"):
        InstrumentMount(min_advance=0.0, timestep=float("nan"))


def test_servo_dynamics_follow_the_derivation():
    servo = servo_dynamics(500.0, 1e-3, steps=10.0, damping_ratio=1.0, moved_inertia=0.01)
    assert servo.armature == pytest.approx(500.0 * 0.01**2 - 0.01)  # M = K (n dt)^2, less what moves
    assert servo.damping == pytest.approx(2.0 * 500.0 * 0.01)  # 2 zeta K n dt
    assert servo_dynamics(1.0, 1e-3, moved_inertia=1.0).armature == 0.0  # heavier than M: no armature
    with pytest.raises(ParameterError, match="timestep"):
        servo_dynamics(1.0, 0.0)


def test_halving_the_step_quarters_the_armature_and_halves_the_damping():
    coarse, fine = InstrumentMount.for_length(16e-3, 1e-3), InstrumentMount.for_length(16e-3, 0.5e-3)
    for a, b in ((coarse.advance_servo, fine.advance_servo), (coarse.roll_servo, fine.roll_servo)):
        assert b.armature == pytest.approx(a.armature / 4.0) and b.damping == pytest.approx(a.damping / 2.0)
    # The stiffness does not depend on the step: w dt = 1 / n and zeta stay, at any dt.
    for servo, k in ((coarse.advance_servo, ADVANCE_STIFFNESS), (coarse.roll_servo, ROLL_STIFFNESS)):
        assert math.sqrt(k / servo.armature) * 1e-3 == pytest.approx(1.0 / SERVO_STEPS)
        assert servo.damping / (2.0 * math.sqrt(k * servo.armature)) == pytest.approx(SERVO_DAMPING_RATIO)


def _settle_steps(timestep: float, target: np.ndarray, steps: int = 200) -> tuple[int, np.ndarray]:
    """Steps until the carriage stays within 1 % of a step to `target` (advance, roll) and
    the largest overshoot past it, relative."""
    spec = build_traditional_fiber_spec(16e-3, InstrumentMount.for_length(16e-3, timestep))
    spec.option.timestep = timestep  # as the scene sets it (models.mjcf_defaults.new_spec)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    model = spec.compile()
    data = mujoco.MjData(model)
    data.ctrl[:] = target
    errors = []
    for _ in range(steps):
        mujoco.mj_step(model, data)
        errors.append((data.qpos - target) / target)
    errors = np.array(errors)
    return int(np.nonzero(np.abs(errors).max(axis=1) > 0.01)[0].max()) + 1, errors.max(axis=0)


@pytest.mark.parametrize("timestep", [2e-3, 1e-3, 0.5e-3, 0.25e-3])
def test_the_carriage_settles_in_the_same_number_of_steps_at_any_timestep(timestep):
    target = np.array([5e-3, 1.0])  # 5 mm from the channel exit, 57 deg
    steps, overshoot = _settle_steps(timestep, target)
    # Critically damped with w dt = 1 / 10: within 1 % after 6.6 time constants, no overshoot.
    assert 55 <= steps <= 70
    assert np.all(overshoot < 1e-3)
