"""Scenes: the specs that are written to `scene.xml` and simulated.

`build_scene` composes tissue, endoscope and instrument with `MjSpec.attach` and name
prefixes `tissue/`, `endoscope/` and `instrument/`; the instrument hangs from the
endoscope's `channel_exit` site. `build_sheath_only_scene` is the sheath alone on a
plain background.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from larynx_sim.models.anatomy.surfaces import Anatomy, TriangleMesh
from larynx_sim.models.anatomy.tissue_spec import build_tissue_spec
from larynx_sim.models.endoscope.endoscope_kinematics import base_pose
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign, build_endoscope_spec
from larynx_sim.models.endoscope.instrument_choice import instrument_body, parse_instrument
from larynx_sim.models.endoscope.instrument_mount import InstrumentMount
from larynx_sim.models.mjcf_defaults import NOSLIP_ITERATIONS, new_spec
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import IN_SCENE_HINGE_STEPS, SheathModelOptions, build_sheath_spec
from larynx_sim.models.sheath.traditional_fiber_spec import build_traditional_fiber_spec

TIMESTEP = 1e-3
# Straight tube behind the instrument's base frame [m]: reaches back into the channel
# at the largest advance (20 mm).
INSTRUMENT_BASE_LENGTH = 25e-3


def instrument_length(design: Design) -> float:
    """L [m]: from the instrument's base frame to its tip; the traditional fiber gets the
    sheath's, so both protrude a + L at advance a and share one configuration box."""
    return SheathKinematics(design.sheath).steering_length + design.sheath.end_cap_length


def pose_to_pos_quat(pose: np.ndarray) -> tuple[list[float], list[float]]:
    """pos and quat (MuJoCo order w, x, y, z) of a 4x4 pose."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pose[:3, :3]).ravel())
    return list(map(float, pose[:3, 3])), list(map(float, quat))


def build_instrument_spec(instrument: str, design: Design) -> mujoco.MjSpec:
    """The instrument on its carriage, root body at the channel exit; an angled fiber
    ("angled:30") is the traditional fiber's body (its beam offset is the laser's)."""
    mount = InstrumentMount.for_length(instrument_length(design), TIMESTEP)
    body = instrument_body(instrument)
    if body == "steerable":
        # Physics in the tissue: hinges at IN_SCENE_HINGE_STEPS and the tendon at the motor's pull
        # (models.sheath.sheath_spec docstring).
        unit = ActuationUnit(sheath=design.sheath)
        spec = build_sheath_spec(design, SheathModelOptions(timestep=TIMESTEP, base_length=INSTRUMENT_BASE_LENGTH,
                                                            mount=mount, hinge_steps=IN_SCENE_HINGE_STEPS,
                                                            tendon_force_limit=unit.tendon_force_limit))
        spec.delete(spec.key("home"))  # the scene has its own keyframe
        return spec
    return build_traditional_fiber_spec(instrument_length(design), mount, base_length=INSTRUMENT_BASE_LENGTH,
                                        diameter=design.traditional.diameter)


def build_scene(anatomy: Anatomy, hulls: Sequence[TriangleMesh], instrument: str, design: Design = Design(),
                endoscope: EndoscopeDesign = EndoscopeDesign()) -> mujoco.MjSpec:
    """Tissue, endoscope placed at the anatomy's entry pose, instrument in its channel.

    The endoscope's `base` is placed as the lab framework places it
    (models.endoscope.endoscope_kinematics.base_pose): `base_offset` behind the entry point on
    the entry axis, its roll zero from the minimal rotation of world z onto that axis
    turned by 90 deg. The +-100 deg roll range is counted from that zero. No keyframe
    yet: `sim.scene.builder` adds `start` once the joint layout is known.
    """
    spec = new_spec(f"{anatomy.name}_{parse_instrument(instrument).slug}", TIMESTEP)
    spec.option.noslip_iterations = NOSLIP_ITERATIONS  # friction that holds (models.mjcf_defaults)
    spec.visual.map.znear = 0.001
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    bounds = anatomy.tissue.bounds
    spec.stat.center = list(map(float, bounds.mean(axis=0)))
    spec.stat.extent = float(np.linalg.norm(bounds[1] - bounds[0]))
    spec.worldbody.add_light(name="above", pos=list(map(float, anatomy.entry_point - 0.05 * anatomy.entry_direction)),
                             dir=list(map(float, anatomy.entry_direction)))
    spec.attach(build_tissue_spec(anatomy.tissue, hulls), prefix="tissue/", frame=spec.worldbody.add_frame())

    base = base_pose(anatomy.entry_point, anatomy.entry_point + anatomy.entry_direction, endoscope)
    pos, quat = pose_to_pos_quat(base)
    spec.attach(build_endoscope_spec(endoscope, TIMESTEP), prefix="endoscope/",
                frame=spec.worldbody.add_frame(pos=pos, quat=quat))
    spec.attach(build_instrument_spec(instrument, design), prefix="instrument/",
                site=spec.site("endoscope/channel_exit"))
    return spec


def build_sheath_only_scene(design: Design, options: SheathModelOptions = SheathModelOptions()) -> mujoco.MjSpec:
    """The sheath, base fixed at the origin with its axis up (+z), bending toward +x,
    lit from above, with a `side` camera looking along +y at the bending plane."""
    spec = build_sheath_spec(design, options)
    spec.modelname = "sheath_only"
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.map.znear = 0.001
    spec.stat.center = [0.004, 0.0, 0.008]
    spec.stat.extent = 0.03
    spec.worldbody.add_light(name="top", pos=[0.0, -0.05, 0.08], dir=[0.0, 0.5, -0.8])
    spec.worldbody.add_camera(name="side", pos=[0.004, -0.045, 0.009], xyaxes=[1, 0, 0, 0, 0, 1], fovy=30.0)
    return spec
