"""The carriage that advances and rolls an instrument in the working channel.

Both instruments (steerable sheath, traditional fiber) hang from a root body with a
slide `advance` and a hinge `roll`, both along the channel axis z. Advance a [m] puts
the instrument's base frame a metres beyond the channel exit, so its tip protrudes
a + L, L being the instrument length from base frame to tip.

Servo tuning from the timestep (`servo_dynamics`, also used by models.endoscope.endoscope_spec):
a position servo of stiffness K on a joint of inertia M with damping c is the
oscillator M x'' + c x' + K x = K x_ref, of natural frequency w = sqrt(K / M) and
damping ratio zeta = c / (2 sqrt(K M)). K is physical (how far a load pushes the joint
off its setpoint: F / K). The inertia is chosen so that w dt = 1 / n, i.e. the servo's
time constant is n steps, M = K (n dt)^2, and c = 2 zeta K n dt; the armature is M less
the inertia the joint really moves. With the implicit integrator (models.mjcf_defaults)
the damping is implicit and the spring explicit, whose step is stable for w dt < 2:
n = 10 leaves a wide margin, and since w dt and zeta do not depend on dt, a smaller
(or larger) step keeps every servo as stable and settling in the same number of steps
(critically damped, zeta = 1: within 1 % of a step change in 6.6 n steps, no
overshoot). Halving dt divides the armature by 4 and the damping by 2.

The carriage moves the instrument itself, ~0.1 g (and, in roll, ~1e-11 kg m^2): far
below M (0.05 kg, 5e-6 kg m^2 at dt = 1 ms), so the armature is all of M.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import mujoco

from larynx_sim.models.errors import ParameterError

MIN_PROTRUSION = 3e-3  # protocol: the fiber advance starts at 3 mm minus the sheath length
MAX_ADVANCE = 20e-3
MAX_ROLL = 2.0 * math.pi  # +-360 deg (slip ring: unlimited turns; the protocol samples one turn each way)
DEFAULT_TIMESTEP = 1e-3  # [s], models.scene.TIMESTEP

# Servo stiffnesses: a 0.1 N push along the channel moves the carriage 0.2 mm, a
# 1e-3 N m twist turns it 1.1 deg.
ADVANCE_STIFFNESS = 500.0  # [N/m]
ROLL_STIFFNESS = 0.05  # [N m/rad]
SERVO_STEPS = 10.0  # n: every servo's time constant 1 / w in physics steps
SERVO_DAMPING_RATIO = 1.0  # zeta: critical damping, no overshoot


@dataclass(frozen=True)
class ServoDynamics:
    """Joint armature [kg or kg m^2] and damping [N s/m or N m s/rad] of a position servo."""

    armature: float
    damping: float


def servo_dynamics(stiffness: float, timestep: float, steps: float = SERVO_STEPS,
                   damping_ratio: float = SERVO_DAMPING_RATIO, moved_inertia: float = 0.0) -> ServoDynamics:
    """Armature and damping that give a servo of `stiffness` K [N/m or N m/rad] the time
    constant `steps` n x `timestep` dt [s] and the damping ratio zeta (module docstring):
    M = K (n dt)^2, armature = M - moved_inertia (at least 0), damping = 2 zeta K n dt."""
    for name, value in (("stiffness", stiffness), ("timestep", timestep), ("steps", steps),
                        ("damping_ratio", damping_ratio)):
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(f"servo {name} = {value!r} is not allowed: must be finite and > 0")
    tau = steps * timestep  # [s], 1 / w
    return ServoDynamics(armature=max(0.0, stiffness * tau**2 - moved_inertia),
                         damping=2.0 * damping_ratio * stiffness * tau)


@dataclass(frozen=True)
class InstrumentMount:
    """Ranges of the carriage joints: advance [m] and roll [rad]; the physics timestep
    [s] its servos are tuned for (the scene's)."""

    min_advance: float
    max_advance: float = MAX_ADVANCE
    max_roll: float = MAX_ROLL
    timestep: float = DEFAULT_TIMESTEP

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_advance) and math.isfinite(self.max_advance)
                and self.min_advance < self.max_advance):
            raise ParameterError(f"instrument advance range [{self.min_advance * 1e3:g}, "
                                 f"{self.max_advance * 1e3:g}] mm is not allowed: must be increasing")
        if not (math.isfinite(self.timestep) and self.timestep > 0.0):
            raise ParameterError(f"carriage timestep {self.timestep!r} s is not allowed: must be finite and > 0")

    @classmethod
    def for_length(cls, length: float, timestep: float = DEFAULT_TIMESTEP) -> InstrumentMount:
        """The protocol's range for an instrument of `length` [m]: from 3 mm - length to 20 mm."""
        return cls(min_advance=MIN_PROTRUSION - length, timestep=timestep)

    @property
    def advance_servo(self) -> ServoDynamics:
        """Armature [kg] and damping [N s/m] of the advance slide (module docstring)."""
        return servo_dynamics(ADVANCE_STIFFNESS, self.timestep)

    @property
    def roll_servo(self) -> ServoDynamics:
        """Armature [kg m^2] and damping [N m s/rad] of the roll hinge (module docstring)."""
        return servo_dynamics(ROLL_STIFFNESS, self.timestep)


def add_carriage_joints(body: mujoco.MjsBody, mount: InstrumentMount) -> None:
    """Add the `advance` slide and `roll` hinge (both about z) to the instrument's root body."""
    advance, roll = mount.advance_servo, mount.roll_servo
    body.add_joint(name="advance", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                   range=[mount.min_advance, mount.max_advance], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                   damping=[advance.damping, 0, 0], armature=advance.armature)
    body.add_joint(name="roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   range=[-mount.max_roll, mount.max_roll], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                   damping=[roll.damping, 0, 0], armature=roll.armature)


def add_carriage_actuators(spec: mujoco.MjSpec, mount: InstrumentMount) -> None:
    """Position servos `advance` [m] and `roll` [rad] on the carriage joints."""
    for name, kp, ctrl in (("advance", ADVANCE_STIFFNESS, [mount.min_advance, mount.max_advance]),
                           ("roll", ROLL_STIFFNESS, [-mount.max_roll, mount.max_roll])):
        act = spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=name)
        act.set_to_position(kp=kp)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = ctrl
