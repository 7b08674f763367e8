"""The flexible laryngoscope (Pentax VNL-1570STK): design values and MjSpec builder.

Values from the lab code (facts.md). The bending section is a chain of hinges about
the local y axis, coupled by equality constraints so all share one curvature kappa
[1/m]: each hinge turns kappa L / N. Frames: `base` sits where the bending section
starts at zero advance, z along the scope axis; the scope bends toward +x, where the
working channel is; the camera sits on the opposite side (-x). Names carry no prefix;
the scene attaches this spec with the prefix `endoscope/`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import mujoco

from models.errors import ParameterError
from models.mjcf_defaults import COLLISION_GROUP, ENDOSCOPE_BIT, INSTRUMENT_BIT, add_default_classes, new_spec

SCOPE_RGBA = [0.12, 0.12, 0.14, 1.0]


@dataclass(frozen=True)
class EndoscopeDesign:
    """Pentax VNL-1570STK as the lab code models it. Lengths [m], angles [rad].

    The bending section and straight tip are the 28.2 mm / 13.4 mm variant of the lab
    code, the one the anatomies' entry poses were made with (41.6 mm from the base to
    the tip face); the other script has 25.71 mm / 11.43 mm.
    """

    outer_diameter: float = 5.38e-3
    channel_diameter: float = 2.0e-3
    channel_offset: float = 1.25e-3
    camera_offset: float = 1.25e-3
    camera_fov: float = math.radians(85.0)
    camera_near: float = 3e-3
    camera_far: float = 50e-3
    bending_length: float = 28.2e-3
    tip_length: float = 13.4e-3
    max_curvature: float = 1.0 / 25e-3  # min bend radius 25 mm
    max_roll: float = math.radians(100.0)
    max_advance: float = 20e-3
    n_segments: int = 10
    shaft_length: float = 30e-3  # modelled length behind the bending section

    def __post_init__(self) -> None:
        for name in ("outer_diameter", "channel_diameter", "bending_length", "tip_length",
                     "max_curvature", "max_roll", "max_advance", "shaft_length", "camera_fov"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"endoscope.{name} = {value!r} is not allowed: must be finite and > 0")
        if not 1 <= self.n_segments <= 50:
            raise ParameterError(f"endoscope.n_segments = {self.n_segments} is not allowed: must be 1-50")
        if not self.camera_near < self.camera_far:
            raise ParameterError("endoscope.camera_near must be < camera_far")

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


TIP_PROBE_RADIUS = 0.1e-3  # [m], small: a point test against the hulls


def segment_name(index: int) -> str:
    """`bend_01` for index 0."""
    return f"bend_{index + 1:02d}"


def build_endoscope_spec(design: EndoscopeDesign = EndoscopeDesign(), timestep: float = 1e-3) -> mujoco.MjSpec:
    """The scope: `shaft` (joints `advance`, `roll`), `bend_NN` bodies with coupled
    hinges, the `camera` at the tip face and the `channel_exit` site where an
    instrument attaches (z along the channel)."""
    spec = new_spec("endoscope", timestep)
    classes = add_default_classes(spec)
    classes.collision.geom.contype, classes.collision.geom.conaffinity = ENDOSCOPE_BIT, 0
    r, seg, n = design.radius, design.segment_length, design.n_segments
    hinge_range = [-design.max_curvature * seg, design.max_curvature * seg]

    base = spec.worldbody.add_body(name="base")
    # The physician's hand and the airway carry the scope: no sag under its own weight.
    shaft = base.add_body(name="shaft", gravcomp=1.0)
    shaft.add_joint(name="advance", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                    range=[0.0, design.max_advance], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    damping=[50.0, 0, 0], armature=1.0)
    shaft.add_joint(name="roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                    range=[-design.max_roll, design.max_roll], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    damping=[0.05, 0, 0], armature=1e-3)
    for cls in (classes.visual, classes.collision):
        shaft.add_geom(default=cls, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, design.shaft_length / 2, 0],
                       pos=[0, 0, -design.shaft_length / 2], rgba=SCOPE_RGBA if cls is classes.visual else None,
                       mass=0.02 if cls is classes.collision else None)

    parent, offset = shaft, seg / 2.0
    for i in range(n):
        body = parent.add_body(name=segment_name(i), pos=[0, 0, offset], gravcomp=1.0)
        body.add_joint(name=f"{segment_name(i)}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                       range=hinge_range, limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       damping=[0.01, 0, 0], armature=1e-4)
        z1 = design.tip_face if i == n - 1 else seg / 2.0
        for cls in (classes.visual, classes.collision):
            body.add_geom(default=cls, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, (z1 + seg / 2) / 2, 0],
                          pos=[0, 0, (z1 - seg / 2) / 2], rgba=SCOPE_RGBA if cls is classes.visual else None,
                          mass=0.002 if cls is classes.collision else None)
        if i > 0:
            spec.add_equality(name=f"{segment_name(i)}_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                              name1=f"{segment_name(i)}_hinge", name2=f"{segment_name(0)}_hinge",
                              data=[0, 1] + [0] * 10)
        parent, offset = body, seg

    tip = parent
    fovy = math.degrees(design.camera_fov)
    # MuJoCo cameras look along their -z: x kept, y flipped, so the view is along +z.
    tip.add_camera(name="camera", pos=[-design.camera_offset, 0, design.tip_face],
                   xyaxes=[1, 0, 0, 0, -1, 0], fovy=fovy)
    tip.add_site(name="camera", pos=[-design.camera_offset, 0, design.tip_face], size=[0.3e-3, 0, 0], group=4)
    tip.add_site(name="channel_exit", pos=[design.channel_offset, 0, design.tip_face],
                 size=[design.channel_diameter / 2, 0, 0], group=4)
    # Probes: the scope body is not checked against tissue, but its tip face (camera
    # lens, channel exit) must be in the air; these points touch tissue hulls only.
    for name, x in (("camera_probe", -design.camera_offset), ("channel_probe", design.channel_offset)):
        tip.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TIP_PROBE_RADIUS, 0, 0],
                     pos=[x, 0, design.tip_face - TIP_PROBE_RADIUS], contype=INSTRUMENT_BIT, conaffinity=0,
                     group=COLLISION_GROUP, density=0.0, rgba=[1, 0.5, 0, 0.6])

    _add_actuators(spec, design)
    return spec


def _add_actuators(spec: mujoco.MjSpec, design: EndoscopeDesign) -> None:
    """Position servos: advance [m], roll [rad], curvature [1/m] (on the first hinge,
    gear N / L so that the actuator length is the curvature)."""
    gear = design.n_segments / design.bending_length
    for name, target, kp, ctrl, g in (
        ("advance", "advance", 2000.0, [0.0, design.max_advance], 1.0),
        ("roll", "roll", 2.0, [-design.max_roll, design.max_roll], 1.0),
        ("curvature", f"{segment_name(0)}_hinge", 1e-3, [-design.max_curvature, design.max_curvature], gear),
    ):
        act = spec.add_actuator(name=name, trntype=mujoco.mjtTrn.mjTRN_JOINT, target=target)
        act.set_to_position(kp=kp)
        act.gear = [g, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = ctrl
