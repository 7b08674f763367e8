"""The model a `SceneRenderer` draws: a copy of a built scene's spec with render-only parts.

Nothing here changes the scene's own spec or model. Every part added is a visual geom
(contype 0, conaffinity 0, no mass) or a camera, light or texture, so the copy has the
scene's joints and bodies and a scene `qpos` poses it unchanged:

- `beam`: an open cone on the fiber tip's body, apex at `fiber_tip`, along the beam
  axis (the tip frame's z, or an angled fiber's [sin a, 0, cos a]), as long as the laser
  range, opening at the beam's half angle (translucent, unlit).
- for the `endoscope` view: the scope's own light, a spot on the tip body at the camera
  looking along the tip's z, dimming with the square of the distance (mjsLight
  attenuation), the scene's lights and headlight off but for a faint ambient, and the
  tissue in a moist-mucosa material (red-pink, glossy), the instrument's colour dimmed.
- `coverage_*`: the covered faces of the scored surface, copied 30 um to either side of
  each face, so they are drawn over the tissue from whichever side it is seen.
- for the `external` view: a fixed camera `external`, a light at it, and the tissue cut
  by the plane through the look-at point facing the camera: the half on the camera's
  side is drawn translucent (`tissue_near`), the far half opaque (`tissue_far`), and the
  scene's own tissue geom moves to a hidden group.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import mujoco
import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_spec import TISSUE_RGBA
from larynx_sim.models.endoscope.instrument_choice import axis_rotation
from larynx_sim.models.se3 import perpendicular

HIDDEN_GROUP = 5  # render-only geom group never drawn (the scene's uncut tissue)
BEAM_RGBA = (0.15, 0.65, 1.0, 0.4)  # translucent blue cone: apart from tissue pink and coverage green
COVERED_RGBA = (0.16, 0.75, 0.27, 1.0)  # also sim.render.coverage_picture's
NEAR_ALPHA = 0.1  # opacity of the tissue half between the external camera and the cut
COVERAGE_OFFSET = 30e-6  # [m] overlay distance from the tissue: far above depth resolution
BEAM_SEGMENTS = 32
SCOPE_LIGHT = "render/scope_light"
# 1 / (c + l d + q d^2) with d [m]: 0.8 at 4 mm from the tip, half at 8 mm, a fifth at
# 16 mm, a sixteenth at 31 mm (a laryngoscope's lit-near, dark-far look).
SCOPE_LIGHT_ATTENUATION = (1.0, 0.0, 1.0 / 8e-3**2)
SCOPE_LIGHT_CUTOFF_DEG = 75.0  # spot half angle: past the 85 deg camera's corners
SCOPE_LIGHT_EXPONENT = 1.0  # the spot dims toward its rim, as the light guides' lobe does
SCOPE_LIGHT_DIFFUSE = (2.6, 2.4, 2.3)  # warm white; over 1 so that walls 5-10 mm away are well lit
SCOPE_LIGHT_SPECULAR = (0.7, 0.7, 0.7)
# The light's own ambient, dimmed with distance as its diffuse is: light scattered in the
# mucosa, which keeps walls seen edge-on from the tip lit (Lambert alone leaves them dark).
SCOPE_LIGHT_AMBIENT = (1.6, 1.6, 1.6)
SCOPE_AMBIENT = (0.02, 0.02, 0.02)  # the far airway is not quite black
MUCOSA = "render/mucosa"
MUCOSA_RGBA = (0.80, 0.36, 0.34, 1.0)  # moist mucosa: red-pink
MUCOSA_SPECULAR, MUCOSA_SHININESS = 0.6, 0.5  # wet: bright highlights where it faces the tip
# The instrument 1-3 mm from the scope's light gets 5-10x the tissue's light: its colour
# is dimmed by this so it shows as grey metal with its notches, not blown-out white
# (a scope's exposure is set for the tissue).
INSTRUMENT_SHADE = 0.45
EXTERNAL_FOVY_DEG = 45.0
EXTERNAL_ELEVATION_DEG = 20.0  # the external camera looks down at this angle
FRAME_MARGIN = 2e-3  # [m] framed beyond the instrument's reach


@dataclass(frozen=True)
class ExternalView:
    """A camera at `eye` [m] looking at `lookat` [m]; `side` is the unit horizontal
    direction from the look-at point towards the camera, `up` the image up (unit)."""

    lookat: np.ndarray
    eye: np.ndarray
    side: np.ndarray
    up: np.ndarray

    def xyaxes(self) -> list[float]:
        """MuJoCo camera x and y axes (it looks along its -z)."""
        z = (self.eye - self.lookat) / np.linalg.norm(self.eye - self.lookat)
        x = np.cross(self.up, z)
        x /= np.linalg.norm(x)
        return [*map(float, x), *map(float, np.cross(z, x))]


def external_view(lookat: np.ndarray, radius: float, up: np.ndarray, across: np.ndarray) -> ExternalView:
    """The design-review camera: looking at `lookat` [m] across `across` (the direction
    the instrument does not bend in: it is seen bending in profile), from above along
    `up` by EXTERNAL_ELEVATION_DEG, far enough to frame a ball of `radius` [m]."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    side = np.asarray(across, float) - (np.asarray(across, float) @ up) * up
    if np.linalg.norm(side) < 1e-6:  # the scope looks along `up`: any horizontal direction
        side = perpendicular(up)
    side = side / np.linalg.norm(side)
    distance = radius / math.sin(math.radians(EXTERNAL_FOVY_DEG) / 2.0)
    elevation = math.radians(EXTERNAL_ELEVATION_DEG)
    back = math.cos(elevation) * side + math.sin(elevation) * up
    lookat = np.asarray(lookat, float)
    return ExternalView(lookat=lookat, eye=lookat + distance * back, side=side, up=up)


