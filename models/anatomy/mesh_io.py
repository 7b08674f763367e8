"""Reading triangle meshes (STL, OBJ, PLY) into a :class:`TriangleMesh` in metres.

Files carry millimetres or metres (``--units``); everything returned is SI. Bad files
raise :class:`InputFileError`, bad values :class:`ParameterError`, each with a one-line
message naming the file and the problem.
"""

from __future__ import annotations

import os
from pathlib import Path
import struct

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import InputFileError, ParameterError

MESH_SUFFIXES = (".stl", ".obj", ".ply")
UNIT_SCALE = {"mm": 1.0e-3, "m": 1.0}  # file unit -> metres per unit
# A larynx (or its phantom) spans this much, bounding-box diagonal [m].
SPAN_RANGE_M = (20.0e-3, 300.0e-3)
# Faces with area below this fraction of diagonal^2 count as zero-area.
_ZERO_AREA_REL = 1.0e-14


MIN_FACES = 4  # a surface that can bound a volume; MuJoCo refuses meshes of fewer than 4 vertices
MAX_FACES = 10_000_000  # about 1 GB through decomposition and ray scenes; the shared scans have < 100,000


def check_units(units: str) -> float:
    """Metres per file unit for `units` ("mm" or "m"); ParameterError otherwise."""
    if units not in UNIT_SCALE:
        raise ParameterError(f"units {units!r} is not allowed: use 'mm' or 'm'")
    return UNIT_SCALE[units]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:200]


def _check_stl_bytes(path: Path, size: int) -> None:
    """Refuse a binary STL whose triangle count promises more bytes than the file has."""
    with path.open("rb") as f:
        head = f.read(1024)
    if size >= 84 and size == 84 + 50 * struct.unpack("<I", head[80:84])[0]:
        return  # binary, whatever its header says
    if b"\0" not in head:  # text: an ASCII STL starts with "solid"
        if head.lstrip()[:5].lower() == b"solid":
            return
        raise InputFileError(f"mesh file '{path}' is text but not an ASCII STL (no 'solid' header)")
    if size < 84:
        raise InputFileError(
            f"mesh file '{path}' is truncated: {size} bytes, a binary STL needs at least 84"
        )
    n_tri = struct.unpack("<I", head[80:84])[0]
    expected = 84 + 50 * n_tri
    if size < expected:
        raise InputFileError(
            f"mesh file '{path}' is a truncated binary STL: header promises {n_tri} "
            f"triangles ({expected} bytes), the file has {size} bytes"
        )


def _read_raw(path: Path):
    """(vertices, faces) as read by trimesh, unprocessed, in file units."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for unparsable input
        raise InputFileError(
            f"mesh file '{path}' could not be read as {path.suffix[1:].upper()}: "
            f"{_one_line(exc)}"
        ) from None
    faces = getattr(loaded, "faces", None)
    vertices = getattr(loaded, "vertices", None)
    if faces is None or vertices is None or len(faces) == 0:
        raise InputFileError(f"mesh file '{path}' has no triangles (zero faces)")
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def _clean(path: Path, vertices: np.ndarray, faces: np.ndarray):
    """Merge duplicate vertices, drop zero-area faces and unreferenced vertices."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=True)  # merges duplicate vertices
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        raise InputFileError(f"mesh file '{path}' has only zero-area faces")
    diag = float(np.linalg.norm(np.ptp(v[f].reshape(-1, 3), axis=0)))
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area > _ZERO_AREA_REL * diag**2
    if not keep.any():
        raise InputFileError(f"mesh file '{path}' has only zero-area faces")
    f = _drop_duplicate_faces(f[keep])
    if len(f) == 0:
        raise InputFileError(f"mesh file '{path}' has only duplicate faces")
    used = np.unique(f)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


def _drop_duplicate_faces(faces: np.ndarray) -> np.ndarray:
    """Keep one of faces repeated with the same winding; drop pairs of opposite winding.

    A face and its reverse form a zero-thickness fin (non-manifold edges), no surface.
    """
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    if counts.max() == 1:
        return faces
    # Orientation parity of each face relative to its sorted key: even or odd permutation.
    rolled = np.argmin(faces, axis=1)
    canon = np.stack([faces[np.arange(len(faces)), (rolled + k) % 3] for k in range(3)], 1)
    parity = canon[:, 1] > canon[:, 2]
    n_odd = np.bincount(inverse, weights=parity, minlength=len(counts))
    mixed = (n_odd > 0) & (n_odd < counts)
    first = np.zeros(len(faces), dtype=bool)
    first[np.unique(inverse, return_index=True)[1]] = True
    return faces[first & ~mixed[inverse]]


def load_mesh(path: str | os.PathLike, units: str) -> TriangleMesh:
    """Read an STL (binary or ASCII), OBJ or PLY file as one triangle mesh [m].

    units: what the file's numbers are, "mm" or "m". Duplicate vertices are merged,
    zero-area faces and unreferenced vertices dropped. The bounding-box diagonal must
    lie in 20-300 mm, else ParameterError (most likely the wrong units).
    """
    scale = check_units(units)
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"mesh file '{path}' does not exist")
    if path.is_dir():
        raise InputFileError(
            f"mesh file '{path}' is a directory, expected a file ({', '.join(MESH_SUFFIXES)})"
        )
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise InputFileError(
            f"mesh file '{path}' has suffix {suffix or '(none)'!r}; "
            f"allowed: {', '.join(MESH_SUFFIXES)}"
        )
    size = path.stat().st_size
    if size == 0:
        raise InputFileError(f"mesh file '{path}' is empty (0 bytes)")
    if suffix == ".stl":
        _check_stl_bytes(path, size)
    elif suffix == ".obj":
        with path.open("rb") as f:
            if b"\0" in f.read(1024):
                raise InputFileError(f"mesh file '{path}' is binary data, not a text OBJ")
    vertices, faces = _read_raw(path)
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise InputFileError(f"mesh file '{path}' has {bad} vertices with NaN or inf coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputFileError(f"mesh file '{path}' has face indices outside its {len(vertices)} vertices")
    if len(faces) > MAX_FACES:
        raise ParameterError(f"mesh file '{path}' has {len(faces)} faces: at most {MAX_FACES} are allowed "
                             "(decimate it first)")
    vertices, faces = _clean(path, vertices, faces)
    if len(faces) < MIN_FACES:
        raise InputFileError(f"mesh file '{path}' has {len(faces)} usable face(s) and {len(vertices)} vertices: "
                             f"a tissue surface needs at least {MIN_FACES} faces")
    vertices = vertices * scale
    span_mm = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) * 1e3
    lo, hi = (s * 1e3 for s in SPAN_RANGE_M)
    if not lo <= span_mm <= hi:
        raise ParameterError(
            f"mesh '{path.name}' spans {span_mm:.3g} mm with --units {units}; "
            f"a larynx spans {lo:.0f}-{hi:.0f} mm (wrong units?)"
        )
    return TriangleMesh(vertices=np.ascontiguousarray(vertices), faces=np.ascontiguousarray(faces))
