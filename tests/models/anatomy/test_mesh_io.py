"""load_mesh: formats, units, cleaning, size check and every refused file."""

from pathlib import Path
import struct

import numpy as np
import pytest
import trimesh

from larynx_sim.models.anatomy.mesh_io import load_mesh
from larynx_sim.models.errors import InputFileError, ParameterError
from tests.paths import SCANS

RADIUS_MM = 20.0  # bounding-box diagonal 2 * 20 * sqrt(3) = 69.3 mm


def sphere_mm(subdivisions: int = 2) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=RADIUS_MM)


def write(path: Path, mesh: trimesh.Trimesh, file_type: str | None = None) -> Path:
    mesh.export(str(path), file_type=file_type)
    return path


@pytest.mark.parametrize("suffix, file_type", [
    (".stl", "stl"), (".stl", "stl_ascii"), (".obj", "obj"), (".ply", "ply"),
])
def test_every_format_loads_in_metres_with_merged_vertices(tmp_path, suffix, file_type):
    sphere = sphere_mm()
    mesh = load_mesh(write(tmp_path / f"s{suffix}", sphere, file_type), "mm")
    assert mesh.faces.shape == (len(sphere.faces), 3)
    assert mesh.faces.dtype == np.int64 and mesh.vertices.dtype == np.float64
    assert len(mesh.vertices) == len(sphere.vertices)  # STL's per-face copies merged
    radii = np.linalg.norm(mesh.vertices, axis=1)
    np.testing.assert_allclose(radii, RADIUS_MM * 1e-3, rtol=1e-6)
    assert mesh.face_areas.sum() == pytest.approx(sphere.area * 1e-6, rel=1e-6)


def test_metre_file_with_units_m_is_unscaled(tmp_path):
    sphere = sphere_mm()
    sphere.apply_scale(1e-3)
    mesh = load_mesh(write(tmp_path / "m.stl", sphere), "m")
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), RADIUS_MM * 1e-3, rtol=1e-6)


def test_binary_stl_whose_header_starts_with_solid_loads(tmp_path):
    sphere = sphere_mm(1)
    tri = sphere.triangles.astype("<f4")
    records = b"".join(
        struct.pack("<3f", 0, 0, 0) + t.tobytes() + b"\0\0" for t in tri
    )
    path = tmp_path / "solid_header.stl"
    path.write_bytes(b"solid exported by a CAD tool".ljust(80, b" ")
                     + struct.pack("<I", len(tri)) + records)
    assert len(load_mesh(path, "mm").faces) == len(tri)


def test_large_binary_stl_over_200k_faces(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=30.0)  # 327,680 faces
    assert len(sphere.faces) > 200_000
    mesh = load_mesh(write(tmp_path / "big.stl", sphere), "mm")
    assert len(mesh.faces) == len(sphere.faces)
    assert len(mesh.vertices) == len(sphere.vertices)


def test_zero_area_faces_and_unreferenced_vertices_are_dropped(tmp_path):
    sphere = sphere_mm(1)
    v = np.vstack([sphere.vertices, [[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 5, 5]]])
    n = len(sphere.vertices)
    f = np.vstack([sphere.faces, [[n, n + 1, n + 2]], [[0, 0, 1]]])  # collinear, repeated
    lines = [f"v {x:.12g} {y:.12g} {z:.12g}" for x, y, z in v] + [f"f {a+1} {b+1} {c+1}" for a, b, c in f]
    path = tmp_path / "dirty.obj"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    mesh = load_mesh(path, "mm")
    assert len(mesh.faces) == len(sphere.faces)
    assert len(mesh.vertices) == len(sphere.vertices)
    assert mesh.faces.max() == len(mesh.vertices) - 1


def test_face_and_reversed_twin_are_dropped_duplicate_kept_once(tmp_path):
    sphere = sphere_mm(1)
    f = np.vstack([sphere.faces, sphere.faces[:1, ::-1], sphere.faces[1:2]])
    mesh = load_mesh(write(tmp_path / "fin.ply", trimesh.Trimesh(sphere.vertices, f, process=False)), "mm")
    assert len(mesh.faces) == len(sphere.faces) - 1
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert len(trimesh.grouping.group_rows(np.sort(tm.faces, axis=1), require_count=2)) == 0


def test_bad_units_are_refused(tmp_path):
    path = write(tmp_path / "s.stl", sphere_mm())
    with pytest.raises(ParameterError, match=r"units 'cm' is not allowed: use 'mm' or 'm'"):
        load_mesh(path, "cm")


def test_metre_file_read_as_mm_fails_the_size_check(tmp_path):
    sphere = sphere_mm()
    sphere.apply_scale(1e-3)
    path = write(tmp_path / "x.stl", sphere)
    with pytest.raises(ParameterError, match=r"mesh 'x.stl' spans 0.0693 mm with --units mm; "
                                             r"a larynx spans 20-300 mm \(wrong units\?\)"):
        load_mesh(path, "mm")


def test_mm_file_read_as_metres_fails_the_size_check(tmp_path):
    path = write(tmp_path / "y.stl", sphere_mm())
    with pytest.raises(ParameterError, match=r"mesh 'y.stl' spans 6.93e\+04 mm with --units m"):
        load_mesh(path, "m")


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match=r"nope.stl' does not exist"):
        load_mesh(tmp_path / "nope.stl", "mm")


