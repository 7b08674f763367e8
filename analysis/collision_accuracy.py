"""How well MuJoCo's hull contacts match the real tissue surface.

Ground truth for one configuration: points sampled on the surface of every collision
cylinder of the instrument out of the working channel and of the endoscope from its
base on (the parts checked against tissue) are tested against the real triangles; the
configuration collides when any point lies on the tissue side of the surface. The
tissue side is behind the nearest face, judged by its normal pointing into the
airway (`lumen_side_normals`). Rates: false free = truth collides, MuJoCo says free
(the dangerous error); false collision = truth free, MuJoCo says it collides.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from larynx_sim.models.anatomy.surfaces import TriangleMesh, closest_points_on_triangles
from larynx_sim.models.mjcf_defaults import COLLISION_GROUP


@dataclass(frozen=True)
class CollisionAccuracy:
    """Counts over a sweep of configurations."""

    configurations: int  # judged ones
    skipped: int  # wrapped around the entry-side end
    truth_collisions: int
    false_free: int
    false_collision: int

    @property
    def false_free_rate(self) -> float:
        """Share of truly colliding configurations that MuJoCo calls free."""
        return self.false_free / max(1, self.truth_collisions)

    @property
    def false_collision_rate(self) -> float:
        """Share of truly free configurations that MuJoCo calls colliding."""
        return self.false_collision / max(1, self.configurations - self.truth_collisions)


def cylinder_surface_points(model: mujoco.MjModel, data: mujoco.MjData, geom_ids: np.ndarray,
                            spacing: float = 0.3e-3, around: int = 12) -> np.ndarray:
    """Points [m] on the side and end faces of the given cylinder geoms, world frame."""
    chunks = []
    angles = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(around)], axis=1)
    for g in geom_ids:
        radius, half = model.geom_size[g, 0], model.geom_size[g, 1]
        zs = np.linspace(-half, half, max(2, int(np.ceil(2 * half / spacing)) + 1))
        side = (ring[None, :, :] * radius + np.array([0, 0, 1.0]) * zs[:, None, None]).reshape(-1, 3)
        caps = np.concatenate([np.array([[0, 0, -half], [0, 0, half]]),
                               ring * radius / 2 + [0, 0, -half], ring * radius / 2 + [0, 0, half]])
        local = np.concatenate([side, caps])
        chunks.append(local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g])
    return np.concatenate(chunks)


def collision_cylinders(model: mujoco.MjModel, prefix: str) -> np.ndarray:
    """Ids of the collision cylinders whose body name starts with `prefix`."""
    return np.array([i for i in range(model.ngeom)
                     if model.geom_group[i] == COLLISION_GROUP and model.geom_type[i] == mujoco.mjtGeom.mjGEOM_CYLINDER
                     and model.body(model.geom_bodyid[i]).name.startswith(prefix)])


class SurfaceSide:
    """Which side of an open, consistently oriented surface points are on."""

    def __init__(self, surface: TriangleMesh, entry_point: np.ndarray, axis: np.ndarray,
                 lumen_side_normals: bool = True, candidates: int = 16, end_margin: float = 1e-3):
        self.vertices, self.faces = surface.vertices, surface.faces
        # Past the open ends along the airway `axis` there is no tissue model: not judged.
        self.entry_point = np.asarray(entry_point, float)
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        extent = self.vertices @ self.axis
        self.extent = (extent.min() + end_margin, extent.max() - end_margin)
        tri = self.vertices[self.faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.normals = normals / np.linalg.norm(normals, axis=1, keepdims=True) * (1.0 if lumen_side_normals else -1.0)
        self.tree = cKDTree(tri.mean(axis=1))
        self.candidates = candidates
        edges = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, counts = np.unique(edges, axis=0, return_counts=True)
        rim = np.zeros(len(self.vertices), dtype=bool)
        rim[unique[counts == 1].ravel()] = True
        # Beyond an open end the nearest face is on the rim and its side means nothing.
        self.rim_face = rim[self.faces].any(axis=1)
        entry_end = rim & (extent < extent.min() + 0.25 * (extent.max() - extent.min()))
        self.entry_rim_radius = float(self.radial(self.vertices[entry_end]).max()) if entry_end.any() else np.inf

    def radial(self, points: np.ndarray) -> np.ndarray:
        """Distance [m] of points from the entry axis line."""
        rel = points - self.entry_point
        return np.linalg.norm(rel - np.outer(rel @ self.axis, self.axis), axis=1)

    def wraps_around_entry_end(self, points: np.ndarray) -> bool:
        """Whether the chain leaves through the entry-side end outside its rim, i.e. it
        could reach the outside of the wall around the cut edge."""
        beyond = points[points @ self.axis < self.extent[0]]
        return bool(len(beyond)) and bool((self.radial(beyond) > self.entry_rim_radius).any())

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface point and its face for each point (exact among the faces whose
        centroids are the `candidates` nearest)."""
        _, cand = self.tree.query(points, k=self.candidates)
        p = np.repeat(points, self.candidates, axis=0)
        tri = self.vertices[self.faces[cand.ravel()]]
        closest = closest_points_on_triangles(p, tri).reshape(len(points), self.candidates, 3)
        dist = np.linalg.norm(closest - points[:, None, :], axis=2)
        best = dist.argmin(axis=1)
        rows = np.arange(len(points))
        return closest[rows, best], cand[rows, best]

    def within_extent(self, points: np.ndarray) -> np.ndarray:
        """True where a point lies between the surface's open ends along the axis."""
        along = points @ self.axis
        return (along > self.extent[0]) & (along < self.extent[1])

    def behind(self, points: np.ndarray) -> np.ndarray:
        """True where a point is on the tissue side of its nearest (non-rim) face."""
        closest, faces = self.nearest(points)
        offset = np.einsum("ij,ij->i", points - closest, self.normals[faces])
        return (offset < 0.0) & ~self.rim_face[faces] & self.within_extent(points)


