"""Exact distances from points to a triangle surface, and surface samples to measure with.

Each point's nearest face is found among candidates from a k-d tree of proxies: the
centroids of every face cut into sub-triangles no wider than `r0` (half the median
longest edge: small proxies keep k small for points a few edges away), so a big face
(a crop box's side) has many. No face can be nearer than
its nearest proxy less r0, so the candidates are complete once the k-th proxy lies
farther than the best distance found plus r0 (k grows until it does, in chunks that
bound memory). `cap`: distances beyond it need not be exact (clearances). Any units
(the mesh's); used for clearances (placement) and for comparing surfaces (CT import
against the lab's).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from larynx_sim.models.anatomy.surfaces import TriangleMesh, closest_points_on_triangles

_K_START, _PAIRS = 8, 1_000_000  # first k; point-face pairs per batch


def subdivision_points(tri: np.ndarray, r0: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroids of the sub-triangles of an m x m barycentric split of every face (m
    from its longest edge, so no sub-edge is longer than r0: every point of the surface
    lies within r0 of one) and the face each belongs to."""
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    m = np.maximum(1, np.ceil(edges / r0).astype(np.int64))
    points, owners = [tri.mean(axis=1)[m == 1]], [np.flatnonzero(m == 1)]
    for size in np.unique(m[m > 1]):
        faces = np.flatnonzero(m == size)
        a, b = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
        keep = a + b < size
        up = np.column_stack([a[keep] + 1 / 3, b[keep] + 1 / 3])  # centroids of the upright sub-triangles
        keep = a + b < size - 1
        down = np.column_stack([a[keep] + 2 / 3, b[keep] + 2 / 3])
        uv = np.concatenate([up, down]) / size
        t = tri[faces]
        p = t[:, None, 0] + uv[None, :, :1] * (t[:, None, 1] - t[:, None, 0]) + uv[None, :, 1:] * \
            (t[:, None, 2] - t[:, None, 0])
        points.append(p.reshape(-1, 3))
        owners.append(np.repeat(faces, len(uv)))
    return np.concatenate(points), np.concatenate(owners)


class SurfaceDistance:
    """Distances to one fixed surface."""

    def __init__(self, mesh: TriangleMesh):
        self.triangles = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
        longest = np.linalg.norm(self.triangles - np.roll(self.triangles, 1, axis=1), axis=2).max(axis=1)
        self.r0 = 0.5 * float(np.median(longest))
        proxies, self.owner = subdivision_points(self.triangles, self.r0)
        self.tree = cKDTree(proxies)
        self.n_proxies = len(proxies)

    def closest(self, points: np.ndarray, cap: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """(n,) distance to the surface (exact up to `cap`; beyond it, some distance
        >= cap) and (n,) index of the nearest face found."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        dist, face = np.full(len(p), np.inf), np.zeros(len(p), dtype=np.int64)
        todo, k = np.arange(len(p)), min(_K_START, self.n_proxies)
        while len(todo):
            left = []
            step = max(1, _PAIRS // k)
            for start in range(0, len(todo), step):
                idx = todo[start:start + step]
                cd, ci = self.tree.query(p[idx], k=k)
                cd, ci = cd.reshape(len(idx), k), self.owner[ci.reshape(len(idx), k)]
                near = closest_points_on_triangles(np.repeat(p[idx], k, axis=0), self.triangles[ci.ravel()])
                d = np.linalg.norm(near.reshape(len(idx), k, 3) - p[idx, None, :], axis=2)
                best = np.argmin(d, axis=1)
                better = d[np.arange(len(idx)), best] < dist[idx]
                dist[idx[better]] = d[np.arange(len(idx)), best][better]
                face[idx[better]] = ci[np.arange(len(idx)), best][better]
                done = (cd[:, -1] >= np.minimum(dist[idx], cap) + self.r0) | (k == self.n_proxies)
                left.append(idx[~done])
            todo = np.concatenate(left)
            k = min(4 * k, self.n_proxies)
        return dist, face

    def distances(self, points: np.ndarray, cap: float = np.inf) -> np.ndarray:
        """(n,) distance of each point to the surface (exact up to `cap`)."""
        return self.closest(points, cap)[0]


def area_samples(mesh: TriangleMesh, spacing: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points spread over the surface about `spacing` apart (an even density per area:
    each face gets round(area / spacing^2) points, at least one, at random barycentric
    positions) and the area each stands for; same seed, same points."""
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
    area = mesh.face_areas
    count = np.maximum(1, np.round(area / spacing ** 2).astype(np.int64))
    owner = np.repeat(np.arange(len(tri)), count)
    rng = np.random.default_rng(seed)
    u, v = rng.random(len(owner)), rng.random(len(owner))
    flip = u + v > 1.0
    u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
    t = tri[owner]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return points, (area / count)[owner]
