"""Offscreen pictures of a built larynx scene: the endoscope's view or a cut-open outside view,
with the laser beam and, optionally, the coverage on the tissue.

    with SceneRenderer(built, 640, 480, camera="external", coverage=run.covered) as renderer:
        rgb = renderer.render(data)          # (480, 640, 3) uint8 RGB, image up at the top

Cameras: `endoscope` is the scope's tip camera (85 deg vertical field of view, as in the
model) as a laryngoscope shows it: lit only by the scope's own light at the tip, which
falls off with the square of the distance (near tissue bright, the far airway dark), the
tissue in a moist-mucosa material, the corners masked black as a scope's round image
circle is (sim.render.render_model). `external` is fixed for the renderer's
life: with the endoscope at its `start` pose it frames the instrument out of the channel
(at zero advance, bent any way), looking at the middle of the straight instrument (or
at `lookat` [m]) from across its bending plane, 20 deg from above, with the tissue cut
open by a plane through that point facing the camera: the near half translucent, the
far half opaque (sim.render.render_model). The beam is an unlit translucent blue cone from
`fiber_tip` along `beam_axis` (in the tip frame: +z, or an angled fiber's
[sin a, 0, cos a]), as long as the laser range, with its axis drawn up to the first
tissue hit within that range and the green aiming spot there: a bright core in a
translucent disc the size of the beam's footprint (a ray from sim.scene.rays, against the
tissue surface only; `beam_hit` keeps the point).
`coverage` is the (F,) bool of reached and seen faces of the scored surface
(`CoverageRun.covered`), drawn green.

`render(data)` takes MjData of the built scene's model (physics or kinematic mode: only
qpos is read; the renderer's own model copy is posed from it). Drawn by sim.render.offscreen:
one GL context per renderer, made current at each render, so renderers can take turns
in one thread; use each from the thread that made it. The backend is mujoco's, from
MUJOCO_GL when mujoco was first imported; where none works the constructor raises
RenderError.
"""

from __future__ import annotations

import math
import numbers
import time
from typing import Self

import mujoco
import numpy as np

from larynx_sim.models.anatomy.surfaces import face_mask
from larynx_sim.models.endoscope.instrument_choice import check_beam_axis, parse_instrument
from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.sheath.design import LASER_RANGE
from larynx_sim.sim.render import render_model
from larynx_sim.sim.render.offscreen import Offscreen, RenderError, check_image_size, fit_buffer
from larynx_sim.sim.scene.builder import BuiltScene
from larynx_sim.sim.scene.rays import EmbreeRayEngine

__all__ = ["CAMERAS", "RenderError", "SceneRenderer", "rendering_fps"]

CAMERAS = ("endoscope", "external")
SPOT_RGBA = np.array([0.1, 1.0, 0.1, 1.0], dtype=np.float32)  # the aiming spot's bright core
GLOW_RGBA = np.array([0.1, 1.0, 0.1, 0.4], dtype=np.float32)  # the green aiming beam's footprint
SPOT_CORE = 0.3  # the bright core's radius / the footprint's
AXIS_RGBA = np.array([0.15, 0.65, 1.0, 1.0], dtype=np.float32)
AXIS_WIDTH_PX = 2.0
FIBER_CORE_RADIUS = 100e-6  # [m] FP200ERT 200 um core (facts.md): the spot's smallest radius
SPOT_HALF_THICKNESS = 40e-6  # [m] the spot is centred on the surface
SPOT_CURVATURE_RADIUS = 8e-3  # [m] the spot stands above tissue curved down to this radius
IMAGE_CIRCLE = 1.08  # endoscope: diameter of the round image circle / picture width (corners black)


def _image_circle(width: int, height: int) -> np.ndarray:
    """(height, width) bool: the pixels outside a scope's round image circle, centred,
    of diameter IMAGE_CIRCLE x the picture's width (the corners go black)."""
    v, u = np.mgrid[0:height, 0:width]
    radius = 0.5 * IMAGE_CIRCLE * width
    return (u + 0.5 - 0.5 * width) ** 2 + (v + 0.5 - 0.5 * height) ** 2 > radius**2


