"""MjSpec builder of the notched sheath with its fiber.

One body per notch (`notch_01` ... `notch_NN`), each holding the distal half of its
notch, the uncut segment after it and the proximal half of the next notch. The hinge
(`notch_01_hinge`, axis y) sits at mid-notch on the neutral axis x = -ybar, where the
spine keeps its length. A spatial tendon (`tendon`) runs through sites at the inner
radius on the cut side (x = +ri) across every notch gap to the end cap; a position
servo (`tendon` actuator) commands its displacement dl [m] = ctrl. Joint ranges are
the notch closure +-theta_max, stiffness E I / h from the notch spine, pre-curvature
through the springs' reference angles.

Quasi-static tuning: the sheath weighs milligrams, so its real inertia is
negligible. Each joint gets armature k (n dt)^2 and damping 2 k n dt (k its stiffness,
n = `SheathModelOptions.hinge_steps`), and the tendon gets armature kp dt^2 and servo
damping 2 kp dt. With the implicit integrator and n = 1 every mode settles by a factor
~0.58 per step, whatever the design, so static equilibrium takes tens of steps (the
standalone sheath of sim.physics.sheath_sim). The statics do not depend on n.

In a scene (models.scene) the sheath touches tissue and is driven by sim.physics.controller
at the motors' rates, so two options change:
- `hinge_steps` n = 10 (`IN_SCENE_HINGE_STEPS`): the hinges get 100x the armature,
  so a contact sees a link of 24 g at the tip instead of 0.4 g (body_invweight0). MuJoCo
  scales a contact's stiffness by that mass, and a preloaded link that loses its
  contact for one step moves 1 / (n^2 + 2 n) of the way to its free equilibrium in
  that step: a third at n = 1 (1 mm and more into the hulls), 1/120 at n = 10. The
  notches follow the controller's setpoint with a 10 ms time constant, well inside
  its 68 ms ramp to full closure; the statics and the standalone settle are unchanged.
- `tendon_force_limit`: the servo's force is clipped to what the bending motor can
  pull (models.sheath.actuation.ActuationUnit.tendon_force_limit, 36.3 N), so a tip pressed
  on the wall is pushed with a bounded force instead of kp times a growing error.
The servo's damping is in the actuator (kv), so the clip bounds the tendon's whole
tension; sim.physics.controller adds the setpoint's speed times kv / kp to ctrl, so a tendon
moving at the commanded speed needs no extra force (without it, moving at the motor's
25 mm/s would take 500 N of damping and the clipped servo would crawl).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from larynx_sim.models.endoscope.instrument_mount import InstrumentMount, add_carriage_actuators, add_carriage_joints
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.mjcf_defaults import add_default_classes, new_spec, set_instrument_contacts, split_span
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics

# Servo stiffness on tendon length [N/m]. Tendon tension is a few newtons, so the
# servo's static error (tension / kp) stays below a micrometre.
TENDON_SERVO_STIFFNESS = 1e7
IN_SCENE_HINGE_STEPS = 10.0  # hinge time constant in steps for the sheath in a scene (module docstring)

_SITE_RADIUS = 0.04e-3

NITINOL_RGBA = [0.72, 0.72, 0.76, 1.0]
CAP_RGBA = [0.85, 0.85, 0.88, 1.0]
FIBER_RGBA = [0.95, 0.55, 0.1, 1.0]


@dataclass(frozen=True)
class SheathModelOptions:
    """Build options that are not design: timestep [s] the damping is tuned for,
    length of straight tube proximal to the first notch [m], the carriage that
    advances and rolls the sheath in the channel (None: base welded in place), the
    hinges' time constant in steps (1: quasi-static, see the module docstring) and the
    tendon servo's force limit [N] (None: unlimited)."""

    timestep: float = 1e-3
    base_length: float = 5e-3
    mount: InstrumentMount | None = None
    hinge_steps: float = 1.0
    tendon_force_limit: float | None = None


def in_channel_name(index: int) -> str:
    """Name of the equality that holds notch `index` straight inside the channel."""
    return f"{notch_name(index)}_in_channel"


def notch_name(index: int) -> str:
    """`notch_01` for index 0: zero-padded, 1-based."""
    return f"notch_{index + 1:02d}"


def _spine_box(design: Design) -> tuple[float, float, float]:
    """Centre x [m] and half-sizes (x, y) [m] of a box standing in for the notch spine."""
    ro = design.sheath.outer_radius
    edge = ro - design.sheath.notch_width
    half_width = ro if edge >= 0.0 else float(np.sqrt(ro**2 - edge**2))
    return (-ro + edge) / 2.0, (edge + ro) / 2.0, half_width


