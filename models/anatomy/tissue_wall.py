"""Closing an open airway surface into a solid tissue wall for collision hulls.

A cropped scan is an open tube: one layer of triangles with the airway on one side.
Collision decomposition needs a closed solid, so the surface is offset away from the
air by a wall thickness and the two layers are stitched along every boundary loop.
A surface that is already closed (a thin shell) is the wall itself.
"""

from __future__ import annotations

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import ParameterError

_N_RAYS = 400  # rays cast from the lumen point to find the air side


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """(B, 2) directed edges (as wound in their face) that belong to one face only."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, inverse, counts = np.unique(
        np.sort(edges, axis=1), axis=0, return_inverse=True, return_counts=True
    )
    return edges[counts[inverse.ravel()] == 1]


def manifold_faces(faces: np.ndarray) -> np.ndarray:
    """The faces without those that make an edge shared by more than two faces (scans
    have a few): of the faces on such an edge, the first two (by index) stay."""
    faces = np.asarray(faces, dtype=np.int64)
    keep = np.ones(len(faces), dtype=bool)
    while True:
        idx = np.flatnonzero(keep)
        edges = np.sort(np.concatenate([faces[idx][:, [0, 1]], faces[idx][:, [1, 2]], faces[idx][:, [2, 0]]]), axis=1)
        owner = np.tile(idx, 3)
        _, inverse, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        crowded = np.flatnonzero(counts[inverse] > 2)
        if len(crowded) == 0:
            return faces[keep]
        order = crowded[np.lexsort((owner[crowded], inverse[crowded]))]
        first = np.r_[True, inverse[order][1:] != inverse[order][:-1]]
        rank = np.arange(len(order)) - np.maximum.accumulate(np.where(first, np.arange(len(order)), 0))
        keep[owner[order[rank >= 2]]] = False


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5.0**0.5) * i
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _orient_toward_air(tm, lumen_point: np.ndarray) -> np.ndarray:
    """Faces wound so that each connected part's normals point into the air."""
    import trimesh

    dirs = fibonacci_directions(_N_RAYS)
    origins = np.repeat(lumen_point[None, :], len(dirs), axis=0)
    hit = tm.ray.intersects_first(ray_origins=origins, ray_directions=dirs)
    ok = hit >= 0
    if not ok.any():
        raise ParameterError(
            f"lumen point {np.round(lumen_point * 1e3, 3).tolist()} mm sees no part of the "
            "surface: it must lie inside the airway"
        )
    # Facing the ray (dot < 0) means the normal points back toward the air.
    facing = -np.einsum("ij,ij->i", tm.face_normals[hit[ok]], dirs[ok])
    labels = trimesh.graph.connected_component_labels(tm.face_adjacency, len(tm.faces))
    votes = np.bincount(labels[hit[ok]], weights=np.sign(facing), minlength=labels.max() + 1)
    # Parts that no ray reaches: the normal should point, on average, toward the point.
    to_point = lumen_point[None, :] - tm.triangles_center
    fallback = np.bincount(
        labels, weights=np.einsum("ij,ij->i", tm.face_normals, to_point) * tm.area_faces
    )
    hits_per_part = np.bincount(labels[hit[ok]], minlength=labels.max() + 1)
    score = np.where(hits_per_part > 0, votes, fallback)
    faces = np.asarray(tm.faces).copy()
    flip = score[labels] < 0
    faces[flip] = faces[flip][:, ::-1]
    return faces


def _room_behind(tm, normals: np.ndarray, thickness: float) -> np.ndarray:
    """(V,) offset per vertex [m]: `thickness`, but at most half the way to the surface
    met behind the vertex (thin folds, tight ridges), so the layers never cross."""
    eps = 1e-3 * thickness
    origins = np.asarray(tm.vertices) - eps * normals
    locations, ray, _ = tm.ray.intersects_location(origins, -normals, multiple_hits=False)
    room = np.full(len(origins), thickness)
    if len(ray):
        gap = np.linalg.norm(locations - origins[ray], axis=1) + eps
        room[ray] = np.minimum(thickness, 0.5 * gap)
    return room


def build_tissue_wall(
    mesh: TriangleMesh, lumen_point, thickness: float = 1.0e-3
) -> TriangleMesh:
    """A closed, outward-wound solid wall [m] behind an open airway surface.

    mesh: the airway surface [m]; returned unchanged if it has no boundary edges. Faces
        that make an edge non-manifold (shared by three or more) are left out of the
        wall (`manifold_faces`), so that its layers can be stitched shut.
    lumen_point: (3,) a point inside the airway [m], e.g. the endoscope entry point.
    thickness: how far the second layer lies behind the surface, away from the air [m];
        less where another part of the surface lies closer than 2 x thickness behind.
    The first V vertices of the result are the input's (the air side), the next V the
    offset layer; side quads stitch every boundary loop.
    """
    import trimesh

    thickness = float(thickness)
    if not np.isfinite(thickness) or thickness <= 0.0:
        raise ParameterError(f"wall thickness {thickness!r} m is not allowed: must be > 0")
    lumen_point = np.asarray(lumen_point, dtype=np.float64).reshape(-1)
    if lumen_point.shape != (3,) or not np.isfinite(lumen_point).all():
        raise ParameterError(f"lumen point {lumen_point.tolist()} must be 3 finite numbers [m]")
    faces = manifold_faces(mesh.faces)
    if len(boundary_edges(faces)) == 0 and len(faces) == len(mesh.faces):
        return mesh
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    tm = trimesh.Trimesh(vertices, faces, process=False)
    trimesh.repair.fix_winding(tm)
    faces = _orient_toward_air(tm, lumen_point)
    tm = trimesh.Trimesh(vertices, faces, process=False)
    normals = np.asarray(tm.vertex_normals)  # unit, pointing into the air
    n = len(vertices)
    offset = vertices - _room_behind(tm, normals, thickness)[:, None] * normals
    edges = boundary_edges(faces)  # a -> b as wound in the air-side layer
    a, b = edges[:, 0], edges[:, 1]
    sides = np.concatenate([np.column_stack([b, a, a + n]), np.column_stack([b, a + n, b + n])])
    wall_faces = np.concatenate([faces, faces[:, ::-1] + n, sides])
    return TriangleMesh(
        vertices=np.concatenate([vertices, offset]), faces=wall_faces.astype(np.int64)
    )
