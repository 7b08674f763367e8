"""The target of `larynx-sim reach`: a set of faces of an anatomy's scored surface.

Three ways to name it (lengths at the edges in mm, in the mesh frame):
- a point with a radius: the point must lie within ON_SURFACE_TOLERANCE (1 mm) of the
  scored surface; the target is the patch around its closest surface point: the faces
  whose centroid lies within the radius of that point and that connect, through shared
  vertices inside that ball, to the face the point lies on (so a ball crossing a thin
  fold does not take the fold's far side), and always that face itself;
- a named region of the anatomy (the built-in phantoms label theirs: models.anatomy.surfaces
  REGION_NAMES);
- a face selection file: CSV with a `face` column of 0-based face indices of the
  scored surface, or a PLY (or STL/OBJ) mesh of the selected faces in mm (a selection
  exported from a mesh editor), each of its faces matched to the scored face with the
  same centroid within MATCH_TOLERANCE.
Every refusal is a ParameterError (or InputFileError) of one line naming the value.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
import io
import math
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from larynx_sim.models.anatomy.mesh_io import read_raw_mesh
from larynx_sim.models.anatomy.surfaces import Anatomy, TriangleMesh, closest_points_on_triangles
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.input_files import MESH_LIMIT, TEXT_LIMIT, check_input_file, read_text
from larynx_sim.models.planning.reach_params import MAX_RADIUS, ON_SURFACE_TOLERANCE

MATCH_TOLERANCE = 0.01e-3  # [m] a selected face's centroid vs the scored face's
SELECTION_SUFFIXES = (".csv", ".ply", ".stl", ".obj")


@dataclass(frozen=True)
class ReachTarget:
    """Faces (sorted, unique indices into the scored surface) and how the user named
    them (`spec`: JSON-ready, mm)."""

    faces: np.ndarray
    spec: dict

    def area(self, mesh: TriangleMesh) -> float:
        """Target area [m^2] on `mesh` (the scored surface)."""
        return float(mesh.face_areas[self.faces].sum())


def _check_point(point_mm) -> np.ndarray:
    p = np.asarray(point_mm, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"--target-mm {point_mm!r} is not allowed: must be three finite numbers X,Y,Z [mm]")
    return p * 1e-3


def _check_radius(radius_mm) -> float:
    r = float(radius_mm)
    if not (math.isfinite(r) and 0.0 < r <= MAX_RADIUS * 1e3):
        raise ParameterError(f"--radius-mm {radius_mm!r} is not allowed: must be in (0, {MAX_RADIUS * 1e3:g}] mm")
    return r * 1e-3


def _centroids(mesh: TriangleMesh) -> np.ndarray:
    return mesh.vertices[mesh.faces].mean(axis=1)


def target_from_point(mesh: TriangleMesh, point_mm, radius_mm) -> ReachTarget:
    """The patch of `mesh` [m] within `radius_mm` around the surface point nearest to
    `point_mm` (mesh frame, mm); refused when that point is more than 1 mm off the surface."""
    p, radius = _check_point(point_mm), _check_radius(radius_mm)
    tri = mesh.vertices[mesh.faces]
    centroids = tri.mean(axis=1)
    reach = float(np.linalg.norm(tri - centroids[:, None], axis=2).max())  # a face's farthest corner
    tree = cKDTree(centroids)
    near = np.array(tree.query_ball_point(p, ON_SURFACE_TOLERANCE + reach), dtype=np.int64)
    if len(near) == 0:
        raise ParameterError(f"--target-mm {_mm(p)} is off the scored surface: about {tree.query(p)[0] * 1e3:.3g} "
                             f"mm from it (the nearest face centre), farther than the {ON_SURFACE_TOLERANCE * 1e3:g} "
                             "mm allowed (pick a point on the surface, mesh frame mm)")
    points = closest_points_on_triangles(p, tri[near])
    d = np.linalg.norm(points - p, axis=1)
    k = int(np.argmin(d))
    closest, distance, seed = points[k], float(d[k]), int(near[k])
    if distance > ON_SURFACE_TOLERANCE:
        raise ParameterError(f"--target-mm {_mm(p)} is off the scored surface: {distance * 1e3:.3g} mm from it, "
                             f"farther than the {ON_SURFACE_TOLERANCE * 1e3:g} mm allowed (pick a point on the "
                             "surface, mesh frame mm)")
    ball = np.union1d(tree.query_ball_point(closest, radius), [seed]).astype(np.int64)
    faces = _connected_to(mesh.faces[ball], ball, seed)
    spec = {"kind": "point", "point_mm": _mm(p), "surface_point_mm": _mm(closest),
            "off_surface_mm": round(distance * 1e3, 6), "radius_mm": round(radius * 1e3, 9)}
    return ReachTarget(faces=faces, spec=spec)


def _connected_to(faces: np.ndarray, ids: np.ndarray, seed: int) -> np.ndarray:
    """The ids (sorted) of the faces connected to face `seed` through shared vertices,
    among `faces` (k, 3) with indices `ids` (k,)."""
    k = len(ids)
    owner = np.repeat(np.arange(k), 3)
    vertex = faces.reshape(-1)
    # Faces and vertices as one bipartite graph: face i joins vertex j it uses.
    _, vertex_id = np.unique(vertex, return_inverse=True)
    n = k + int(vertex_id.max()) + 1
    graph = coo_matrix((np.ones(len(owner)), (owner, k + vertex_id)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    start = int(np.flatnonzero(ids == seed)[0])
    return np.sort(ids[label[:k] == label[start]])


def target_from_region(anatomy: Anatomy, name: str) -> ReachTarget:
    """The scored faces of `anatomy` labelled `name`."""
    if anatomy.scored_regions is None:
        raise ParameterError(f"--region {name!r} is not allowed: anatomy {anatomy.name} has no named regions "
                             "(the built-in phantoms have; give --target-mm or --faces)")
    if name not in anatomy.region_names:
        raise ParameterError(f"--region {name!r} is not allowed: unknown region; known: "
                             f"{', '.join(anatomy.region_names)}")
    faces = np.flatnonzero(np.asarray(anatomy.scored_regions) == anatomy.region_names.index(name))
    if len(faces) == 0:
        raise ParameterError(f"--region {name!r} selects no faces of anatomy {anatomy.name}: the selection is empty")
    return ReachTarget(faces=faces.astype(np.int64), spec={"kind": "region", "region": name})


def _faces_from_csv(path: Path, n_faces: int) -> np.ndarray:
    text = read_text(path, "face selection")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or "face" not in [cell.strip() for cell in rows[0]]:
        raise InputFileError(f"face selection '{path}' has no header with a 'face' column (0-based face indices)")
    column = [cell.strip() for cell in rows[0]].index("face")
    faces = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        cell = row[column].strip() if column < len(row) else ""
        try:
            value = int(cell)
        except ValueError:
            raise InputFileError(f"face selection '{path}' line {line}: face {cell!r} is not an integer") from None
        if not 0 <= value < n_faces:
            raise ParameterError(f"face selection '{path}' line {line}: face {value} is not allowed: the scored "
                                 f"surface has faces 0..{n_faces - 1}")
        faces.append(value)
    return np.asarray(faces, dtype=np.int64)


def _faces_from_mesh(path: Path, mesh: TriangleMesh) -> np.ndarray:
    vertices, faces = read_raw_mesh(path)  # at most MESH_LIMIT bytes, a named problem of the file
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputFileError(f"face selection '{path}' has face indices outside its {len(vertices)} vertices")
    with np.errstate(all="ignore"):  # 1e300 mm overflows: refused just below
        selected = vertices[faces].mean(axis=1) * 1e-3  # mm -> m
    if not np.all(np.isfinite(selected)):
        raise InputFileError(f"face selection '{path}' has non-finite vertices")
    distance, index = cKDTree(_centroids(mesh)).query(selected)
    unmatched = int(np.count_nonzero(distance > MATCH_TOLERANCE))
    if unmatched:
        raise ParameterError(f"face selection '{path}': {unmatched} of its {len(selected)} faces match no face of "
                             f"the scored surface (centroids within {MATCH_TOLERANCE * 1e3:g} mm): it must be a "
                             "selection of this anatomy's scored surface, in mm")
    return index.astype(np.int64)


def target_from_file(mesh: TriangleMesh, path) -> ReachTarget:
    """The faces of `mesh` a selection file names (module docstring: CSV or mesh)."""
    path = Path(path)
    check_input_file(path, "face selection", TEXT_LIMIT if path.suffix.lower() == ".csv" else MESH_LIMIT)
    if path.suffix.lower() not in SELECTION_SUFFIXES:
        raise ParameterError(f"--faces '{path}' is not allowed: must be one of {', '.join(SELECTION_SUFFIXES)}")
    if path.suffix.lower() == ".csv":
        faces = _faces_from_csv(path, len(mesh.faces))
    else:
        faces = _faces_from_mesh(path, mesh)
    if len(faces) == 0:
        raise ParameterError(f"--faces '{path}' selects no faces: the selection is empty")
    return ReachTarget(faces=np.unique(faces), spec={"kind": "faces", "file": str(path)})


def _mm(point_m: np.ndarray) -> list[float]:
    return [round(float(v) * 1e3, 6) for v in point_m]