def _add_tube(classes, body, name: str, z0: float, z1: float, radius: float, rgba) -> None:
    body.add_geom(name=name, default=classes.visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[radius, (z1 - z0) / 2.0, 0.0], pos=[0.0, 0.0, (z0 + z1) / 2.0], rgba=rgba)


def _add_spine(classes, body, name: str, z0: float, z1: float, design: Design) -> None:
    cx, hx, hy = _spine_box(design)
    body.add_geom(name=name, default=classes.visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[hx, hy, (z1 - z0) / 2.0], pos=[cx, 0.0, (z0 + z1) / 2.0], rgba=NITINOL_RGBA)


# Smallest principal inertia of a collision piece [kg m^2]: MuJoCo refuses links under
# mjMINVAL (1e-15). The sheath is quasi-static, so a lighter piece (a thin tube of a light
# material) gets the mass that reaches this floor; the paper's pieces have 4e-13 and more.
MIN_PIECE_INERTIA = 1e-13


def _add_segment_collision(classes, body, name: str, z0: float, z1: float, design: Design, mass: float) -> None:
    radius = design.sheath.outer_radius
    mass = max(mass, 2.0 * MIN_PIECE_INERTIA / radius**2)  # axial inertia m r^2 / 2 of the cylinder
    body.add_geom(name=name, default=classes.collision, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[radius, (z1 - z0) / 2.0, 0.0],
                  pos=[0.0, 0.0, (z0 + z1) / 2.0], mass=mass)


def _segment_mass(design: Design, tube_length: float, spine_length: float) -> float:
    s = design.sheath
    tube_area = np.pi * (s.outer_radius**2 - s.inner_radius**2)
    return s.density * (tube_area * tube_length + s.section.area * spine_length)


def joint_stiffness(design: Design) -> float:
    """Bending stiffness of one notch, E I / h [N m/rad]."""
    s = design.sheath
    return s.youngs_modulus * s.section.second_moment / s.notch_height


