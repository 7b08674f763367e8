"""An offscreen MuJoCo picture of a coverage map: covered faces green, the rest tissue pink.

The default picture shows the whole inside of an airway in two panels: the surface is cut
in half by a vertical plane through its bounding-box centre, and each panel looks at the
inside of one half from beyond the cut (from +axis and from -axis, the shorter horizontal
axis of the bounding box, so the cut face fills the frame; x, the lateral axis, for the
phantoms, which faces the vocal folds and ventricles). Every face appears in exactly one
panel. MuJoCo culls back faces, so each subset is drawn twice, once with its winding
reversed, and the picture does not depend on which way the normals point. Image up is +z.
With `view_from`, one panel shows the whole surface from that point.

Drawn by sim.render.offscreen (MUJOCO_GL must be set before mujoco is imported).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import mujoco
import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh, face_mask
from larynx_sim.models.anatomy.tissue_spec import TISSUE_RGBA
from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_bytes
from larynx_sim.sim.render.offscreen import Offscreen, RenderError, check_image_size, fit_buffer
from larynx_sim.sim.render.render_model import COVERED_RGBA as _COVERED

__all__ = ["RenderError", "render_coverage_png"]

COVERED_RGBA = list(_COVERED)
BACKGROUND_RGB = [1.0, 1.0, 1.0]
FOVY_DEG = 45.0  # MuJoCo's default free-camera field of view
_FIT_MARGIN = 1.12  # the framed extent over the projected surface
ELEVATION_DEG = 30.0  # the default views look down at this angle, onto upward surfaces


def _write_png(path: Path, bgr: np.ndarray) -> Path:
    """Encode a BGR image as PNG and write it atomically."""
    ok, png = cv2.imencode(".png", bgr)
    if not ok:
        raise LarynxSimError(f"OpenCV could not encode the picture for '{path}'")
    return atomic_write_bytes(path, png.tobytes())


def _add_surface(spec: mujoco.MjSpec, name: str, mesh: TriangleMesh, keep: np.ndarray,
                 rgba: list[float], group: int) -> None:
    """Geoms of the faces `keep` of `mesh`, front and reversed; nothing if `keep` is empty.

    All vertices stay in each asset (MuJoCo wants at least 4; unused ones are harmless)."""
    faces = mesh.faces[keep]
    if not len(faces):
        return
    for side, tris in (("front", faces), ("back", faces[:, ::-1])):
        asset = spec.add_mesh(name=f"{name}_{side}", uservert=mesh.vertices.ravel().tolist(),
                              userface=tris.ravel().tolist())
        asset.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        spec.worldbody.add_geom(name=f"{name}_{side}", type=mujoco.mjtGeom.mjGEOM_MESH,
                                meshname=f"{name}_{side}", rgba=rgba, group=group,
                                contype=0, conaffinity=0, density=0.0)


def _build_model(mesh: TriangleMesh, covered: np.ndarray, panels: list[np.ndarray],
                 width: int, height: int) -> mujoco.MjModel:
    """Panel i's faces in geom group i; a bright headlight, a white background."""
    spec = mujoco.MjSpec()
    spec.modelname = "coverage_picture"
    fit_buffer(spec, width, height)
    spec.visual.global_.fovy = FOVY_DEG
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.65, 0.65, 0.65]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    spec.add_texture(name="background", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, rgb1=BACKGROUND_RGB,
                     rgb2=BACKGROUND_RGB, width=8, height=8)
    for i, panel in enumerate(panels):
        _add_surface(spec, f"covered_{i}", mesh, panel & covered, COVERED_RGBA, i)
        _add_surface(spec, f"tissue_{i}", mesh, panel & ~covered, list(TISSUE_RGBA), i)
    return spec.compile()


def _camera(lookat: np.ndarray, eye: np.ndarray) -> mujoco.MjvCamera:
    """A free camera at `eye` [m] looking at `lookat` [m], up towards +z."""
    forward = lookat - eye
    distance = float(np.linalg.norm(forward))
    if not np.isfinite(distance) or distance <= 0.0:
        raise ParameterError(f"view_from {eye.tolist()} is not allowed: must be a finite point "
                             f"away from the mesh centre {lookat.tolist()} [m]")
    forward /= distance
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance = distance
    camera.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
    # straight up or down has no defined image up: tilt by 0.1 deg
    camera.elevation = float(np.clip(np.degrees(np.arcsin(forward[2])), -89.9, 89.9))
    return camera