def test_directory(tmp_path):
    (tmp_path / "d.stl").mkdir()
    with pytest.raises(InputFileError, match=r"d.stl' is a folder"):
        load_mesh(tmp_path / "d.stl", "mm")


def test_unknown_suffix(tmp_path):
    path = tmp_path / "s.xyz"
    path.write_text("1 2 3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"has suffix '.xyz'; allowed: .stl, .obj, .ply"):
        load_mesh(path, "mm")


def test_empty_file(tmp_path):
    (tmp_path / "e.stl").write_bytes(b"")
    with pytest.raises(InputFileError, match=r"e.stl' is empty \(0 bytes\)"):
        load_mesh(tmp_path / "e.stl", "mm")


def test_truncated_binary_stl(tmp_path):
    write(tmp_path / "full.stl", sphere_mm())
    data = (tmp_path / "full.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(data[: len(data) - 120])
    with pytest.raises(InputFileError, match=r"cut.stl' is a truncated binary STL: header promises "
                                             r"320 triangles \(16084 bytes\)"):
        load_mesh(tmp_path / "cut.stl", "mm")


def test_ascii_stl_without_a_complete_facet(tmp_path):
    (tmp_path / "bad.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 1 2\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"bad.stl' line 4: 'vertex 1 2' is not 'vertex x y z'"):
        load_mesh(tmp_path / "bad.stl", "mm")


def test_obj_that_is_binary_junk(tmp_path):
    (tmp_path / "bad.obj").write_bytes(b"\x00\xff\x10 binary junk" * 20)
    with pytest.raises(InputFileError, match=r"bad.obj' is binary data, not a text OBJ"):
        load_mesh(tmp_path / "bad.obj", "mm")


def test_ply_that_is_not_a_ply(tmp_path):
    (tmp_path / "bad.ply").write_text("hello world\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"bad.ply' could not be read as PLY: Not a ply file"):
        load_mesh(tmp_path / "bad.ply", "mm")


def test_binary_stl_shorter_than_its_header(tmp_path):
    (tmp_path / "tiny.stl").write_bytes(b"\x00" * 40)
    with pytest.raises(InputFileError, match=r"tiny.stl' is truncated: 40 bytes"):
        load_mesh(tmp_path / "tiny.stl", "mm")


def test_text_that_is_not_a_mesh(tmp_path):
    (tmp_path / "notes.stl").write_text("these are my notes, not a mesh\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"notes.stl' is text but not an ASCII STL"):
        load_mesh(tmp_path / "notes.stl", "mm")


def test_zero_faces(tmp_path):
    (tmp_path / "points.obj").write_text("v 0 0 0\nv 30 0 0\nv 0 30 0\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"points.obj' has no triangles \(zero faces\)"):
        load_mesh(tmp_path / "points.obj", "mm")


def test_nan_vertices(tmp_path):
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 30 0 0\nv nan 30 0\nf 1 2 3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"nan.obj' has 1 vertices with NaN or inf"):
        load_mesh(tmp_path / "nan.obj", "mm")


def test_inf_vertices(tmp_path):
    (tmp_path / "inf.obj").write_text("v 0 0 0\nv inf 0 0\nv 0 30 0\nf 1 2 3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"inf.obj' has 1 vertices with NaN or inf"):
        load_mesh(tmp_path / "inf.obj", "mm")


def test_only_zero_area_faces(tmp_path):
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 30 0 0\nv 60 0 0\nf 1 2 3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"flat.obj' has only zero-area faces"):
        load_mesh(tmp_path / "flat.obj", "mm")


@pytest.mark.skipif(not SCANS.is_dir(), reason="shared scans not present")
@pytest.mark.parametrize("scan", ["larynx3_c1", "larynx5_c1", "larynx7a"])
def test_real_scans_load_and_shells_are_watertight(scan):
    shell = load_mesh(SCANS / scan / "tissue.stl", "mm")
    cropped = load_mesh(SCANS / scan / "tissue_cropped.stl", "mm")
    diag = np.linalg.norm(np.diff(shell.bounds, axis=0))
    assert 0.04 < diag < 0.07
    assert len(shell.faces) > 40_000 and len(cropped.faces) > 20_000
    # larynx3_c1 has a zero-area fin that trimesh calls non-watertight; it is dropped.
    assert trimesh.Trimesh(shell.vertices, shell.faces, process=False).is_watertight
    assert not trimesh.Trimesh(cropped.vertices, cropped.faces, process=False).is_watertight


def test_a_single_triangle_is_refused_before_any_cache_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "tri.stl"
    trimesh.Trimesh(np.array([[0, 0, 0], [50, 0, 0], [0, 50, 0.0]]), np.array([[0, 1, 2]])).export(path)
    with pytest.raises(InputFileError, match="has 1 usable face"):
        load_mesh(path, "mm")
    assert not (tmp_path / "cache").exists()


def test_more_faces_than_the_bound_are_refused(tmp_path, monkeypatch):
    from larynx_sim.models.anatomy import mesh_io

    monkeypatch.setattr(mesh_io, "MAX_FACES", 10)
    path = tmp_path / "ico.stl"
    trimesh.creation.icosphere(subdivisions=1, radius=20.0).export(path)  # 80 faces
    with pytest.raises(ParameterError, match="has 80 faces: at most 10 are allowed"):
        load_mesh(path, "mm")