def build_sheath_spec(design: Design, options: SheathModelOptions = SheathModelOptions()) -> mujoco.MjSpec:
    """A standalone spec: `sheath_base` welded at the world origin, axis +z, bending
    toward +x; the `fiber_tip` site at the laser exit, its z axis along the beam."""
    s = design.sheath
    kin = SheathKinematics(s)
    h, u, n, dt = s.notch_height, s.notch_spacing, s.n_notches, options.timestep
    ri, fiber_r = s.inner_radius, design.fiber.cladding_diameter / 2.0
    k = joint_stiffness(design)
    tau = options.hinge_steps * dt  # [s] hinge time constant

    spec = new_spec("notched_sheath", dt)
    classes = add_default_classes(spec)
    set_instrument_contacts(classes.collision, dt)
    spec.default.site.size = [_SITE_RADIUS, 0.0, 0.0]  # MuJoCo's 5 mm default would hide the sheath
    spec.default.site.group = 4

    base = spec.worldbody.add_body(name="sheath_base")
    if options.mount is not None:
        add_carriage_joints(base, dataclasses.replace(options.mount, timestep=dt))
    _add_tube(classes, base, "sheath_base_tube", -options.base_length, 0.0, s.outer_radius, NITINOL_RGBA)
    _add_spine(classes, base, "sheath_base_spine", 0.0, h / 2.0, design)
    _add_tube(classes, base, "sheath_base_fiber", -options.base_length, h / 2.0, fiber_r, FIBER_RGBA)
    pieces = split_span(-options.base_length, h / 2.0)
    for piece, (z0, z1) in enumerate(pieces):
        _add_segment_collision(classes, base, f"sheath_base_collision_{piece:02d}", z0, z1, design,
                               _segment_mass(design, options.base_length, h / 2.0) / len(pieces))
    base.add_site(name="tendon_base", pos=[ri, 0.0, -options.base_length])

    parent, z_parent_edge = base, 0.0  # z of the next notch's proximal edge in the parent
    for i in range(n):
        name = notch_name(i)
        last = i == n - 1
        parent.add_site(name=f"{name}_tendon_in", pos=[ri, 0.0, z_parent_edge])
        body = parent.add_body(name=name, pos=[0.0, 0.0, z_parent_edge + h / 2.0])
        body.add_joint(
            name=f"{name}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0],
            pos=[-kin.neutral_axis, 0.0, 0.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            range=[-kin.notch_closure_angle, kin.notch_closure_angle],
            stiffness=[k, 0.0, 0.0], springref=kin.rest_notch_angle,
            damping=[2.0 * k * tau, 0.0, 0.0], armature=k * tau * tau, solref_limit=[2.0 * dt, 1.0],
        )
        body.add_site(name=f"{name}_tendon_out", pos=[ri, 0.0, h / 2.0])
        end_uncut = h / 2.0 + u
        _add_spine(classes, body, f"{name}_spine_distal", 0.0, h / 2.0, design)
        _add_tube(classes, body, f"{name}_tube", h / 2.0, end_uncut, s.outer_radius, NITINOL_RGBA)
        if last:
            z_end = end_uncut + s.end_cap_length
            if s.end_cap_length > 0.0:
                _add_tube(classes, body, "end_cap", end_uncut, z_end, s.outer_radius, CAP_RGBA)
            body.add_site(name="tendon_anchor", pos=[ri, 0.0, end_uncut])
            body.add_site(name="fiber_tip", pos=[0.0, 0.0, z_end], size=[fiber_r, 0, 0],
                          rgba=[1.0, 0.1, 0.1, 1.0], group=2)
            mass = _segment_mass(design, u + s.end_cap_length, h / 2.0)
        else:
            z_end = end_uncut + h / 2.0
            _add_spine(classes, body, f"{name}_spine_proximal", end_uncut, z_end, design)
            mass = _segment_mass(design, u, h)
        _add_tube(classes, body, f"{name}_fiber", 0.0, z_end, fiber_r, FIBER_RGBA)
        _add_segment_collision(classes, body, f"{name}_collision", 0.0, z_end, design, mass)
        parent, z_parent_edge = body, end_uncut

    tendon = spec.add_tendon(name="tendon", armature=TENDON_SERVO_STIFFNESS * dt * dt,
                             width=0.05e-3, rgba=[0.1, 0.1, 0.1, 1.0])
    tendon.wrap_site("tendon_base")
    for i in range(n):
        tendon.wrap_site(f"{notch_name(i)}_tendon_in")
        tendon.wrap_site(f"{notch_name(i)}_tendon_out")
    tendon.wrap_site("tendon_anchor")

    carriage = 0 if options.mount is None else 2
    rest_length = _rest_tendon_length(spec, kin.rest_notch_angle, carriage)
    _add_tendon_servo(spec, rest_length, kin.tendon_full_closure, dt, options.tendon_force_limit)
    if options.mount is not None:
        add_carriage_actuators(spec, options.mount)
        # The working channel holds the notches still inside it straight: one joint
        # equality per notch, off here; sim.physics.controller switches it on while inside.
        for i in range(n):
            held = spec.add_equality(name=in_channel_name(i), type=mujoco.mjtEq.mjEQ_JOINT,
                                     name1=f"{notch_name(i)}_hinge", data=[0.0] * 12, active=False)
            held.solref = [2.0 * dt, 1.0]  # as stiff as the step allows: the tendon pulls hard
            held.solimp = [0.99, 0.999, 0.001, 0.5, 2.0]
    spec.add_key(name="home", qpos=[0.0] * carriage + [kin.rest_notch_angle] * n,
                 ctrl=[0.0] * (1 + carriage))
    return spec


def _rest_tendon_length(spec: mujoco.MjSpec, rest_angle: float, first_notch_qpos: int) -> float:
    """Tendon length [m] with every notch at its rest angle (measured by MuJoCo)."""
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[first_notch_qpos:] = rest_angle
    mujoco.mj_fwdPosition(model, data)
    return float(data.ten_length[0])


def _add_tendon_servo(spec: mujoco.MjSpec, rest_length: float, full_closure: float, timestep: float,
                      force_limit: float | None = None) -> None:
    """Position servo whose ctrl is the tendon displacement dl [m] from rest, with
    damping kv = 2 kp dt [N s/m] and, given `force_limit` [N], its force clipped to it.

    Actuator length is -L (gear -1) and its force kp (ctrl - x) - kv dx/dt, with x =
    L_rest - L the displacement, acts in the shortening direction, so at rest x = ctrl. The force may push
    as well as pull (symmetric limit): a servo that can only pull would lose its
    implicit damping at every zero crossing, and in free space the tendon is under
    tension at every equilibrium.
    """
    kp = TENDON_SERVO_STIFFNESS
    act = spec.add_actuator(name="tendon", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="tendon")
    act.gear = [-1.0, 0, 0, 0, 0, 0]
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    gain = np.zeros(len(act.gainprm))
    gain[0] = kp
    bias = np.zeros(len(act.biasprm))
    bias[:3] = [-kp * rest_length, -kp, -2.0 * kp * timestep]
    act.gainprm, act.biasprm = gain, bias
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [0.0, full_closure]
    if force_limit is not None:
        if not (np.isfinite(force_limit) and force_limit > 0.0):
            raise ParameterError(f"tendon force limit {force_limit!r} N is not allowed: must be finite and > 0")
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-force_limit, force_limit]
