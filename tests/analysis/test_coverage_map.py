"""The coverage writers: PLY map (read back by hand, by trimesh and by plyfile), CSV, area summaries."""

import csv
import io

import numpy as np
from plyfile import PlyData, PlyElement
import pytest
import trimesh

from larynx_sim.analysis.coverage_map import (
    COVERED_RGB,
    TISSUE_RGB,
    coverage_areas,
    coverage_ply,
    coverage_ply_bytes,
    read_coverage_map,
    read_coverage_ply,
    write_coverage_csv,
    write_coverage_ply,
)
from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.errors import InputFileError, ParameterError

# A unit square of 1 cm (two faces of 0.5 cm^2) and a triangle of 2 cm x 1 cm (1 cm^2) [m].
VERTICES = np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.01, 0], [0, 0.01, 0],
                     [0.03, 0, 0.005], [0.05, 0, 0.005], [0.03, 0.01, 0.005]], dtype=float)
FACES = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]], dtype=np.int64)


@pytest.fixture
def tiny():
    from larynx_sim.models.anatomy.surfaces import TriangleMesh

    return TriangleMesh(vertices=VERTICES, faces=FACES)


def _read_ply(path):
    """Header lines, vertices (V, 3) and the face records, parsed by hand."""
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    n_vert = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    n_face = int(next(h for h in header if h.startswith("element face")).split()[-1])
    vertices = np.frombuffer(raw, dtype="<f4", count=3 * n_vert, offset=end).reshape(-1, 3)
    face_dtype = np.dtype([("n", "u1"), ("idx", "<i4", (3,)), ("hits", "<i4"), ("covered", "u1"),
                           ("quality", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    faces = np.frombuffer(raw, dtype=face_dtype, count=n_face, offset=end + 12 * n_vert)
    assert end + 12 * n_vert + face_dtype.itemsize * n_face == len(raw)  # nothing left over
    return header, vertices, faces


def test_ply_header_and_body_by_hand(tiny, tmp_path):
    hits = np.array([0, 7, 2])
    covered = np.array([False, True, True])
    path = write_coverage_ply(tmp_path / "map.ply", tiny, hits, covered)
    header, vertices, faces = _read_ply(path)
    assert header[:2] == ["ply", "format binary_little_endian 1.0"]
    assert any(h.startswith("comment") and "millimetres" in h for h in header)
    assert "property list uchar int vertex_indices" in header
    for prop in ("property int hits", "property uchar covered", "property float quality",
                 "property uchar red",
                 "property uchar green", "property uchar blue"):
        assert prop in header
    np.testing.assert_allclose(vertices, VERTICES * 1e3, atol=1e-5)  # mm
    assert vertices[5, 0] == pytest.approx(50.0)
    assert np.all(faces["n"] == 3)
    np.testing.assert_array_equal(faces["idx"], FACES)
    np.testing.assert_array_equal(faces["hits"], hits)
    np.testing.assert_array_equal(faces["covered"], [0, 1, 1])
    np.testing.assert_array_equal(faces["quality"], hits)
    rgb = np.stack([faces["red"], faces["green"], faces["blue"]], axis=1)
    np.testing.assert_array_equal(rgb, [TISSUE_RGB, COVERED_RGB, COVERED_RGB])
    assert COVERED_RGB[1] > COVERED_RGB[0] and TISSUE_RGB[0] > TISSUE_RGB[1]
    assert [p.name for p in tmp_path.iterdir()] == ["map.ply"]  # no temporary file left


def test_ply_reads_in_trimesh_on_phantom(tmp_path):
    scored = build_phantom("phantom-1").scored
    n = len(scored.faces)
    hits = np.arange(n) % 5
    covered = hits >= 3
    path = write_coverage_ply(tmp_path / "phantom.ply", scored, hits, covered)
    loaded = trimesh.load(path, process=False)
    assert len(loaded.faces) == n
    np.testing.assert_array_equal(loaded.faces, scored.faces)
    np.testing.assert_allclose(loaded.vertices, scored.vertices * 1e3, atol=1e-4)
    np.testing.assert_array_equal(loaded.visual.face_colors[covered, :3],
                                  [COVERED_RGB] * covered.sum())
    np.testing.assert_array_equal(loaded.visual.face_colors[~covered, :3],
                                  [TISSUE_RGB] * (~covered).sum())
    face_data = loaded.metadata["_ply_raw"]["face"]["data"]
    np.testing.assert_array_equal(face_data["hits"], hits)
    np.testing.assert_array_equal(face_data["covered"], covered.astype(np.uint8))


def test_ply_overwrites_and_refuses_bad_input(tiny, tmp_path):
    path = tmp_path / "map.ply"
    path.write_bytes(b"old")
    write_coverage_ply(path, tiny, np.zeros(3, dtype=int), np.zeros(3, dtype=bool))
    assert path.read_bytes().startswith(b"ply\n")
    before = path.read_bytes()
    bad = [(np.zeros(2, dtype=int), np.zeros(3, dtype=bool), "shape"),
           (np.array([0, -1, 0]), np.zeros(3, dtype=bool), "hits range"),
           (np.array([0.0, 1.5, 0.0]), np.zeros(3, dtype=bool), "dtype"),
           (np.zeros(3, dtype=int), np.array([0, 2, 1]), "covered"),
           (np.zeros(3, dtype=int), np.zeros(4, dtype=bool), "covered has shape")]
    for hits, covered, message in bad:
        with pytest.raises(ParameterError, match=message):
            write_coverage_ply(path, tiny, hits, covered)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["map.ply"]


def test_ply_accepts_0_1_integers_as_covered(tiny, tmp_path):
    path = write_coverage_ply(tmp_path / "m.ply", tiny, np.array([1, 0, 4]), np.array([1, 0, 1]))
    _, _, faces = _read_ply(path)
    np.testing.assert_array_equal(faces["covered"], [1, 0, 1])


def test_ply_round_trips_every_field_exactly(tiny, tmp_path):
    hits = np.array([0, 2**31 - 1, 5])
    covered = np.array([False, True, True])
    path = write_coverage_ply(tmp_path / "map.ply", tiny, hits, covered)
    back = read_coverage_map(path)
    stored_mm = (VERTICES * 1e3).astype(np.float32)  # the file holds float32 millimetres
    np.testing.assert_array_equal(back.vertices, stored_mm.astype(np.float64) * 1e-3)
    np.testing.assert_array_equal(back.faces, FACES)
    np.testing.assert_array_equal(back.hits, hits)
    np.testing.assert_array_equal(back.covered, covered)
    np.testing.assert_array_equal(back.quality, hits.astype(np.float32))
    np.testing.assert_array_equal(back.rgb, [TISSUE_RGB, COVERED_RGB, COVERED_RGB])
    np.testing.assert_array_equal(read_coverage_ply(path), covered)
    raw = PlyData.read(str(path))  # and plyfile itself sees the same properties
    assert [p.name for p in raw["face"].properties] == ["vertex_indices", "hits", "covered", "quality",
                                                        "red", "green", "blue"]
    assert "units: vertex coordinates x y z in millimetres (mm)" in raw.comments


def test_packed_ply_is_what_plyfile_itself_writes(tiny):
    hits, covered = np.array([4, 0, 1]), np.array([True, False, True])
    written = io.BytesIO()
    coverage_ply(tiny, hits, covered).write(written)  # plyfile's own (row by row) writer
    assert coverage_ply_bytes(tiny, hits, covered) == written.getvalue()


@pytest.mark.parametrize("text", [False, True])  # binary little-endian, ascii
def test_a_ply_written_by_plyfile_reads_back(tmp_path, text):
    vertex = np.array([(0.0, 0.0, 0.0), (10.0, 0.0, 0.0), (10.0, 10.0, 0.0), (0.0, 10.0, 0.0)],
                      dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    face = np.zeros(2, dtype=[("vertex_indices", "i4", (3,)), ("hits", "u2"), ("covered", "u1")])
    face["vertex_indices"] = [[0, 1, 2], [0, 2, 3]]
    face["hits"] = [3, 0]
    face["covered"] = [1, 0]
    path = tmp_path / "other.ply"
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")], text=text,
            byte_order="<").write(str(path))
    back = read_coverage_map(path)
    np.testing.assert_allclose(back.vertices[2], [0.01, 0.01, 0.0], rtol=1e-7)  # mm in the file
    np.testing.assert_array_equal(back.faces, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(back.hits, [3, 0])
    np.testing.assert_array_equal(back.covered, [True, False])
    assert back.quality is None and back.rgb is None  # not in this file
    np.testing.assert_array_equal(read_coverage_ply(path), [True, False])


@pytest.mark.parametrize("text", [False, True])
def test_ply_reader_refuses_quads_and_missing_fields(tmp_path, text):
    vertex = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    quad = np.array([([0, 1, 2, 3], 1)], dtype=[("vertex_indices", "i4", (4,)), ("covered", "u1")])
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(quad, "face")],
            text=text).write(str(tmp_path / "quad.ply"))
    with pytest.raises(InputFileError, match="triangle"):  # binary: list length; ascii: per row
        read_coverage_map(tmp_path / "quad.ply")
    bare = np.array([([0, 1, 2],)], dtype=[("vertex_indices", "i4", (3,))])
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(bare, "face")],
            text=text).write(str(tmp_path / "bare.ply"))
    with pytest.raises(InputFileError, match="no per-face 'covered' property"):
        read_coverage_ply(tmp_path / "bare.ply")
    (tmp_path / "junk.ply").write_bytes(b"solid stl\n")
    with pytest.raises(InputFileError, match="not a readable triangle PLY"):
        read_coverage_ply(tmp_path / "junk.ply")
    with pytest.raises(InputFileError, match="does not exist"):
        read_coverage_ply(tmp_path / "missing.ply")


