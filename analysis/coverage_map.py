"""Coverage results on disk: a per-face PLY map (written and read back), CSV tables and
area summaries.

The PLY map opens in MeshLab and ParaView: vertices in millimetres (stated in a header
comment), one face element with `vertex_indices`, the per-face scalars `hits` and
`covered`, `quality` (= hits; MeshLab reads it as face quality) and a per-face colour
(both programs show it; ParaView's PLY reader and MeshLab skip `hits` and `covered`,
which plyfile reads; trimesh keeps them only in private metadata, hence
`read_coverage_ply`). plyfile writes and reads the map (binary little-endian out; binary
of either byte order or ascii in). Every file is written to a temporary file in the
target folder and renamed into place, so nothing is half-written. Inside, everything is SI.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping, Sequence
import csv
from dataclasses import dataclass
import io
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement, PlyListProperty, PlyParseError

from larynx_sim.models.anatomy.surfaces import TriangleMesh, face_mask
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_bytes
from larynx_sim.models.files.input_files import MESH_LIMIT, read_bytes
from larynx_sim.models.units import M_PER_MM

CM2_PER_M2 = 1.0e4  # 1 m^2 = (100 cm)^2
JOBS = "jobs"  # a sweep folder's per-job files, DIR/jobs/<key>.json, each with its `face_map`
# Face colours of the PLY map [0-255]: covered faces green, the rest tissue pink
# (models.anatomy.tissue_spec.TISSUE_RGBA, 0.85 0.55 0.52).
COVERED_RGB = (40, 190, 70)
TISSUE_RGB = (217, 140, 133)

_PLY_COMMENTS = ("larynx-sim coverage map",
                 "units: vertex coordinates x y z in millimetres (mm)",
                 "hits: laser hits per face; covered: 1 if the face counts as covered",
                 "quality: hits again, as float, read by MeshLab as face quality",
                 "red green blue: covered faces green, the others tissue pink")
_PLY_VERTEX_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
_PLY_FACE_FIELDS = [("vertex_indices", "<i4", (3,)), ("hits", "<i4"), ("covered", "u1"),
                    ("quality", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
# The incidence counts of a coverage run (analysis.coverage_estimate), where the map has them.
_INCIDENCE_COMMENT = ("configs: configurations whose laser reached the face; counted: of those, the ones "
                      "that count under the run's protocol")
_INCIDENCE_FIELDS = [("configs", "<i4"), ("counted", "<i4")]


@dataclass(frozen=True)
class CoverageMap:
    """A coverage map read back: vertices (V, 3) [m], faces (F, 3) vertex indices, hits
    (F,) integers, covered (F,) bool; quality (F,) float, rgb (F, 3) uint8 [0-255] and
    the incidence counts configs and counted (F,) integers as stored, None where the file
    has none."""

    vertices: np.ndarray
    faces: np.ndarray
    hits: np.ndarray
    covered: np.ndarray
    quality: np.ndarray | None
    rgb: np.ndarray | None
    configs: np.ndarray | None = None
    counted: np.ndarray | None = None


def _face_counts(values: np.ndarray, n_faces: int, name: str = "hits") -> np.ndarray:
    arr = np.asarray(values)
    if arr.shape != (n_faces,):
        raise ParameterError(f"{name} has shape {arr.shape}: must be ({n_faces},), one per face")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ParameterError(f"{name} has dtype {arr.dtype}: must be integers")
    if arr.size and (arr.min() < 0 or arr.max() > np.iinfo(np.int32).max):
        raise ParameterError(f"{name} range [{arr.min()}, {arr.max()}] is not allowed: "
                             f"must be 0 to {np.iinfo(np.int32).max}")
    return arr.astype("<i4")


def _face_records(mesh: TriangleMesh, hits: np.ndarray, covered: np.ndarray,
                  incidence: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The (F,) records of the PLY face element, checked."""
    n_faces = len(mesh.faces)
    hits32 = _face_counts(hits, n_faces)
    mask = face_mask(covered, n_faces)
    faces = np.asarray(mesh.faces)
    if faces.size and (faces.min() < 0 or faces.max() >= len(mesh.vertices)):
        raise ParameterError(f"mesh faces index vertices {faces.min()}..{faces.max()}: "
                             f"must be 0..{len(mesh.vertices) - 1}")
    body = np.zeros(n_faces, dtype=_PLY_FACE_FIELDS + (_INCIDENCE_FIELDS if incidence is not None else []))
    body["vertex_indices"] = faces
    body["hits"] = hits32
    body["covered"] = mask
    body["quality"] = hits32  # MeshLab's per-face quality: colour or filter by hits there
    rgb = np.where(mask[:, None], COVERED_RGB, TISSUE_RGB).astype("u1")
    body["red"], body["green"], body["blue"] = rgb.T
    if incidence is not None:
        for (name, _), values in zip(_INCIDENCE_FIELDS, incidence):
            body[name] = _face_counts(values, n_faces, name)
    return body


