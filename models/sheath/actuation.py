"""The actuation unit on the endoscope handle: three motors and their transmissions.

Paper, section III-B (facts.md, "Actuation unit"): three 6 V brushed DC micro-motors
(Pololu) in a 45 mm x 165 mm housing drive the sheath through an Asahi ACT ONE spring
coil.
- Translation: the motor turns a nut on a fixed lead screw, 1.60 mm of advance per
  motor turn; the guide rails stop the carriage after 17.0 mm of travel.
- Rotation: motor : spring-coil collet = 7 : 4, i.e. 7 motor turns give 4 collet
  (sheath) turns, collet turns = 4/7 motor turns. A slip ring allows unlimited turns.
- Bending: the tendon winds on a bobbin on the motor shaft, dl = 2 pi r_bobbin turns.

Not in the paper, so parameters with stated assumptions: the bobbin radius (2.0 mm, a
bobbin a few millimetres across on a micro-motor shaft) and each motor's no-load
output speed (2.0 turns/s = 120 rpm, typical of a high-reduction 6 V micro gearmotor).
The no-load speed is the upper bound of the joint rates.

The bending motor's pull (`tendon_force_limit`, the tendon servo's force limit in the
scene, models.sheath.sheath_spec): stall torque / bobbin radius. Assumption for the stall
torque: a Pololu 100:1 Micro Metal Gearmotor LP 6V, whose 130 rpm no-load speed is the
one closest to the 120 rpm above; its datasheet gives an extrapolated stall torque of
7.4 kg mm = 0.0726 N m, so 36.3 N on the 2 mm bobbin: about 8x the 4.6 N that closes
every notch of the paper's design in free space.

Joints here are the unit's own: tendon displacement dl [m] (pulled from rest), carriage
advance [m] from its proximal stop, sheath roll [rad]. Positive motor turns pull the
tendon, advance the carriage and roll the sheath positively (the spur pair reverses
the sense; the motor's wiring takes that up). The scene's fiber advance counts from the
channel exit instead; the two differ by where the unit sits on the scope.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import math

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import SheathDesign
from larynx_sim.models.sheath.kinematics import SheathKinematics

LEAD = 1.60e-3  # [m per motor turn], paper III-B
TRAVEL = 17.0e-3  # [m] carriage travel, paper III-B
GEAR_RATIO = 7.0 / 4.0  # motor turns per collet turn (7 : 4), paper III-B
BOBBIN_RADIUS = 2.0e-3  # [m] assumption: not given in the paper
NO_LOAD_SPEED = 2.0  # [turns/s] assumption: not given in the paper
BENDING_STALL_TORQUE = 7.4e-3 * 9.80665  # [N m] assumption: 7.4 kg mm (module docstring)

# Relative slack on the limits, so that a limit printed and parsed back is accepted.
_TOLERANCE = 1e-9


@dataclass(frozen=True)
class MotorTurns:
    """Shaft turns of the three motors from their zero [turns]."""

    translation: float
    rotation: float
    bending: float


@dataclass(frozen=True)
class UnitJoints:
    """Joint values of the unit: tendon displacement [m], carriage advance [m], roll [rad]."""

    tendon: float
    advance: float
    roll: float


@dataclass(frozen=True)
class JointRates:
    """Largest joint speeds the motors allow: tendon [m/s], advance [m/s], roll [rad/s]."""

    tendon: float
    advance: float
    roll: float


def _finite(name: str, value) -> float:
    """`value` as a float, or a ParameterError if it is not a finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} is not allowed: must be a finite number")
    return float(value)


def _within(name: str, value: float, upper: float, unit: str, factor: float, why: str) -> float:
    """`value` clipped into [0, upper] when it is within the slack, else a ParameterError.
    `factor` converts SI to the shown `unit`."""
    if not -_TOLERANCE * upper <= value <= upper * (1.0 + _TOLERANCE):
        raise ParameterError(f"{name} = {value * factor:.6g} {unit} is not allowed: must be in "
                             f"[0, {upper * factor:.6g}] {unit} ({why})")
    return min(max(value, 0.0), upper)


# Field -> (unit shown in messages, factor from SI, allowed range in SI). The ranges are
# what a bench actuation unit of this kind can be (a lead screw of 0.1-20 mm per turn, a
# bobbin of 0.1-50 mm radius, ...): outside them the turns, speeds and times it gives
# overflow or mean nothing.
_SHOWN = {"lead": ("mm per turn", 1e3, (0.1e-3, 20e-3)), "travel": ("mm", 1e3, (1e-3, 1.0)),
          "gear_ratio": ("motor turns per collet turn", 1.0, (0.01, 1000.0)),
          "bobbin_radius": ("mm", 1e3, (0.1e-3, 50e-3)), "translation_speed": ("turns/s", 1.0, (0.01, 1000.0)),
          "rotation_speed": ("turns/s", 1.0, (0.01, 1000.0)), "bending_speed": ("turns/s", 1.0, (0.01, 1000.0)),
          "bending_stall_torque": ("N m", 1.0, (1e-4, 10.0))}