def _external_view(built: BuiltScene, lookat) -> render_model.ExternalView:
    """The external camera for the endoscope at its `start` pose: framing the straight
    instrument at zero advance, reach L from the channel exit, and its bends (a ball of
    radius L + margin around the point L / 2 beyond the exit, or around `lookat` [m]),
    seen across the bending plane (the exit's y axis), image up against the entry."""
    data = built.new_data()
    q = built.start_configuration.copy()
    q[3:] = 0.0  # straight, unrolled, at zero advance
    built.configurator.apply(data, q)
    exit_site = data.site("endoscope/channel_exit")
    exit_pos, exit_mat = exit_site.xpos.copy(), exit_site.xmat.reshape(3, 3)
    reach = float(np.linalg.norm(data.site("instrument/fiber_tip").xpos - exit_pos))
    if lookat is None:
        point = exit_pos + 0.5 * reach * exit_mat[:, 2]
    else:
        point = np.asarray(lookat, float).reshape(-1)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ParameterError(f"lookat {lookat!r} is not allowed: must be 3 finite numbers [m]")
    return render_model.external_view(point, reach + render_model.FRAME_MARGIN, -built.anatomy.entry_direction,
                                      exit_mat[:, 1])


class SceneRenderer:
    """Offscreen renderer of one camera of a built scene (see the module docstring).

    width, height [px] 1 to sim.render.offscreen.MAX_SIDE; camera in CAMERAS; beam: draw the
    laser; coverage: (F,) bool over the scored surface's faces or None; laser_range [m]
    and divergence (full cone angle) [rad] default to the coverage protocol's and the
    scene's instrument's (models.sheath.design.Design.beam_cone); lookat [m] for `external`;
    shadows: the scene light's shadow map (off by default: about 5x slower on CPU GL);
    beam_axis: (3,) unit beam direction in the fiber tip's frame, default the scene's
    instrument's (+z but for an angled fiber, models.endoscope.instrument_choice).
    """

    def __init__(self, built: BuiltScene, width: int = 640, height: int = 480, camera: str = "endoscope",
                 beam: bool = True, coverage: np.ndarray | None = None,
                 laser_range: float = LASER_RANGE, divergence: float | None = None,
                 lookat: np.ndarray | None = None, shadows: bool = False, beam_axis=None):
        self.width, self.height = check_image_size(width, height)
        if camera not in CAMERAS:
            raise ParameterError(f"camera {camera!r} is not allowed: must be one of {', '.join(CAMERAS)}")
        if not (isinstance(laser_range, numbers.Real) and math.isfinite(laser_range) and laser_range > 0.0):
            raise ParameterError(f"laser range {laser_range!r} m is not allowed: must be > 0")
        if divergence is None:
            divergence = built.description.design.beam_cone(built.description.instrument)
        if not (isinstance(divergence, numbers.Real) and math.isfinite(divergence)
                and 0.0 < divergence < math.pi):
            raise ParameterError(f"divergence {divergence!r} rad is not allowed: must be in (0, pi)")
        if beam_axis is None:
            beam_axis = parse_instrument(built.description.instrument).beam_axis
        axis = check_beam_axis(beam_axis)
        self.beam_axis = axis / float(np.linalg.norm(axis))
        self.camera, self.beam = camera, bool(beam)
        self.beam_hit: np.ndarray | None = None  # [m] first tissue hit of the beam axis at the last render
        self._laser_range, self._half_angle = float(laser_range), 0.5 * float(divergence)
        self._nq = built.model.nq
        self.model = self._build_model(built, coverage, lookat)
        self._data = mujoco.MjData(self.model)
        self._tip = self.model.site("instrument/fiber_tip").id
        self._engine = EmbreeRayEngine(built.anatomy.tissue) if self.beam else None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        name = "endoscope/camera" if camera == "endoscope" else "external"
        self._camera.fixedcamid = self.model.camera(name).id
        self._option = mujoco.MjvOption()
        self._option.geomgroup[render_model.HIDDEN_GROUP] = 0
        self._view = Offscreen(self.model, self.width, self.height, max_geom=self.model.ngeom + 64)
        self._view.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)  # about 5x slower on llvmpipe
        self._outside = _image_circle(self.width, self.height) if camera == "endoscope" else None

    def _build_model(self, built: BuiltScene, coverage, lookat) -> mujoco.MjModel:
        """The scene's spec copied, with the render-only parts of sim.render.render_model."""
        scored = built.anatomy.scored
        covered = None if coverage is None else face_mask(coverage, len(scored.faces))
        spec = built.spec.copy()
        fit_buffer(spec, self.width, self.height)
        spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
        spec.visual.headlight.diffuse = [0.75, 0.75, 0.75]
        spec.visual.headlight.specular = [0.05, 0.05, 0.05]
        if self.camera == "endoscope":
            render_model.add_scope_light(spec)
            render_model.add_mucosa(spec)
            render_model.shade_instrument(spec)
        if self.beam:
            render_model.add_beam(spec, self._laser_range, self._half_angle, self.beam_axis)
        near = None
        if self.camera == "external":
            view = _external_view(built, lookat)
            render_model.add_external(spec, built.anatomy.tissue, view)
            near = render_model.near_faces(scored, view)
        if covered is not None:
            render_model.add_coverage(spec, scored, covered, near)
        return spec.compile()

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """(height, width, 3) uint8 RGB picture of the scene posed as `data` (its qpos)."""
        if self._view is None:
            raise LarynxSimError("this SceneRenderer is closed")
        if data.qpos.shape != (self._nq,):
            raise ParameterError(f"data has {data.qpos.shape[0]} qpos: must be MjData of the built scene "
                                 f"({self._nq} qpos)")
        model, own = self.model, self._data
        own.qpos[:] = data.qpos
        mujoco.mj_kinematics(model, own)
        mujoco.mj_comPos(model, own)
        mujoco.mj_camlight(model, own)
        mujoco.mj_tendon(model, own)
        self._view.update(own, self._camera, self._option)
        if self.beam:
            self._add_beam_marks()
        rgb = self._view.rgb()
        if self._outside is not None:
            rgb[self._outside] = 0
        return rgb

    def _add_beam_marks(self) -> None:
        """The beam axis up to the first tissue hit within range, and a spot there."""
        origin = self._data.site_xpos[self._tip].copy()
        axis = self._data.site_xmat[self._tip].reshape(3, 3) @ self.beam_axis
        hits = self._engine.first_hits(origin, axis[None], self._laser_range)
        hit = bool(hits.hit[0])
        end = hits.point[0] if hit else origin + self._laser_range * axis
        self.beam_hit = end.copy() if hit else None
        line = self._decor(mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), origin, np.eye(3).ravel(), AXIS_RGBA)
        if line is not None:
            mujoco.mjv_connector(line, mujoco.mjtGeom.mjGEOM_LINE, AXIS_WIDTH_PX, origin, end)
        if not hit:
            return
        v = self._engine.mesh.vertices[self._engine.mesh.faces[hits.face[0]]]
        normal = np.cross(v[1] - v[0], v[2] - v[0])
        length = np.linalg.norm(normal)
        normal = -axis if length == 0.0 else normal * (-1.0 if normal @ axis > 0 else 1.0) / length  # to the fiber
        radius = FIBER_CORE_RADIUS + float(hits.distance[0]) * math.tan(self._half_angle)
        quat, mat = np.zeros(4), np.zeros(9)
        mujoco.mju_quatZ2Vec(quat, normal)
        mujoco.mju_quat2Mat(mat, quat)
        for r, rgba in ((SPOT_CORE * radius, SPOT_RGBA), (radius, GLOW_RGBA)):
            # A flat ellipsoid along the normal, as thin as lets its rim clear the tissue's
            # curvature: what stands above the surface is a round disc centred on the hit.
            depth = SPOT_HALF_THICKNESS + r**2 / (2.0 * SPOT_CURVATURE_RADIUS)
            self._decor(mujoco.mjtGeom.mjGEOM_ELLIPSOID, np.array([r, r, depth]), end, mat, rgba)

    def _decor(self, kind, size, pos, mat, rgba) -> mujoco.MjvGeom | None:
        """Append one emissive decoration geom to the scene; None if the scene is full."""
        scene = self._view.scene
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, size, pos, mat, rgba)
        geom.emission, geom.specular = 1.0, 0.0  # lights add only to green: the spot stays green
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1
        return geom

    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        if self._view is not None:
            self._view.close()
            self._view = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def rendering_fps(built: BuiltScene, width: int = 640, height: int = 480, frames: int = 30,
                  camera: str = "endoscope", beam: bool = True) -> float:
    """Frames per second of `SceneRenderer.render` at the start keyframe: posing the
    renderer's model from qpos, the beam's ray, scene update, GL draw and read-back to
    RGB. Not counted: model copy and GL context creation, one warm-up frame, physics."""
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
        raise ParameterError(f"frames {frames!r} is not allowed: must be an integer >= 1")
    data = built.new_data()
    with SceneRenderer(built, width, height, camera=camera, beam=beam) as renderer:
        renderer.render(data)
        start = time.perf_counter()
        for _ in range(frames):
            renderer.render(data)
        return frames / (time.perf_counter() - start)