def _add_mesh_geom(body, spec: mujoco.MjSpec, name: str, vertices: np.ndarray, faces: np.ndarray,
                   rgba, material: str = "") -> None:
    """A visual, massless mesh geom of (V, 3) [m] vertices and (F, 3) faces."""
    asset = spec.add_mesh(name=name, uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
    asset.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, rgba=list(rgba), contype=0,
                  conaffinity=0, density=0.0, group=2, material=material)


def _vertex_normals(mesh: TriangleMesh) -> np.ndarray:
    """Area-weighted unit vertex normals (zero where a vertex has no face)."""
    v = mesh.vertices[mesh.faces]
    face_n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(mesh.vertices)
    for k in range(3):
        np.add.at(normals, mesh.faces[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def add_surface(spec: mujoco.MjSpec, name: str, mesh: TriangleMesh, keep: np.ndarray, rgba,
                offset: float = 0.0) -> None:
    """Geoms of the faces `keep` of `mesh` [m] in the world (nothing if none); with
    `offset` [m] two copies, moved that far along and against the vertex normals."""
    faces = mesh.faces[keep]
    if not len(faces):
        return
    used, local = np.unique(faces, return_inverse=True)
    faces = local.reshape(-1, 3)
    vertices = mesh.vertices[used]
    if offset == 0.0:
        _add_mesh_geom(spec.worldbody, spec, name, vertices, faces, rgba)
        return
    normals = _vertex_normals(mesh)[used]
    for side, sign in (("out", 1.0), ("in", -1.0)):
        _add_mesh_geom(spec.worldbody, spec, f"{name}_{side}", vertices + sign * offset * normals, faces, rgba)


def cone_mesh(length: float, half_angle: float, segments: int = BEAM_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Open cone, apex at the origin, axis +z, `length` [m], `half_angle` [rad]:
    vertices (segments + 1, 3) [m] and faces (segments, 3)."""
    radius = length * math.tan(half_angle)
    phi = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    rim = np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.full(segments, length)])
    vertices = np.vstack([np.zeros(3), rim])
    i = np.arange(segments)
    faces = np.column_stack([np.zeros(segments, int), 1 + i, 1 + (i + 1) % segments])
    return vertices, faces


def add_beam(spec: mujoco.MjSpec, length: float, half_angle: float, axis=(0.0, 0.0, 1.0)) -> None:
    """The beam cone on the body of `instrument/fiber_tip`, around `axis` (unit, in the
    site's frame)."""
    site = spec.site("instrument/fiber_tip")
    spec.add_material(name="render/beam", rgba=list(BEAM_RGBA), emission=1.0, specular=0.0, shininess=0.0)
    vertices, faces = cone_mesh(length, half_angle)
    quat = np.asarray(site.quat, float)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat / np.linalg.norm(quat))
    vertices = vertices @ (rot.reshape(3, 3) @ axis_rotation(axis)).T + np.asarray(site.pos, float)
    _add_mesh_geom(site.parent, spec, "render/beam", vertices, faces, BEAM_RGBA, material="render/beam")


def add_coverage(spec: mujoco.MjSpec, scored: TriangleMesh, covered: np.ndarray,
                 near: np.ndarray | None = None) -> None:
    """The covered faces (F,) bool of `scored`; those in `near` (F,) bool translucent."""
    if near is None:
        add_surface(spec, "render/coverage", scored, covered, COVERED_RGBA, COVERAGE_OFFSET)
        return
    add_surface(spec, "render/coverage_far", scored, covered & ~near, COVERED_RGBA, COVERAGE_OFFSET)
    add_surface(spec, "render/coverage_near", scored, covered & near, (*COVERED_RGBA[:3], NEAR_ALPHA),
                COVERAGE_OFFSET)


def near_faces(mesh: TriangleMesh, view: ExternalView) -> np.ndarray:
    """(F,) bool: faces whose centroid lies on the camera's side of the cut plane."""
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    return (centroids - view.lookat) @ view.side > 0.0


def add_external(spec: mujoco.MjSpec, tissue: TriangleMesh, view: ExternalView) -> None:
    """Camera `external` at the view, a headlight-like light at it, a light-grey
    background, and the tissue cut open facing it."""
    spec.worldbody.add_camera(name="external", pos=list(map(float, view.eye)), xyaxes=view.xyaxes(),
                              fovy=EXTERNAL_FOVY_DEG)
    direction = view.lookat - view.eye
    spec.worldbody.add_light(name="render/external", pos=list(map(float, view.eye)),
                             dir=list(map(float, direction / np.linalg.norm(direction))), castshadow=False,
                             diffuse=[0.5, 0.5, 0.5])
    spec.add_texture(name="render/sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.92, 0.93, 0.95],
                     rgb2=[0.62, 0.64, 0.68], width=64, height=64)
    spec.geom("tissue/visual").group = HIDDEN_GROUP
    near = near_faces(tissue, view)
    add_surface(spec, "render/tissue_far", tissue, ~near, TISSUE_RGBA)
    add_surface(spec, "render/tissue_near", tissue, near, (*TISSUE_RGBA[:3], NEAR_ALPHA))


def add_scope_light(spec: mujoco.MjSpec, camera: str = "endoscope/camera") -> None:
    """The endoscope's own light (module docstring): a spot at `camera` on its body,
    along the body's z; every other light and the headlight off, a faint ambient."""
    for light in spec.lights:
        light.active = False
    spec.visual.headlight.ambient = list(SCOPE_AMBIENT)
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    cam = spec.camera(camera)
    cam.parent.add_light(name=SCOPE_LIGHT, type=mujoco.mjtLightType.mjLIGHT_SPOT, pos=list(map(float, cam.pos)),
                         dir=[0.0, 0.0, 1.0], castshadow=False, attenuation=list(SCOPE_LIGHT_ATTENUATION),
                         cutoff=SCOPE_LIGHT_CUTOFF_DEG, exponent=SCOPE_LIGHT_EXPONENT,
                         diffuse=list(SCOPE_LIGHT_DIFFUSE), specular=list(SCOPE_LIGHT_SPECULAR),
                         ambient=list(SCOPE_LIGHT_AMBIENT))


def shade_instrument(spec: mujoco.MjSpec, factor: float = INSTRUMENT_SHADE, prefix: str = "instrument/") -> None:
    """Visual geoms of the bodies named `prefix`... (this copy's) with rgb times `factor`;
    call it before adding render-only geoms to those bodies (the beam)."""
    for geom in spec.geoms:
        if geom.parent.name.startswith(prefix) and geom.contype == 0 and geom.conaffinity == 0:
            rgba = np.asarray(geom.rgba, float)
            geom.rgba = [*(factor * rgba[:3]), rgba[3]]


def add_mucosa(spec: mujoco.MjSpec, geom: str = "tissue/visual") -> None:
    """The moist-mucosa material on the tissue geom `geom` (this copy's only). No texture:
    a procedural one costs about 60 % more time a frame on CPU GL (llvmpipe, measured)."""
    spec.add_material(name=MUCOSA, rgba=list(MUCOSA_RGBA), specular=MUCOSA_SPECULAR, shininess=MUCOSA_SHININESS,
                      reflectance=0.0)
    tissue = spec.geom(geom)
    tissue.material, tissue.rgba = MUCOSA, list(MUCOSA_RGBA)