def coverage_ply(mesh: TriangleMesh, hits: np.ndarray, covered: np.ndarray,
                 incidence: tuple[np.ndarray, np.ndarray] | None = None) -> PlyData:
    """The coverage map of `mesh` [m] as plyfile data: vertices [mm] float32, the face
    fields of the module docstring, binary little-endian; `incidence` (configs, counted),
    (F,) integers each, adds those two face fields."""
    faces = _face_records(mesh, hits, covered, incidence)
    vertices = np.zeros(len(mesh.vertices), dtype=_PLY_VERTEX_DTYPE)
    vertices_mm = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3) / M_PER_MM
    vertices["x"], vertices["y"], vertices["z"] = vertices_mm.T
    return PlyData([PlyElement.describe(vertices, "vertex"),
                    PlyElement.describe(faces, "face", len_types={"vertex_indices": "u1"},
                                        val_types={"vertex_indices": "i4"})],
                   text=False, byte_order="<",
                   comments=list(_PLY_COMMENTS) + ([_INCIDENCE_COMMENT] if incidence is not None else []))


def _packed_body(element: PlyElement) -> bytes:
    """`element`'s binary little-endian body, as plyfile writes it, in one array.

    plyfile writes an element with a list property row by row in Python (3.6 s for
    phantom-1's 38,400 faces); our lists all have one length, so count and items pack
    into a fixed record, built from plyfile's own property types."""
    fields, columns = [], {}
    for prop in element.properties:
        column = np.asarray(element.data[prop.name])
        if isinstance(prop, PlyListProperty):
            count_t, item_t = prop.list_dtype("<")
            fields += [(f"{prop.name} count", count_t), (prop.name, item_t, column.shape[1:])]
            columns[f"{prop.name} count"] = column.shape[1]
        else:
            fields.append((prop.name, prop.dtype("<")))
        columns[prop.name] = column
    packed = np.empty(element.count, dtype=fields)
    for name, column in columns.items():
        packed[name] = column
    return packed.tobytes()


def coverage_ply_bytes(mesh: TriangleMesh, hits: np.ndarray, covered: np.ndarray,
                       incidence: tuple[np.ndarray, np.ndarray] | None = None) -> bytes:
    """The bytes of `coverage_ply(...)` written by plyfile (header by plyfile, body packed)."""
    ply = coverage_ply(mesh, hits, covered, incidence)
    return (ply.header + "\n").encode("ascii") + b"".join(_packed_body(e) for e in ply.elements)


