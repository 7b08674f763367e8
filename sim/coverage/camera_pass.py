"""The lab framework's camera pass (facts.md; the Revision branch that produced Table II).

After the laser pass has found the reached faces, each configuration's camera casts
`rays` random directions uniform over the cap of half-angle fov / 2 around the scope
tip's axis. Only reached faces are candidates (so unreached tissue never blocks the
view), and only those whose three vertices lie within `far` of the camera; a face is
seen when it is the first candidate a ray meets within `far`. Seen = seen from any
configuration; coverage = reached and seen.
"""

from __future__ import annotations

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.sim.coverage.laser import laser_directions
from larynx_sim.sim.coverage.ray_stage import embree_candidate_hits
from larynx_sim.sim.scene.rays import EmbreeRayEngine, first_candidate_hits, make_ray_engine, max_edge_lengths

BATCH = 64  # configurations per backend call


def camera_pass(mesh: TriangleMesh, reached: np.ndarray, camera_poses: np.ndarray, rays: int, half_angle: float,
                far: float, rng: np.random.Generator, backend: str = "embree") -> np.ndarray:
    """(F,) bool: reached faces of `mesh` seen by some configuration's camera.

    reached: (F,) bool; camera_poses: (N, 4, 4) world [m], z along the view; rays per
    configuration over the cap of `half_angle` [rad]; far: range [m] (and the radius
    within which a face's vertices must lie); backend: the ray engine (sim.scene.rays)."""
    seen = np.zeros(len(mesh.faces), dtype=bool)
    ids = np.flatnonzero(reached)
    if len(ids) == 0 or len(camera_poses) == 0:
        return seen
    subset = TriangleMesh(vertices=mesh.vertices, faces=mesh.faces[ids])
    engine = make_ray_engine(subset, backend)
    max_edge = max_edge_lengths(subset)
    fast = isinstance(engine, EmbreeRayEngine)
    for start in range(0, len(camera_poses), BATCH):
        poses = camera_poses[start:start + BATCH]
        k = len(poses)
        local = laser_directions(rays * k, half_angle, rng).reshape(k, rays, 3)
        rotations = poses[:, :3, :3].transpose(0, 2, 1)
        if fast:
            directions = np.matmul(local, rotations.astype(np.float32)).reshape(-1, 3)
            origins = np.repeat(engine.to_local(poses[:, :3, 3]), rays, axis=0)
            face, _ = embree_candidate_hits(engine, origins, directions, far, far, max_edge)
        else:
            sources = np.repeat(poses[:, :3, 3], rays, axis=0)
            directions = np.matmul(local.astype(np.float64), rotations).reshape(-1, 3)
            face = first_candidate_hits(engine, sources, directions, far, far, max_edge).face
        seen[ids[face[face >= 0]]] = True
    return seen
