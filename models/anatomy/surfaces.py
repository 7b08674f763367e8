"""An anatomy: the tissue surfaces of one larynx and where the endoscope enters.

All lengths in metres, in the mesh frame. Loading from files lives in
`models.anatomy.loader`; the built-in procedural phantoms in `models.anatomy.phantom`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import hashlib

import numpy as np

from larynx_sim.models.errors import ParameterError

# Region labels of the scored surface, in a fixed order (index = label value).
REGION_NAMES = (
    "supraglottis",
    "false_folds",
    "ventricles",
    "vocal_folds_superior",
    "vocal_folds_inferior",
    "subglottis",
)


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle surface: vertices (V, 3) float64 [m], faces (F, 3) int64 (indices)."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def face_areas(self) -> np.ndarray:
        """Area of every face [m^2]."""
        v = self.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corners [m]."""
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def digest(self) -> str:
        """SHA-256 of the vertex and face arrays (little-endian float64 / int64)."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype="<i8").tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class Anatomy:
    """One larynx.

    name: identifier printed in tables (`phantom-1`, `larynx3_c1`, a file stem).
    tissue: the whole tissue surface (may be open, or a thin closed shell).
    scored: the surface scored for coverage (`tissue_cropped`, else the tissue itself).
    scored_regions: (F_scored,) int8 region label per scored face, indices into
        `region_names`, or None where the anatomy has no regions.
    entry_point: where the endoscope tip is at zero advance and zero curvature [m].
    entry_direction: unit vector of the endoscope axis there, pointing into the airway.
    start_configuration: q of the `start` keyframe, SI (see sim.scene.configuration).
    fiducials: (4, 3) registration points [m], or None.
    source: where it came from (a path or `built-in`), for the outputs.
    """

    name: str
    tissue: TriangleMesh
    scored: TriangleMesh
    entry_point: np.ndarray
    entry_direction: np.ndarray
    scored_regions: np.ndarray | None = None
    region_names: tuple[str, ...] = REGION_NAMES
    start_configuration: np.ndarray = field(default_factory=lambda: np.zeros(6))
    fiducials: np.ndarray | None = None
    source: str = "built-in"


def face_mask(values: np.ndarray, n_faces: int, name: str = "covered") -> np.ndarray:
    """(F,) bool from a bool array or a 0/1 integer array; ParameterError otherwise."""
    arr = np.asarray(values)
    if arr.shape != (n_faces,):
        raise ParameterError(f"{name} has shape {arr.shape}: must be ({n_faces},), one per face")
    if arr.dtype != np.bool_:
        if not np.issubdtype(arr.dtype, np.integer) or not np.isin(arr, (0, 1)).all():
            raise ParameterError(f"{name} has dtype {arr.dtype}: must be bool (or 0/1 integers)")
    return arr.astype(bool)


def closest_points_on_triangles(point: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(n, 3) closest point on each triangle `tri` (n, 3, 3) to `point`: one point (3,)
    for every triangle, or one per triangle (n, 3); any units (Ericson, Real-Time
    Collision Detection 5.1.5, vectorised)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, point - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = point - b, point - c
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    out = a + v_in[:, None] * ab + w_in[:, None] * ac  # inside the face
    # The Voronoi regions of the edges and vertices, later ones overriding earlier ones
    # where they are exclusive (each test below only holds in its own region).
    cases = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[:, None] * (c - b)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[:, None] * ac),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[:, None] * ab),
        ((d6 >= 0) & (d5 <= d6), c),
        ((d3 >= 0) & (d4 <= d3), b),
        ((d1 <= 0) & (d2 <= 0), a),
    ]
    for where, value in cases:
        out = np.where(where[:, None], value, out)
    return out