def write_coverage_ply(path: str | Path, mesh: TriangleMesh, hits: np.ndarray,
                       covered: np.ndarray, incidence: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """Write the per-face coverage map of `mesh` [m] to `path` as a binary PLY [mm].

    hits: (F,) non-negative integers; covered: (F,) bool; incidence: (configs, counted),
    the run's incidence counts, (F,) non-negative integers each, or None. Returns the path."""
    return atomic_write_bytes(path, coverage_ply_bytes(mesh, hits, covered, incidence))


def write_coverage_csv(path: str | Path, rows: Sequence[Mapping[str, object]],
                       columns: Sequence[str]) -> Path:
    """Write `rows` under the header `columns` to `path` (UTF-8, one line per row).

    A key missing from a row leaves its cell empty; a key not in `columns` is an error.
    Values are str()-ed (floats keep their full repr). Returns the path."""
    columns = list(columns)
    if not columns or len(set(columns)) != len(columns):
        raise ParameterError(f"columns {columns!r} are not allowed: must be non-empty and unique")
    for i, row in enumerate(rows):
        extra = [key for key in row if key not in columns]
        if extra:
            raise ParameterError(f"row {i} has keys {extra!r} that are not in columns {columns!r}")
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return atomic_write_bytes(path, text.getvalue().encode("utf-8"))


def coverage_areas(mesh: TriangleMesh, covered: np.ndarray, regions: np.ndarray | None = None,
                   region_names: Sequence[str] = ()) -> dict:
    """Covered and scored areas of `mesh` [cm^2], in total and per region.

    regions: (F,) labels, indices into `region_names`, or None. Returns `area_cm2`
    (covered), `scored_area_cm2` (all faces), `faces_reached` (covered faces) and
    `regions`: {name: {"area_cm2", "scored_area_cm2"}} ({} without regions)."""
    mask = face_mask(covered, len(mesh.faces))
    area = mesh.face_areas * CM2_PER_M2
    result = {"area_cm2": float(area[mask].sum()), "scored_area_cm2": float(area.sum()),
              "faces_reached": int(mask.sum()), "regions": {}}
    if regions is None:
        return result
    labels = np.asarray(regions)
    names = tuple(region_names)
    if labels.shape != mask.shape or not np.issubdtype(labels.dtype, np.integer):
        raise ParameterError(f"regions has shape {labels.shape} and dtype {labels.dtype}: "
                             f"must be ({len(mask)},) integers")
    if labels.size and (labels.min() < 0 or labels.max() >= len(names)):
        raise ParameterError(f"region labels {labels.min()}..{labels.max()} are not allowed: "
                             f"must index region_names ({len(names)} names)")
    scored = np.bincount(labels, weights=area, minlength=len(names))
    reached = np.bincount(labels[mask], weights=area[mask], minlength=len(names))
    result["regions"] = {name: {"area_cm2": float(reached[i]), "scored_area_cm2": float(scored[i])}
                         for i, name in enumerate(names)}
    return result


def _read_ply(path: str | Path) -> PlyData:
    """The PLY at `path` (binary or ascii), triangle lists read fast; InputFileError if unreadable."""
    source = str(path)
    data = read_bytes(path, "coverage map", MESH_LIMIT)
    try:
        return PlyData.read(io.BytesIO(data), known_list_len={"face": {"vertex_indices": 3}})
    except (PlyParseError, ValueError, EOFError) as exc:
        raise InputFileError(f"{source}: not a readable triangle PLY ({exc})") from None


def _face_field(ply: PlyData, name: str, source: str, required: bool = True) -> np.ndarray | None:
    """The per-face property `name` as a plain array (None if absent and not required)."""
    face = ply["face"] if "face" in ply else None
    if face is None or name not in face.data.dtype.names:
        if not required:
            return None
        raise InputFileError(f"{source}: no per-face {name!r} property (a coverage map from "
                             "`larynx-sim coverage` has one)")
    return np.array(face[name])


def _triangles(values: np.ndarray, source: str) -> np.ndarray:
    """(F, 3) int64 vertex indices from a fixed-length (binary) or per-row (ascii) list."""
    if values.dtype == object:
        if any(len(row) != 3 for row in values):
            raise InputFileError(f"{source}: only triangle faces are supported")
        values = np.stack(values) if len(values) else np.zeros((0, 3))
    return values.astype(np.int64).reshape(-1, 3)


def read_coverage_map(path: str | Path) -> CoverageMap:
    """Every field of a coverage map PLY (`write_coverage_ply`'s layout, binary or ascii):
    vertices [mm] in the file, [m] here."""
    source = str(path)
    ply = _read_ply(path)
    if "vertex" not in ply or not {"x", "y", "z"} <= set(ply["vertex"].data.dtype.names):
        raise InputFileError(f"{source}: no vertex element with x, y, z")
    vertex = ply["vertex"]
    vertices = np.stack([np.array(vertex[c], dtype=np.float64) for c in "xyz"], axis=1) * M_PER_MM
    faces = _triangles(_face_field(ply, "vertex_indices", source), source)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InputFileError(f"{source}: faces index vertices {faces.min()}..{faces.max()}, "
                             f"the file has {len(vertices)}")
    colours = [_face_field(ply, c, source, required=False) for c in ("red", "green", "blue")]
    rgb = None if any(c is None for c in colours) else np.stack(colours, axis=1).astype(np.uint8)
    configs, counted = (_face_field(ply, name, source, required=False) for name, _ in _INCIDENCE_FIELDS)
    return CoverageMap(vertices=vertices, faces=faces, hits=_face_field(ply, "hits", source).astype(np.int64),
                       covered=_face_field(ply, "covered", source) != 0,
                       quality=_face_field(ply, "quality", source, required=False), rgb=rgb,
                       configs=None if configs is None else configs.astype(np.int64),
                       counted=None if counted is None else counted.astype(np.int64))


def read_coverage_ply(path: str | Path) -> np.ndarray:
    """(F,) bool: the per-face `covered` property of a triangle PLY (binary or ascii), as
    written by analysis.coverage_map.write_coverage_ply."""
    return _face_field(_read_ply(path), "covered", str(path)) != 0


def _bits(mask: np.ndarray) -> str:
    return base64.b64encode(np.packbits(np.asarray(mask, dtype=bool)).tobytes()).decode("ascii")


def face_map(reached: np.ndarray, covered: np.ndarray) -> dict:
    """A job's map, small enough to store and send back: the face count and the (F,)
    reached (laser hits) and covered (the protocol's) masks, np.packbits, base64 (a
    60,000-face scan: 10 KB a mask)."""
    return {"faces": int(len(reached)), "reached": _bits(reached), "covered": _bits(covered)}


def map_masks(entry_map: dict) -> tuple[np.ndarray, np.ndarray]:
    """(reached, covered) (F,) bool of a stored `face_map`; ValueError where it is damaged."""
    faces = int(entry_map["faces"])
    masks = []
    for name in ("reached", "covered"):
        bits = np.frombuffer(base64.b64decode(entry_map[name], validate=True), dtype=np.uint8)
        if len(bits) != (faces + 7) // 8:
            raise ValueError(f"map {name}: {len(bits)} bytes for {faces} faces")
        masks.append(np.unpackbits(bits, count=faces).astype(bool))
    return masks[0], masks[1]