def test_csv_round_trip(tmp_path):
    rows = [{"anatomy": "phantom-1", "area_cm2": 1.25, "faces": 3},
            {"anatomy": "p,2 \"q\"", "faces": 0}]
    path = write_coverage_csv(tmp_path / "out" / "coverage.csv", rows,
                              ["anatomy", "area_cm2", "faces"])
    with open(path, newline="", encoding="utf-8") as handle:
        back = list(csv.DictReader(handle))
    assert back == [{"anatomy": "phantom-1", "area_cm2": "1.25", "faces": "3"},
                    {"anatomy": "p,2 \"q\"", "area_cm2": "", "faces": "0"}]
    assert path.read_text(encoding="utf-8").splitlines()[0] == "anatomy,area_cm2,faces"
    assert [p.name for p in path.parent.iterdir()] == ["coverage.csv"]


def test_csv_refuses_unknown_keys_and_bad_columns(tmp_path):
    path = tmp_path / "c.csv"
    with pytest.raises(ParameterError, match="'extra'"):
        write_coverage_csv(path, [{"a": 1, "extra": 2}], ["a"])
    with pytest.raises(ParameterError, match="unique"):
        write_coverage_csv(path, [], ["a", "a"])
    with pytest.raises(ParameterError, match="non-empty"):
        write_coverage_csv(path, [], [])
    assert not path.exists()


