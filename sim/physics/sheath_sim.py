"""Quasi-static simulation of the sheath alone in MuJoCo.

`SheathSimulator.settle(dl)` commands a tendon displacement dl [m] and steps the
physics (implicit integrator, see models.sheath.sheath_spec for the damping that makes this
fast) until every joint speed is below `SPEED_TOLERANCE` [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from larynx_sim.models.errors import PhysicsError
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import SheathModelOptions, build_sheath_spec

SPEED_TOLERANCE = 1e-6  # rad/s
MAX_SETTLE_STEPS = 5000
_STEPS_PER_CHECK = 5


class SettleError(PhysicsError):
    """The sheath did not reach static equilibrium."""


@dataclass(frozen=True)
class SettleResult:
    """Static equilibrium of the sheath.

    notch_angles: per-notch hinge angles [rad]; bend_angle: their sum [rad];
    tip_pose: 4x4 pose of `fiber_tip` in the sheath base frame {b} [m];
    tendon_tension: actuator force [N]; steps: physics steps taken.
    """

    notch_angles: np.ndarray
    bend_angle: float
    tip_pose: np.ndarray
    tendon_tension: float
    steps: int


def site_pose(data: mujoco.MjData, site_id: int) -> np.ndarray:
    """World pose of a site as a 4x4 matrix [m]."""
    pose = np.eye(4)
    pose[:3, :3] = data.site_xmat[site_id].reshape(3, 3)
    pose[:3, 3] = data.site_xpos[site_id]
    return pose


class SheathSimulator:
    """The sheath model of one design with its data, ready to settle."""

    def __init__(self, design: Design, options: SheathModelOptions = SheathModelOptions()):
        self.design = design
        self.kinematics = SheathKinematics(design.sheath)
        self.model = build_sheath_spec(design, options).compile()
        self.data = mujoco.MjData(self.model)
        self._tip = self.model.site("fiber_tip").id
        self._base = self.model.body("sheath_base").id
        self._actuator = self.model.actuator("tendon").id
        self.reset()

    def reset(self) -> None:
        """Back to the `home` keyframe: pre-curved rest, no tendon displacement."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        mujoco.mj_forward(self.model, self.data)

    def settle(self, displacement: float, max_steps: int = MAX_SETTLE_STEPS) -> SettleResult:
        """Command tendon displacement [m] (0..full closure) and step to equilibrium."""
        displacement = self.kinematics.check_displacement(displacement)
        model, data = self.model, self.data
        data.ctrl[self._actuator] = displacement
        steps = 0
        while True:
            mujoco.mj_step(model, data, nstep=_STEPS_PER_CHECK)
            steps += _STEPS_PER_CHECK
            if np.max(np.abs(data.qvel)) < SPEED_TOLERANCE:
                break
            if steps >= max_steps or not np.all(np.isfinite(data.qpos)):
                raise SettleError(
                    f"sheath did not settle within {steps} steps at dl = {displacement * 1e3:.4f} mm "
                    f"(max joint speed {np.max(np.abs(data.qvel)):.3g} rad/s)"
                )
        mujoco.mj_fwdPosition(model, data)
        angles = data.qpos.copy()
        base = np.eye(4)
        base[:3, :3] = data.xmat[self._base].reshape(3, 3)
        base[:3, 3] = data.xpos[self._base]
        tip = np.linalg.solve(base, site_pose(data, self._tip))
        return SettleResult(notch_angles=angles, bend_angle=float(angles.sum()), tip_pose=tip,
                            tendon_tension=float(data.actuator_force[self._actuator]), steps=steps)
