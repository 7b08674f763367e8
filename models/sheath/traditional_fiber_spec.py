"""MjSpec builder of the traditional fiber: a bare straight fiber (lab code OD 0.6 mm,
models.sheath.design.TraditionalFiberDesign) that advances and rolls through the working
channel and cannot bend. Its collision geoms get the instrument contact parameters
(models.mjcf_defaults.set_instrument_contacts) for the mount's timestep."""

from __future__ import annotations

import mujoco

from larynx_sim.models.endoscope.instrument_mount import InstrumentMount, add_carriage_actuators, add_carriage_joints
from larynx_sim.models.mjcf_defaults import add_default_classes, new_spec, set_instrument_contacts, split_span
from larynx_sim.models.sheath.design import TraditionalFiberDesign
from larynx_sim.models.sheath.sheath_spec import FIBER_RGBA

TRADITIONAL_FIBER_DIAMETER = TraditionalFiberDesign().diameter


def build_traditional_fiber_spec(length: float, mount: InstrumentMount, base_length: float = 25e-3,
                                 diameter: float = TRADITIONAL_FIBER_DIAMETER) -> mujoco.MjSpec:
    """Root body `fiber_base` on the carriage; the fiber runs from `base_length` [m]
    behind it to `fiber_tip` at `length` [m] ahead, z along the beam."""
    spec = new_spec("traditional_fiber")
    classes = add_default_classes(spec)
    set_instrument_contacts(classes.collision, mount.timestep)
    body = spec.worldbody.add_body(name="fiber_base")
    add_carriage_joints(body, mount)
    half, centre = (length + base_length) / 2.0, (length - base_length) / 2.0
    body.add_geom(name="fiber", default=classes.visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[diameter / 2, half, 0], pos=[0, 0, centre], rgba=FIBER_RGBA)
    pieces = split_span(-base_length, length)
    for piece, (z0, z1) in enumerate(pieces):
        body.add_geom(name=f"fiber_collision_{piece:02d}", default=classes.collision,
                      type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[diameter / 2, (z1 - z0) / 2, 0],
                      pos=[0, 0, (z0 + z1) / 2], mass=1e-4 / len(pieces))
    body.add_site(name="fiber_tip", pos=[0, 0, length], size=[diameter / 2, 0, 0], group=2,
                  rgba=[1.0, 0.1, 0.1, 1.0])
    add_carriage_actuators(spec, mount)
    return spec
