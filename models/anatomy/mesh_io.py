"""Reading triangle meshes (STL, OBJ, PLY) into a :class:`TriangleMesh` in metres.

Files carry millimetres or metres (``--units``); everything returned is SI. Bad files
raise :class:`InputFileError`, bad values :class:`ParameterError`, each with a one-line
message naming the file and the problem.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import warnings

import numpy as np

from larynx_sim.models.anatomy.stl_file import read_stl_file
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import InputFileError, InternalError, ParameterError
from larynx_sim.models.files.input_files import MESH_LIMIT, check_input_file, read_bytes

MESH_SUFFIXES = (".stl", ".obj", ".ply")
UNIT_SCALE = {"mm": 1.0e-3, "m": 1.0}  # file unit -> metres per unit
# A larynx (or its phantom) spans this much, bounding-box diagonal [m].
SPAN_RANGE_M = (20.0e-3, 300.0e-3)
# Faces with area below this fraction of diagonal^2 count as zero-area.
_ZERO_AREA_REL = 1.0e-14


MIN_FACES = 4  # a surface that can bound a volume; MuJoCo refuses meshes of fewer than 4 vertices
# Largest mesh: 2 million faces (20 times the largest shared scan, < 100,000), about 1 GB
# while it is read and cleaned; the file itself is at most MESH_LIMIT bytes.
MAX_FACES = 2_000_000
def check_units(units: str) -> float:
    """Metres per file unit for `units` ("mm" or "m"); ParameterError otherwise."""
    if units not in UNIT_SCALE:
        raise ParameterError(f"units {units!r} is not allowed: use 'mm' or 'm'")
    return UNIT_SCALE[units]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:200]


def read_raw_mesh(path: Path):
    """(vertices, faces) in file units, unprocessed: STL by models.anatomy.stl_file, OBJ
    and PLY by trimesh, from at most MESH_LIMIT bytes."""
    if path.suffix.lower() == ".stl":
        return read_stl_file(path, MESH_LIMIT)
    data = read_bytes(path, "mesh file", MESH_LIMIT)
    if path.suffix.lower() == ".obj" and b"\0" in data[:1024]:
        raise InputFileError(f"mesh file '{path}' is binary data, not a text OBJ")
    import trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trimesh's and numpy's notes on a bad file: the error says it
            loaded = trimesh.load(io.BytesIO(data), file_type=path.suffix[1:].lower(), force="mesh", process=False)
    except ImportError as exc:  # a reader's optional dependency: our installation's fault, not the file's
        raise InternalError(f"reading {path.suffix[1:].upper()} needs the Python module {exc.name!r}, which is "
                            f"not installed ({_one_line(exc)})") from None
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


def _check_span(path: Path, vertices: np.ndarray, units: str) -> None:
    """ParameterError unless the bounding box of `vertices` [m] spans a larynx."""
    span_mm = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) * 1e3
    lo, hi = (s * 1e3 for s in SPAN_RANGE_M)
    if not lo <= span_mm <= hi:
        raise ParameterError(
            f"mesh '{path.name}' spans {span_mm:.3g} mm with --units {units}; "
            f"a larynx spans {lo:.0f}-{hi:.0f} mm (wrong units?)"
        )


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

    units: what the file's numbers are, "mm" or "m". At most MESH_LIMIT bytes
    (models.files.input_files) and MAX_FACES faces. Duplicate vertices are merged,
    zero-area faces and unreferenced vertices dropped. The bounding-box diagonal must
    lie in 20-300 mm, else ParameterError (most likely the wrong units), checked before
    any arithmetic on the coordinates (1e30 mm would overflow it).
    """
    scale = check_units(units)
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_dir() and path.exists() and suffix not in MESH_SUFFIXES:
        raise InputFileError(
            f"mesh file '{path}' has suffix {suffix or '(none)'!r}; "
            f"allowed: {', '.join(MESH_SUFFIXES)}"
        )
    check_input_file(path, "mesh file", MESH_LIMIT)
    if path.is_file() and path.stat().st_size == 0:
        raise InputFileError(f"mesh file '{path}' is empty (0 bytes)")
    vertices, faces = read_raw_mesh(path)
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise InputFileError(f"mesh file '{path}' has {bad} vertices with NaN or inf coordinates")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputFileError(f"mesh file '{path}' has face indices outside its {len(vertices)} vertices")
    if len(faces) > MAX_FACES:
        raise ParameterError(f"mesh file '{path}' has {len(faces)} faces: at most {MAX_FACES} are allowed "
                             "(decimate it first)")
    _check_span(path, vertices[np.unique(faces)] * scale, units)
    vertices, faces = _clean(path, vertices, faces)
    if len(faces) < MIN_FACES:
        raise InputFileError(f"mesh file '{path}' has {len(faces)} usable face(s) and {len(vertices)} vertices: "
                             f"a tissue surface needs at least {MIN_FACES} faces")
    vertices = vertices * scale
    _check_span(path, vertices, units)
    return TriangleMesh(vertices=np.ascontiguousarray(vertices), faces=np.ascontiguousarray(faces))
