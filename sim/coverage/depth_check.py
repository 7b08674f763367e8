"""Camera visibility from an offscreen depth render: the `--camera-check render`
cross-check of the occlusion rays (sim.scene.rays.visible_from).

For each configuration the scored surface is rendered from the endoscope camera's pose
into a square depth image of the camera's field of view (85 deg, so the circular view
cone fits inside). A hit point is seen when it lies in the view cone and range and
its depth along the camera axis is not behind the rendered depth at its pixel by more
than a tolerance (the depth varies across a pixel where the surface is oblique).
Both sides of every face are drawn, like the ray test, which has no back-face culling.
The depth is sim.render.offscreen's metric read-back of a single-sample pass, so it is the
depth at the pixel centre: on phantom-1 within 0.01 um of ray-cast depths (the
multisampled colour pass read before was off by 24 um median, 115 um p99, at oblique
surfaces and left about 50 silhouette pixels of 65536 wrongly empty or filled).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.sim.render.offscreen import Offscreen, check_image_size, fit_buffer

_NEAR = 1e-3  # near clip plane [m], inside the camera's 3 mm range; sets the depth precision


def _quat_of(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return quat


class DepthCameraCheck:
    """Seen-by-the-camera test from depth renders of `mesh` [m].

    camera_poses: (N, 4, 4) world [m], z along the view, x the image x; size: image
    side [px]; tolerance: allowed depth excess [m] on top of the pixel footprint
    times the surface slope (bounded), see `__call__`. Use as a context manager (it
    holds a GL context).
    """

    def __init__(self, mesh: TriangleMesh, camera_poses: np.ndarray,
                 endoscope: EndoscopeDesign = EndoscopeDesign(), size: int = 512, tolerance: float = 0.1e-3):
        size = check_image_size(size, size, ("depth image size", "depth image size"))[0]
        self.camera_poses = np.asarray(camera_poses, dtype=np.float64)
        self.endoscope, self.size, self.tolerance = endoscope, size, float(tolerance)
        self.focal = 0.5 * size / math.tan(0.5 * endoscope.camera_fov)  # [px]
        self.model = self._build(mesh)
        self.data = mujoco.MjData(self.model)
        self._view = Offscreen(self.model, size, size, max_geom=16)
        self.renders = 0

    def _build(self, mesh: TriangleMesh) -> mujoco.MjModel:
        spec = mujoco.MjSpec()
        spec.modelname = "depth_check"
        fit_buffer(spec, self.size, self.size)
        faces = np.asarray(mesh.faces)
        for side, tris in (("front", faces), ("back", faces[:, ::-1])):
            spec.add_mesh(name=side, uservert=mesh.vertices.ravel().tolist(),
                          userface=tris.ravel().tolist()).inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=side, contype=0,
                                    conaffinity=0, density=0.0)
        eye = spec.worldbody.add_body(name="eye", mocap=True)
        eye.add_camera(name="eye", fovy=math.degrees(self.endoscope.camera_fov))
        model = spec.compile()
        # Clip planes are fractions of the extent: near at _NEAR, far beyond the camera range.
        model.vis.map.znear = _NEAR / model.stat.extent
        model.vis.map.zfar = 2.0 * self.endoscope.camera_far / model.stat.extent
        return model

    def depth_image(self, pose: np.ndarray) -> np.ndarray:
        """(size, size) depth along the view axis [m] from camera `pose`, row 0 at the
        top of the image (the pose's -y side), inf where nothing is drawn."""
        rotation = pose[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # MuJoCo cameras look along -z, y up
        self.data.mocap_pos[0], self.data.mocap_quat[0] = pose[:3, 3], _quat_of(rotation)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self._view.update(self.data, camera=0)
        self.renders += 1
        return self._view.depth()

    def __call__(self, config: int, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """(n,) bool: which hit points [m] of configuration `config` the camera sees."""
        pose = self.camera_poses[config]
        rel = (np.asarray(points, dtype=np.float64) - pose[:3, 3]) @ pose[:3, :3]  # camera frame
        dist = np.linalg.norm(rel, axis=1)
        e = self.endoscope
        seen = (dist >= e.camera_near) & (dist <= e.camera_far) & (rel[:, 2] >= math.cos(0.5 * e.camera_fov) * dist)
        idx = np.flatnonzero(seen)
        if not len(idx):
            return seen
        depth = self.depth_image(pose)
        z = rel[idx, 2]
        col = np.clip(np.floor(0.5 * self.size + self.focal * rel[idx, 0] / z).astype(int), 0, self.size - 1)
        row = np.clip(np.floor(0.5 * self.size + self.focal * rel[idx, 1] / z).astype(int), 0, self.size - 1)
        # One pixel spans z / focal; an oblique surface changes depth by up to a few of those.
        allowed = self.tolerance + 4.0 * z / self.focal
        seen[idx] = z <= depth[row, col] + allowed
        return seen

    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        self._view.close()

    def __enter__(self) -> DepthCameraCheck:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
