"""The airway wall as a triangle surface: marching cubes, smoothing that keeps the
volume, decimation to a target edge length.

- Marching cubes (scikit-image, Lewiner) on the chosen component's box: from a CT, the
  Hounsfield field at the threshold, with every other air voxel raised above it, so
  the surface is the component's wall at sub-voxel precision; from a label map, the
  component's 0/1 mask at 1/2. The tube stays open where the airway leaves the image
  through its superior and inferior faces (those are not airway wall).
- Taubin's lambda-mu smoothing (Taubin 1995: a shrinking Laplacian step then an
  inflating one, so the volume stays), boundary vertices held, which removes the
  voxel staircase (3 mm slices leave a strong one) without thinning the airway.
- Quadric decimation (fast-simplification, the library trimesh uses) to faces of about
  `edge_mm` (equilateral: area sqrt(3)/4 edge^2), where the surface is finer.

Returned in RAS [m] (models.ct.volume: RAS like 3D Slicer's STL export).
"""

from __future__ import annotations

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.ct.airway import AirwayComponent
from larynx_sim.models.ct.volume import CtVolume
from larynx_sim.models.errors import InputFileError, ParameterError

EDGE_RANGE_MM = (0.2, 5.0)
TAUBIN = (0.5, -0.53, 20)  # lambda, mu, iterations: a pass band near k_PB = 0.1 (Taubin 1995)
_RAISED = 1000.0  # [HU] above the threshold: air of other components, which must not make a surface


def check_edge(edge_mm: float) -> float:
    value = float(edge_mm)
    if not (np.isfinite(value) and EDGE_RANGE_MM[0] <= value <= EDGE_RANGE_MM[1]):
        raise ParameterError(f"--edge-mm {edge_mm!r} is not allowed: must be in [{EDGE_RANGE_MM[0]:g}, "
                             f"{EDGE_RANGE_MM[1]:g}] mm")
    return value


def _field_from_ct(ct: CtVolume, airway: AirwayComponent, threshold_hu: float) -> np.ndarray:
    field = np.asarray(ct.voxels[airway.box], dtype=np.float32).copy()
    other_air = (field < threshold_hu) & ~airway.mask
    field[other_air] = threshold_hu + _RAISED
    return field


def _open_ends(ct: CtVolume, airway: AirwayComponent) -> list[tuple[int, int]]:
    """(array axis, 0 or -1) of the box faces on the volume's superior and inferior faces."""
    axis = 2 - ct.superior_axis
    ends = []
    if airway.box[axis].start == 0:
        ends.append((axis, 0))
    if airway.box[axis].stop == ct.voxels.shape[axis]:
        ends.append((axis, -1))
    return ends


def _pad_closed(field: np.ndarray, solid_value: float,
                open_ends: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """The field padded by one voxel of tissue on every face but the open ends (the
    airway's wall closes there), and the index offset that adds."""
    pad = [[1, 1], [1, 1], [1, 1]]
    for axis, end in open_ends:
        pad[axis][0 if end == 0 else 1] = 0
    offset = np.array([p[0] for p in pad], dtype=float)
    return np.pad(field, pad, constant_values=solid_value), offset


def marching_cubes_surface(ct: CtVolume, airway: AirwayComponent, threshold_hu: float | None) -> TriangleMesh:
    """The raw marching-cubes wall of the component [m, RAS]; threshold None: from its mask."""
    from skimage.measure import marching_cubes

    if threshold_hu is None:
        field, level, solid = airway.mask.astype(np.float32), 0.5, 0.0
        # the mask is 1 in the air: flip so that tissue is high, as in a CT
        field = 1.0 - field
        solid = 1.0
    else:
        field, level, solid = _field_from_ct(ct, airway, threshold_hu), float(threshold_hu), threshold_hu + _RAISED
    padded, offset = _pad_closed(field, solid, _open_ends(ct, airway))
    try:
        verts, faces, _, _ = marching_cubes(padded, level=level, allow_degenerate=False)
    except (ValueError, RuntimeError) as exc:
        raise InputFileError(f"no airway surface could be made: {' '.join(str(exc).split())}") from None
    start = np.array([s.start for s in airway.box], dtype=float)
    kji = verts + start - offset
    ras_mm = ct.index_to_ras(kji[:, ::-1])
    return TriangleMesh(vertices=ras_mm * 1e-3, faces=np.ascontiguousarray(faces[:, ::-1], dtype=np.int64))


def _adjacency(n: int, faces: np.ndarray):
    from scipy.sparse import coo_matrix

    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1]])
    matrix = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    matrix.data[:] = 1.0
    return matrix


def boundary_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: vertices on an edge that belongs to one face only."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    out = np.zeros(n, dtype=bool)
    out[unique[counts == 1].ravel()] = True
    return out


def taubin_smooth(mesh: TriangleMesh, lam: float = TAUBIN[0], mu: float = TAUBIN[1],
                  iterations: int = TAUBIN[2]) -> TriangleMesh:
    """Taubin's lambda-mu smoothing with uniform weights, boundary vertices held."""
    v = np.asarray(mesh.vertices, dtype=np.float64).copy()
    adjacency = _adjacency(len(v), mesh.faces)
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    free = (~boundary_vertices(mesh.faces, len(v)) & (degree > 0))[:, None]
    inverse = 1.0 / np.maximum(degree, 1.0)
    for _ in range(iterations):
        for factor in (lam, mu):
            laplacian = adjacency @ v * inverse[:, None] - v
            v = v + np.where(free, factor * laplacian, 0.0)
    return TriangleMesh(vertices=v, faces=mesh.faces)


def decimate(mesh: TriangleMesh, edge: float) -> TriangleMesh:
    """Quadric decimation to faces of about `edge` [m] where the mean edge is shorter."""
    import trimesh

    target = int(np.ceil(mesh.face_areas.sum() / (np.sqrt(3.0) / 4.0 * edge ** 2)))
    if target >= 0.8 * len(mesh.faces):
        return mesh
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    out = tm.simplify_quadric_decimation(face_count=max(target, 4))
    return TriangleMesh(vertices=np.asarray(out.vertices, dtype=np.float64),
                        faces=np.asarray(out.faces, dtype=np.int64))


def largest_part(mesh: TriangleMesh) -> TriangleMesh:
    """The connected part with the most faces (marching cubes leaves specks where a
    voxel of the component only touches the others at an edge)."""
    import trimesh

    labels = trimesh.graph.connected_component_labels(
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).face_adjacency, len(mesh.faces))
    keep = labels == np.argmax(np.bincount(labels))
    faces = mesh.faces[keep]
    used = np.unique(faces)
    remap = np.full(len(mesh.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriangleMesh(vertices=mesh.vertices[used], faces=remap[faces])


def airway_surface(ct: CtVolume, airway: AirwayComponent, threshold_hu: float | None, edge_mm: float) -> TriangleMesh:
    """The airway wall [m, RAS]: marching cubes, its largest part, Taubin smoothing,
    decimation to `edge_mm` (module doc). threshold_hu None: from the component's mask."""
    edge = check_edge(edge_mm) * 1e-3
    raw = largest_part(marching_cubes_surface(ct, airway, threshold_hu))
    return decimate(taubin_smooth(raw), edge)