def sweep(built, configurations: np.ndarray, side: SurfaceSide) -> CollisionAccuracy:
    """Compare MuJoCo's collision answer with the surface test over `configurations`."""
    model, configurator = built.model, built.configurator
    data = mujoco.MjData(model)
    instrument, scope = collision_cylinders(model, "instrument/"), collision_cylinders(model, "endoscope/")
    truth_count = false_free = false_collision = skipped = 0
    exit_site, base = model.site("endoscope/channel_exit").id, model.body("endoscope/base").id
    for q in configurations:
        mujoco_says = configurator.query(data, q).collides
        points = cylinder_surface_points(model, data, instrument)
        points = points[(points - data.site_xpos[exit_site]) @ data.site_xmat[exit_site].reshape(3, 3)[:, 2] > 0]
        scope_points = cylinder_surface_points(model, data, scope)
        scope_points = scope_points[(scope_points - data.xpos[base]) @ data.xmat[base].reshape(3, 3)[:, 2] > 0]
        if side.wraps_around_entry_end(np.concatenate([points, scope_points])):
            skipped += 1
            continue
        # The instrument's few points first: where they are in the tissue the scope's need no test.
        truth = bool(side.behind(points).any()) or bool(side.behind(scope_points).any())
        truth_count += truth
        false_free += truth and not mujoco_says
        false_collision += mujoco_says and not truth
    return CollisionAccuracy(len(configurations) - skipped, skipped, truth_count, false_free, false_collision)


class ClosedSolid:
    """Truth for a closed tissue surface (a scan's thin shell): a point is in tissue
    when it lies inside the solid (ray parity). Duck-types `SurfaceSide`."""

    def __init__(self, surface: TriangleMesh):
        import trimesh

        self.mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
        self.axis, self.extent = np.array([0.0, 0.0, 1.0]), (-np.inf, np.inf)

    def behind(self, points: np.ndarray) -> np.ndarray:
        """True where a point is inside the tissue solid."""
        return self.mesh.ray.contains_points(points)

    def wraps_around_entry_end(self, points: np.ndarray) -> bool:
        """A closed surface has no open end to reach around."""
        return False