def test_areas_by_hand(tiny):
    result = coverage_areas(tiny, np.array([False, True, True]))
    assert result["area_cm2"] == pytest.approx(1.5)
    assert result["scored_area_cm2"] == pytest.approx(2.0)
    assert result["faces_reached"] == 2
    assert result["regions"] == {}
    regions = coverage_areas(tiny, np.array([True, False, False]), np.array([1, 1, 0]),
                             ("flat", "square", "none"))
    assert regions["area_cm2"] == pytest.approx(0.5)
    assert regions["regions"]["flat"] == pytest.approx({"area_cm2": 0.0, "scored_area_cm2": 1.0})
    assert regions["regions"]["square"] == pytest.approx({"area_cm2": 0.5, "scored_area_cm2": 1.0})
    assert regions["regions"]["none"] == {"area_cm2": 0.0, "scored_area_cm2": 0.0}
    assert all(type(v) is float for v in regions["regions"]["square"].values())
    assert type(regions["faces_reached"]) is int


def test_areas_on_phantom_regions_add_up():
    anatomy = build_phantom("phantom-1")
    covered = anatomy.scored_regions == 3
    result = coverage_areas(anatomy.scored, covered, anatomy.scored_regions, anatomy.region_names)
    assert result["scored_area_cm2"] == pytest.approx(26.4, abs=0.1)  # the phantom's docstring
    assert set(result["regions"]) == set(anatomy.region_names)
    assert sum(r["scored_area_cm2"] for r in result["regions"].values()) == pytest.approx(
        result["scored_area_cm2"])
    fold = result["regions"][anatomy.region_names[3]]
    assert fold["area_cm2"] == pytest.approx(fold["scored_area_cm2"]) == pytest.approx(
        result["area_cm2"])
    assert result["faces_reached"] == int(covered.sum()) > 0


def test_areas_refuse_bad_regions(tiny):
    covered = np.zeros(3, dtype=bool)
    with pytest.raises(ParameterError, match="region labels"):
        coverage_areas(tiny, covered, np.array([0, 1, 2]), ("a", "b"))
    with pytest.raises(ParameterError, match="region labels"):
        coverage_areas(tiny, covered, np.array([0, -1, 0]), ("a", "b"))
    with pytest.raises(ParameterError, match="regions has shape"):
        coverage_areas(tiny, covered, np.array([0, 1]), ("a", "b"))


def test_incidence_counts_travel_in_the_map(tiny, tmp_path):
    """A run's map carries, per face, the configurations that reached it and those that
    counted (the estimators' input); a map without them reads back with None."""
    from larynx_sim.analysis.coverage_map import read_coverage_map

    hits, covered = np.array([0, 7, 2]), np.array([False, True, True])
    path = write_coverage_ply(tmp_path / "map.ply", tiny, hits, covered, (np.array([0, 3, 1]), np.array([0, 2, 1])))
    back = read_coverage_map(path)
    np.testing.assert_array_equal(back.configs, [0, 3, 1])
    np.testing.assert_array_equal(back.counted, [0, 2, 1])
    np.testing.assert_array_equal(back.covered, covered)
    assert any("configs: configurations" in line for line in path.read_bytes().split(b"end_header")[0].decode()
               .splitlines())
    plain = read_coverage_map(write_coverage_ply(tmp_path / "plain.ply", tiny, hits, covered))
    assert plain.configs is None and plain.counted is None
    with pytest.raises(ParameterError, match="counted has shape"):
        write_coverage_ply(tmp_path / "bad.ply", tiny, hits, covered, (np.zeros(3, int), np.zeros(2, int)))
