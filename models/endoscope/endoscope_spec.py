"""The flexible laryngoscope (Pentax VNL-1570STK): design values and MjSpec builder.

Values from the lab framework (facts.md). The bending section is a chain of hinges
about the local y axis, coupled by equality constraints so all share one curvature
kappa [1/m]: each hinge turns kappa L / N, which follows the constant-curvature arc of
models.endoscope.endoscope_kinematics within 0.05 mm. Frames: `base` sits `base_offset` behind
the anatomy's entry point, z along the scope axis (models.scene); the scope bends
toward +x; with the lab's bending plane ("across") the camera sits at -y and the
working channel at +y on the tip face. Names carry no prefix; the scene attaches this
spec with the prefix `endoscope/`.

Servos (`servo_gains`): advance, roll and curvature are position servos whose armature
and damping follow from the timestep as the carriage's do (models.endoscope.instrument_mount,
`servo_dynamics`): effective inertia M = K (n dt)^2 for the servo stiffness K, damping
2 zeta K n dt, so w dt = 1 / n and zeta are the same at any step (n = 10, zeta = 1). The
advance moves the scope's mass (SHAFT_MASS + n_segments SEGMENT_MASS = 0.04 kg), so
its armature is M less that (M = 0.2 kg at dt = 1 ms). In roll the scope turns about its
own axis (m r^2 / 2 ~ 1.5e-7 kg m^2, the instrument ~1e-10) and in bending the chain
distal to each hinge weighs grams within 40 mm (< 1e-5 kg m^2): both far below M (2e-4
and 0.015 kg m^2), so their armature is all of M. The curvature servo drives the first
hinge through gear g = N / L (its length is the curvature); the equality couplings
move all N hinges as one mode of angle theta, on which the servo's stiffness is
K = kp g^2 and the hinges' armatures and dampings add up, so each hinge gets 1 / N of
the mode's. The couplings themselves are as stiff as the step allows (solref time
constant 2 dt, critically damped), so the hinges follow the first one within the
servo's settle, again in a number of steps that does not depend on dt: every servo
comes within 1 % of a step change in about 66 steps.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import mujoco

from larynx_sim.models.endoscope.instrument_mount import ServoDynamics, servo_dynamics
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.mjcf_defaults import ENDOSCOPE_BIT, add_default_classes, new_spec, split_span

SCOPE_RGBA = [0.12, 0.12, 0.14, 1.0]
SHAFT_MASS = 0.02  # [kg] of the shaft's collision pieces (the part that moves in the model)
SEGMENT_MASS = 0.002  # [kg] per bending segment
# Servo stiffnesses (the hand and the scope's wires hold it): a 0.1 N push moves the
# advance 0.05 mm, 1e-3 N m turns the roll 0.03 deg; the curvature servo's torque per
# unit curvature error on the first hinge per unit gear [N m^3] (K = kp g^2, about
# 150 N m/rad for the lab's scope).
ADVANCE_STIFFNESS = 2000.0  # [N/m]
ROLL_STIFFNESS = 2.0  # [N m/rad]
CURVATURE_GAIN = 1e-3  # [N m^3]
COUPLING_STEPS = 2.0  # time constant of the hinge couplings in steps: as stiff as MuJoCo allows


BENDING_PLANES = ("across", "along")  # relative to the line from the camera to the channel


@dataclass(frozen=True)
class EndoscopeDesign:
    """Pentax VNL-1570STK as the lab framework models it (facts.md). Lengths [m], angles [rad].

    bending_length, tip_length: the constant-curvature bending section and the straight
        tip after it (the lab's kinematics: 25.71 and 11.43 mm).
    base_offset: how far behind the anatomy's entry point the base sits on the entry
        axis (the lab's 41.6 mm = 13.4 + 28.2, the lengths of its other script; so at
        zero advance the tip face is base_offset - bending_length - tip_length = 4.46 mm
        behind the entry point).
    bending_plane: "across" (the lab's: the scope bends in its x-z plane, the camera sits
        at -y and the channel at +y on the tip face) or "along" (camera at -x, channel
        at +x, in the bending plane).
    camera_near, camera_far: the camera's useful range (3-50 mm). The paper protocol
        applies no near limit (the lab's test); the strict one does.
    """

    outer_diameter: float = 5.38e-3
    channel_diameter: float = 2.0e-3
    channel_offset: float = 1.25e-3
    camera_offset: float = 1.25e-3
    camera_fov: float = math.radians(85.0)
    camera_near: float = 3e-3
    camera_far: float = 50e-3
    bending_length: float = 25.71e-3
    tip_length: float = 11.43e-3
    base_offset: float = 41.6e-3
    bending_plane: str = "across"
    max_curvature: float = 1.0 / 25e-3  # min bend radius 25 mm
    max_roll: float = math.radians(100.0)
    max_advance: float = 20e-3
    n_segments: int = 10

    def __post_init__(self) -> None:
        for name in ("outer_diameter", "channel_diameter", "bending_length", "tip_length",
                     "max_curvature", "max_roll", "max_advance", "camera_fov", "base_offset"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"endoscope.{name} = {value!r} is not allowed: must be finite and > 0")
        if not 1 <= self.n_segments <= 50:
            raise ParameterError(f"endoscope.n_segments = {self.n_segments} is not allowed: must be 1-50")
        if not 0.0 <= self.camera_near < self.camera_far:
            raise ParameterError("endoscope.camera_near must be >= 0 and < camera_far")
        if self.bending_plane not in BENDING_PLANES:
            raise ParameterError(f"endoscope.bending_plane = {self.bending_plane!r} is not allowed: "
                                 f"one of {', '.join(BENDING_PLANES)}")

    @property
    def radius(self) -> float:
        return self.outer_diameter / 2.0

    @property
    def segment_length(self) -> float:
        """Length of one bending segment [m]."""
        return self.bending_length / self.n_segments

    @property
    def tip_face(self) -> float:
        """z of the tip face in the last bending body's frame [m]."""
        return self.segment_length / 2.0 + self.tip_length

    @property
    def camera_position_on_tip_face(self) -> tuple[float, float, float]:
        """Camera centre in the tip-face frame [m]."""
        if self.bending_plane == "across":
            return (0.0, -self.camera_offset, 0.0)
        return (-self.camera_offset, 0.0, 0.0)

    @property
    def channel_position_on_tip_face(self) -> tuple[float, float, float]:
        """Working-channel centre in the tip-face frame [m]."""
        if self.bending_plane == "across":
            return (0.0, self.channel_offset, 0.0)
        return (self.channel_offset, 0.0, 0.0)


SHAFT_VISUAL_LENGTH = 40e-3  # [m] of scope drawn behind the bending section
SHAFT_PIECE = 1e-3  # [m] collision pieces of the shaft; those behind the base are not checked


def segment_name(index: int) -> str:
    """`bend_01` for index 0."""
    return f"bend_{index + 1:02d}"


def servo_gains(design: EndoscopeDesign, timestep: float) -> dict[str, ServoDynamics]:
    """Joint armature and damping of each servo (advance, roll, curvature) for `timestep`
    [s] (module docstring); the curvature's are per bending hinge."""
    gear = design.n_segments / design.bending_length
    bend = servo_dynamics(CURVATURE_GAIN * gear**2, timestep)
    return {"advance": servo_dynamics(ADVANCE_STIFFNESS, timestep,
                                      moved_inertia=SHAFT_MASS + design.n_segments * SEGMENT_MASS),
            "roll": servo_dynamics(ROLL_STIFFNESS, timestep),
            "curvature": ServoDynamics(armature=bend.armature / design.n_segments,
                                       damping=bend.damping / design.n_segments)}


def build_endoscope_spec(design: EndoscopeDesign = EndoscopeDesign(), timestep: float = 1e-3) -> mujoco.MjSpec:
    """The scope: `base` (where the lab framework puts it), `shaft` (joints `roll`,
    `advance`: the straight section from the base), `bend_NN` bodies with coupled
    hinges, the `camera` at the tip face and the `channel_exit` site where an
    instrument attaches (z along the channel). Collision geoms (group 3) touch tissue
    hulls, never the instrument; the shaft's collision pieces reach `max_advance` back
    from the bending section, so that at every advance they cover the scope from the
    base on (sim.scene.configuration ignores the pieces behind the base)."""
    spec = new_spec("endoscope", timestep)
    classes = add_default_classes(spec)
    classes.collision.geom.contype, classes.collision.geom.conaffinity = ENDOSCOPE_BIT, 0
    r, seg, n = design.radius, design.segment_length, design.n_segments
    hinge_range = [-design.max_curvature * seg, design.max_curvature * seg]
    gains = servo_gains(design, timestep)

    base = spec.worldbody.add_body(name="base")
    # The physician's hand and the airway carry the scope: no sag under its own weight.
    shaft = base.add_body(name="shaft", gravcomp=1.0)
    shaft.add_joint(name="roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                    range=[-design.max_roll, design.max_roll], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    damping=[gains["roll"].damping, 0, 0], armature=gains["roll"].armature)
    shaft.add_joint(name="advance", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                    range=[0.0, design.max_advance], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    damping=[gains["advance"].damping, 0, 0], armature=gains["advance"].armature)
    shaft.add_geom(default=classes.visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[r, SHAFT_VISUAL_LENGTH / 2, 0], pos=[0, 0, -SHAFT_VISUAL_LENGTH / 2], rgba=SCOPE_RGBA)
    pieces = split_span(-design.max_advance, 0.0, SHAFT_PIECE)
    for piece, (z0, z1) in enumerate(pieces):
        shaft.add_geom(name=f"shaft_collision_{piece:02d}", default=classes.collision,
                       type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, (z1 - z0) / 2, 0], pos=[0, 0, (z0 + z1) / 2],
                       mass=SHAFT_MASS / len(pieces))

    parent, offset = shaft, seg / 2.0
    for i in range(n):
        body = parent.add_body(name=segment_name(i), pos=[0, 0, offset], gravcomp=1.0)
        body.add_joint(name=f"{segment_name(i)}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                       range=hinge_range, limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       damping=[gains["curvature"].damping, 0, 0], armature=gains["curvature"].armature)
        z1 = design.tip_face if i == n - 1 else seg / 2.0
        for cls in (classes.visual, classes.collision):
            body.add_geom(default=cls, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, (z1 + seg / 2) / 2, 0],
                          pos=[0, 0, (z1 - seg / 2) / 2], rgba=SCOPE_RGBA if cls is classes.visual else None,
                          mass=SEGMENT_MASS if cls is classes.collision else None)
        if i > 0:
            coupling = spec.add_equality(name=f"{segment_name(i)}_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                                         name1=f"{segment_name(i)}_hinge", name2=f"{segment_name(0)}_hinge",
                                         data=[0, 1] + [0] * 10)
            coupling.solref = [COUPLING_STEPS * timestep, 1.0]
        parent, offset = body, seg

    tip = parent
    fovy = math.degrees(design.camera_fov)
    cx, cy, _ = design.camera_position_on_tip_face
    hx, hy, _ = design.channel_position_on_tip_face
    # MuJoCo cameras look along their -z: x kept, y flipped, so the view is along +z.
    tip.add_camera(name="camera", pos=[cx, cy, design.tip_face], xyaxes=[1, 0, 0, 0, -1, 0], fovy=fovy)
    tip.add_site(name="camera", pos=[cx, cy, design.tip_face], size=[0.3e-3, 0, 0], group=4)
    tip.add_site(name="tip_face", pos=[0, 0, design.tip_face], size=[0.3e-3, 0, 0], group=4)
    tip.add_site(name="channel_exit", pos=[hx, hy, design.tip_face], size=[design.channel_diameter / 2, 0, 0],
                 group=4)

    _add_actuators(spec, design)
    return spec


def _add_actuators(spec: mujoco.MjSpec, design: EndoscopeDesign) -> None:
    """Position servos: advance [m], roll [rad], curvature [1/m] (on the first hinge,
    gear N / L so that the actuator length is the curvature)."""
    gear = design.n_segments / design.bending_length
    for name, target, kp, ctrl, g in (
        ("advance", "advance", ADVANCE_STIFFNESS, [0.0, design.max_advance], 1.0),
        ("roll", "roll", ROLL_STIFFNESS, [-design.max_roll, design.max_roll], 1.0),
        ("curvature", f"{segment_name(0)}_hinge", CURVATURE_GAIN, [-design.max_curvature, design.max_curvature],
         gear),
    ):
        act = spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=target)
        act.set_to_position(kp=kp)
        act.gear = [g, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = ctrl