@dataclass(frozen=True)
class ActuationUnit:
    """The unit driving one sheath design; SI inside.

    lead: carriage advance per translation-motor turn [m].
    travel: carriage travel between the mechanical stops [m].
    gear_ratio: rotation-motor turns per collet turn [-] (7/4).
    bobbin_radius: tendon bobbin radius [m] (assumption, 2.0 mm).
    translation_speed, rotation_speed, bending_speed: no-load motor speeds [turns/s]
        (assumption, 2.0 each).
    bending_stall_torque: stall torque of the bending motor [N m] (assumption, 0.0726).
    sheath: the design whose full closure bounds the tendon.
    """

    lead: float = LEAD
    travel: float = TRAVEL
    gear_ratio: float = GEAR_RATIO
    bobbin_radius: float = BOBBIN_RADIUS
    translation_speed: float = NO_LOAD_SPEED
    rotation_speed: float = NO_LOAD_SPEED
    bending_speed: float = NO_LOAD_SPEED
    bending_stall_torque: float = BENDING_STALL_TORQUE
    sheath: SheathDesign = field(default_factory=SheathDesign)

    def __post_init__(self) -> None:
        for name, (unit, factor, (low, high)) in _SHOWN.items():
            value = _finite(f"actuation {name}", getattr(self, name))
            if not low <= value <= high:
                raise ParameterError(f"actuation {name} = {value * factor:g} {unit} is not allowed: must be in "
                                     f"[{low * factor:g}, {high * factor:g}] {unit}")

    @cached_property
    def tendon_travel(self) -> float:
        """Largest tendon displacement [m]: full closure of every notch of `sheath`."""
        return SheathKinematics(self.sheath).tendon_full_closure

    def check_joints(self, tendon: float, advance: float, roll: float) -> UnitJoints:
        """The joints as floats within the mechanical limits, else a ParameterError."""
        tendon = _within("tendon displacement", _finite("tendon displacement", tendon), self.tendon_travel,
                         "mm", 1e3, "0 to full closure of every notch")
        advance = _within("advance", _finite("advance", advance), self.travel, "mm", 1e3,
                          "the carriage's travel between its stops")
        return UnitJoints(tendon=tendon, advance=advance, roll=_finite("roll", roll))

    def motor_turns(self, dl: float, advance: float, roll: float) -> MotorTurns:
        """Motor turns for tendon displacement dl [m], carriage advance [m], roll [rad]."""
        joints = self.check_joints(dl, advance, roll)
        return MotorTurns(translation=joints.advance / self.lead,
                          rotation=joints.roll / (2.0 * math.pi) * self.gear_ratio,
                          bending=joints.tendon / self._tendon_per_turn)

    def joints_from_turns(self, translation: float, rotation: float, bending: float) -> UnitJoints:
        """Joints for motor turns [turns]; turns past a mechanical limit are refused."""
        translation = _within("translation motor turns", _finite("translation motor turns", translation),
                              self.travel / self.lead, "turns", 1.0,
                              f"{self.travel * 1e3:g} mm of travel at {self.lead * 1e3:g} mm per turn")
        bending = _within("bending motor turns", _finite("bending motor turns", bending),
                          self.tendon_travel / self._tendon_per_turn, "turns", 1.0,
                          f"full closure, {self.tendon_travel * 1e3:.4f} mm of tendon on a "
                          f"{self.bobbin_radius * 1e3:g} mm bobbin")
        rotation = _finite("rotation motor turns", rotation)
        return self.check_joints(tendon=bending * self._tendon_per_turn, advance=translation * self.lead,
                                 roll=rotation / self.gear_ratio * 2.0 * math.pi)

    @property
    def tendon_force_limit(self) -> float:
        """Largest tendon tension the bending motor can pull [N]: stall torque / bobbin radius."""
        return self.bending_stall_torque / self.bobbin_radius

    @property
    def _tendon_per_turn(self) -> float:
        """Tendon wound per bending-motor turn, 2 pi r [m]."""
        return 2.0 * math.pi * self.bobbin_radius

    def joint_rates(self) -> JointRates:
        """Joint speed limits that the no-load motor speeds give."""
        return JointRates(tendon=self._tendon_per_turn * self.bending_speed,
                          advance=self.lead * self.translation_speed,
                          roll=2.0 * math.pi * self.rotation_speed / self.gear_ratio)