def _frame(points: np.ndarray, forward: np.ndarray, tan_x: float,
           tan_y: float) -> tuple[np.ndarray, float]:
    """Look-at point and distance [m] that frame `points` [m] seen along `forward`
    (unit): every point in view, their perspective image about centred."""
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    basis = np.stack([right, up, forward])
    proj = points @ basis.T
    mid = 0.5 * (proj.min(axis=0) + proj.max(axis=0))
    for _ in range(4):  # re-centre on the perspective image of the points
        rel = proj - mid
        distance = max(float(np.max(np.maximum(np.abs(rel[:, 0]) / tan_x,
                                               np.abs(rel[:, 1]) / tan_y) - rel[:, 2])), 1e-6)
        image = rel[:, :2] / np.maximum(distance + rel[:, 2], 1e-9)[:, None]
        mid[:2] += 0.5 * (image.min(axis=0) + image.max(axis=0)) * distance
    return mid @ basis, distance


def _side_views(mesh: TriangleMesh, panel_w: int, height: int) -> list[tuple]:
    """The two cutaway panels, (faces beyond the cut, look-at [m], eye [m], label)."""
    lo, hi = mesh.bounds
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    axis = 0 if half[0] <= half[1] else 1  # look along the shorter horizontal axis
    tan_y = np.tan(np.radians(FOVY_DEG) / 2) / _FIT_MARGIN
    tan_x = tan_y * panel_w / height
    side = mesh.vertices[mesh.faces].mean(axis=1)[:, axis] >= centre[axis]
    elevation = np.radians(ELEVATION_DEG)
    views = []
    for sign, keep in ((1.0, ~side), (-1.0, side)):  # the camera sees the half beyond the cut
        back = np.zeros(3)  # from the scene towards the eye
        back[axis], back[2] = sign * np.cos(elevation), np.sin(elevation)
        points = mesh.vertices[np.unique(mesh.faces[keep])] if keep.any() else mesh.bounds
        lookat, distance = _frame(points, -back, tan_x, tan_y)
        name, towards = "xy"[axis], "+-"[sign < 0]
        label = f"half {name} {'<>'[sign < 0]} centre, from {towards}{name}"
        views.append((keep, lookat, lookat + distance * back, label))
    return views


def _render(model: mujoco.MjModel, cameras: list[mujoco.MjvCamera], width: int,
            height: int) -> list[np.ndarray]:
    """RGB (height, width, 3) uint8 of camera i showing geom group i."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    images = []
    with Offscreen(model, width, height) as view:
        for i, camera in enumerate(cameras):
            option = mujoco.MjvOption()
            option.geomgroup[:] = [g == i for g in range(len(option.geomgroup))]
            view.update(data, camera, option)
            images.append(view.rgb())
    return images


def render_coverage_png(path: str | Path, mesh: TriangleMesh, covered: np.ndarray,
                        view_from: np.ndarray | None = None, width: int = 800,
                        height: int = 600) -> Path:
    """Render `mesh` [m] with the faces `covered` (F,) bool in green to a PNG of
    width x height [px]; `view_from` [m] or None for the two cutaway panels (see the
    module docstring). Returns the path; RenderError where no GL backend works."""
    mask = face_mask(covered, len(mesh.faces))
    width, height = check_image_size(width, height)
    if view_from is None:
        panel_w = width - width // 2
        views = _side_views(mesh, panel_w, height)
    else:
        eye = np.asarray(view_from, dtype=np.float64).reshape(-1)
        if eye.shape != (3,):
            raise ParameterError(f"view_from {view_from!r} is not allowed: must be 3 numbers [m]")
        panel_w = width
        views = [(np.ones(len(mask), dtype=bool), mesh.bounds.mean(axis=0), eye, "")]
    cameras = [_camera(lookat, eye) for _, lookat, eye, _ in views]
    model = _build_model(mesh, mask, [view[0] for view in views], panel_w, height)
    images = _render(model, cameras, panel_w, height)
    if len(images) == 2:  # the left panel gives up a column where the width is odd
        images[0] = images[0][:, : width // 2]
    picture = np.ascontiguousarray(np.concatenate(images, axis=1)[:, :, ::-1])  # RGB -> BGR
    for i, (*_, label) in enumerate(views):
        cv2.putText(picture, label, (8 + i * (width // 2), 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (60, 60, 60), 1, cv2.LINE_AA)
    return _write_png(Path(path), picture)
