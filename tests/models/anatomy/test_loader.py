"""load_anatomy from scan folders, bare meshes and phantoms; every refused input."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import trimesh

from larynx_sim.models.anatomy.loader import load_anatomy, parse_triplet_mm
from larynx_sim.models.anatomy.surfaces import Anatomy
from larynx_sim.models.errors import InputFileError, ParameterError
from tests.paths import SCANS

HAVE_PHANTOM = importlib.util.find_spec("larynx_sim.models.anatomy.phantom") is not None

GOOD_TOML = """\
units = "mm"
entry_point = [0.0, 0.0, 10.0]
tip_base = [0.0, 0.0, 6.0]
initial_configuration = [1.5, 0.2, 0.003, 0.0001, -0.4, 0.002]
fiducials = [[1, 2, 3], [4, 5, 6], [7, 8, 9], [-1, -2, -3]]
"""


def tube_mm(radius: float = 10.0, length: float = 40.0) -> trimesh.Trimesh:
    """A closed cylinder from z = -20 to 20 mm."""
    return trimesh.creation.cylinder(radius=radius, height=length, sections=32)


def make_folder(root: Path, toml: str = GOOD_TOML, cropped: bool = True,
                scale: float = 1.0, name: str = "scanA") -> Path:
    folder = root / name
    folder.mkdir()
    (folder / "anatomy.toml").write_text(toml, encoding="utf-8")
    tissue = tube_mm()
    tissue.apply_scale(scale)
    tissue.export(str(folder / "tissue.stl"))
    if cropped:
        part = tube_mm(radius=9.0, length=30.0)
        part.apply_scale(scale)
        part.export(str(folder / "tissue_cropped.stl"))
    return folder


def make_mesh(root: Path, name: str = "bare.obj") -> Path:
    path = root / name
    tube_mm().export(str(path))
    return path


def test_folder_loads_in_si(tmp_path):
    folder = make_folder(tmp_path)
    a = load_anatomy(str(folder))
    assert isinstance(a, Anatomy)
    assert a.name == "scanA" and a.source == str(folder.resolve())
    np.testing.assert_allclose(a.entry_point, [0, 0, 0.010])
    np.testing.assert_allclose(a.entry_direction, [0, 0, -1])
    np.testing.assert_array_equal(a.start_configuration, [1.5, 0.2, 0.003, 0.0001, -0.4, 0.002])
    np.testing.assert_allclose(a.fiducials[3], [-0.001, -0.002, -0.003])
    assert np.max(np.abs(a.tissue.vertices[:, :2])) == pytest.approx(0.010)
    assert np.max(np.abs(a.scored.vertices[:, :2])) == pytest.approx(0.009)  # the cropped one
    assert a.scored_regions is None


def test_folder_without_cropped_scores_the_tissue(tmp_path):
    a = load_anatomy(str(make_folder(tmp_path, cropped=False)))
    assert a.scored is a.tissue


def test_optional_keys_default(tmp_path):
    toml = 'entry_point = [0, 0, 10]\ntip_base = [1, 0, 10]\n'  # no units: mm
    a = load_anatomy(str(make_folder(tmp_path, toml=toml)))
    np.testing.assert_array_equal(a.start_configuration, np.zeros(6))
    assert a.fiducials is None
    np.testing.assert_allclose(a.entry_direction, [1, 0, 0])


def test_anatomy_toml_path_names_its_folder(tmp_path):
    folder = make_folder(tmp_path)
    assert load_anatomy(str(folder / "anatomy.toml")).name == "scanA"


def test_units_flag_overrides_the_toml(tmp_path):
    toml = 'units = "mm"\nentry_point = [0, 0, 0.01]\ntip_base = [0, 0, 0.006]\n'
    folder = make_folder(tmp_path, toml=toml, scale=1e-3)  # the files are really in metres
    with pytest.raises(ParameterError, match=r"spans 0.0.* mm with --units mm; .*wrong units"):
        load_anatomy(str(folder))
    a = load_anatomy(str(folder), units="m")
    np.testing.assert_allclose(a.entry_point, [0, 0, 0.01])
    np.testing.assert_allclose(a.entry_direction, [0, 0, -1])


def test_flags_replace_the_toml_entry_pose(tmp_path):
    a = load_anatomy(str(make_folder(tmp_path)), entry_mm=(1, 2, 3), toward_mm="1,2,0")
    np.testing.assert_allclose(a.entry_point, [0.001, 0.002, 0.003])
    np.testing.assert_allclose(a.entry_direction, [0, 0, -1])


def test_bare_mesh_with_entry_pose(tmp_path):
    path = make_mesh(tmp_path)
    a = load_anatomy(str(path), entry_mm="0,0,15", toward_mm=[0, 3, 11])
    assert a.name == "bare" and a.source == str(path.resolve())
    assert a.scored is a.tissue
    np.testing.assert_allclose(a.entry_point, [0, 0, 0.015])
    np.testing.assert_allclose(a.entry_direction, [0, 0.6, -0.8])


def test_bare_mesh_without_entry_pose(tmp_path):
    path = make_mesh(tmp_path)
    with pytest.raises(ParameterError, match=r"bare mesh '.*bare.obj' has no entry pose: "
                                             r"pass --entry-mm X,Y,Z --toward-mm X,Y,Z"):
        load_anatomy(str(path))


def test_bare_mesh_with_only_the_entry_point(tmp_path):
    with pytest.raises(ParameterError, match=r"pass --entry-mm X,Y,Z --toward-mm X,Y,Z"):
        load_anatomy(str(make_mesh(tmp_path)), entry_mm=(0, 0, 0))


def test_bare_mesh_defaults_to_mm_and_size_check_catches_metres(tmp_path):
    path = tmp_path / "metres.stl"
    tube_mm().apply_scale(1e-3).export(str(path))
    with pytest.raises(ParameterError, match=r"mesh 'metres.stl' spans 0.049 mm with --units mm; "
                                             r"a larynx spans 20-300 mm \(wrong units\?\)"):
        load_anatomy(str(path), entry_mm=(0, 0, 0), toward_mm=(0, 0, 1))
    a = load_anatomy(str(path), units="m", entry_mm=(0, 0, 0), toward_mm=(0, 0, 1))
    assert np.max(a.tissue.vertices[:, 2]) == pytest.approx(0.020)


def test_toward_equal_to_entry(tmp_path):
    with pytest.raises(ParameterError, match=r"--toward-mm equals the entry point"):
        load_anatomy(str(make_mesh(tmp_path)), entry_mm=(0, 0, 5), toward_mm=(0, 0, 5))


def test_entry_outside_the_mesh_bounds(tmp_path):
    with pytest.raises(ParameterError, match=r"entry point \[0.0, 0.0, 26.0\] mm lies outside "
                                             r"the tissue bounds"):
        load_anatomy(str(make_mesh(tmp_path)), entry_mm=(0, 0, 26), toward_mm=(0, 0, 0))


def test_entry_just_outside_but_within_the_margin(tmp_path):
    a = load_anatomy(str(make_mesh(tmp_path)), entry_mm=(0, 0, 24), toward_mm=(0, 0, 0))
    assert a.entry_point[2] == pytest.approx(0.024)


def test_non_finite_flag(tmp_path):
    with pytest.raises(ParameterError, match=r"--entry-mm \[0, nan, 0\] is not allowed"):
        load_anatomy(str(make_mesh(tmp_path)), entry_mm=[0, float("nan"), 0], toward_mm=(0, 0, 0))


def test_bad_units_flag(tmp_path):
    with pytest.raises(ParameterError, match=r"units 'inch' is not allowed: use 'mm' or 'm'"):
        load_anatomy(str(make_folder(tmp_path)), units="inch")


def test_folder_with_only_one_pose_flag(tmp_path):
    with pytest.raises(ParameterError, match=r"give both --entry-mm and --toward-mm, or neither"):
        load_anatomy(str(make_folder(tmp_path)), toward_mm=(0, 0, 0))


@pytest.mark.parametrize("toml, fragment", [
    ("units = \"mm\"\nentry_point = [0, 0", r"is not valid TOML"),
    (GOOD_TOML + "colour = 'red'\n", r"unknown keys \['colour'\]; allowed: units, entry_point"),
    (GOOD_TOML.replace('"mm"', '"cm"'), r"units = 'cm' is not allowed: use 'mm' or 'm'"),
    (GOOD_TOML.replace('"mm"', '["mm"]'), r"units = \['mm'\] is not allowed"),
    ("tip_base = [0, 0, 6]\n", r"has no entry_point \(3 numbers, in mm\)"),
    ("entry_point = [0, 0, 10]\n", r"has no tip_base"),
    ("entry_point = [0, 10]\ntip_base = [0, 0, 6]\n", r"entry_point = \[0, 10\] is not allowed: "
                                                      r"must be 3 finite numbers"),
    ("entry_point = [0, nan, 10]\ntip_base = [0, 0, 6]\n", r"entry_point = \[0, nan, 10\]"),
    ("entry_point = [0, 0, 10]\ntip_base = ['a', 0, 6]\n", r"tip_base = \['a', 0, 6\]"),
    ("entry_point = [0, 0, 10]\ntip_base = [0, 0, 10]\n", r"tip_base equals the entry point"),
    ("entry_point = [0, 0, 90]\ntip_base = [0, 0, 10]\n", r"entry point \[0.0, 0.0, 90.0\] mm lies"),
    (GOOD_TOML.replace("-0.4, 0.002]", "-0.4]"), r"initial_configuration = .* must be 6 finite"),
    (GOOD_TOML.replace("-0.4, 0.002]", "-0.4, inf]"), r"initial_configuration = .* must be 6 finite"),
    (GOOD_TOML.replace(", [-1, -2, -3]]", "]"), r"fiducials = .* must be 4x3 finite numbers"),
    (GOOD_TOML.replace("[-1, -2, -3]", "[-1, -2]"), r"fiducials = .* must be 4x3 finite numbers"),
])
def test_bad_anatomy_toml(tmp_path, toml, fragment):
    folder = make_folder(tmp_path, toml=toml)
    with pytest.raises(InputFileError, match=r"anatomy file '.*anatomy.toml'.*" + fragment):
        load_anatomy(str(folder))


def test_folder_without_toml(tmp_path):
    folder = make_folder(tmp_path)
    (folder / "anatomy.toml").unlink()
    with pytest.raises(InputFileError, match=r"anatomy folder '.*scanA' has no anatomy.toml"):
        load_anatomy(str(folder))


def test_folder_with_only_the_cropped_surface(tmp_path):
    """larynx2_c2's case: the open cropped surface is both collision and scored surface."""
    folder = make_folder(tmp_path)
    (folder / "tissue.stl").unlink()
    a = load_anatomy(str(folder))
    assert a.tissue is a.scored
    assert len(a.scored.faces) == len(trimesh.load(str(folder / "tissue_cropped.stl")).faces)


def test_folder_without_any_surface(tmp_path):
    folder = make_folder(tmp_path, cropped=False)
    (folder / "tissue.stl").unlink()
    with pytest.raises(InputFileError, match=r"anatomy folder '.*scanA' has neither tissue.stl nor "
                                             r"tissue_cropped.stl"):
        load_anatomy(str(folder))


def test_file_that_is_neither_mesh_nor_toml(tmp_path):
    (tmp_path / "notes.txt").write_text("hi", encoding="utf-8")
    with pytest.raises(InputFileError, match=r"'.*notes.txt' is a file but not a mesh"):
        load_anatomy(str(tmp_path / "notes.txt"))


def test_unknown_spec_lists_the_builtin_names(tmp_path):
    with pytest.raises(InputFileError, match=r"anatomy 'phantom-9' is not a built-in phantom "
                                             r"\(.*\) nor an existing folder or mesh file") as info:
        load_anatomy("phantom-9")
    if HAVE_PHANTOM:
        assert "phantom-1, phantom-2" in str(info.value)


@pytest.mark.parametrize("text, expected", [("1,2,3", (1.0, 2.0, 3.0)),
                                            (" -1.5, 2e1 ,0 ", (-1.5, 20.0, 0.0))])
def test_parse_triplet(text, expected):
    assert parse_triplet_mm(text) == expected


@pytest.mark.parametrize("text", ["1,2", "1,2,3,4", "a,b,c", "1,2,nan", "", "1;2;3"])
def test_parse_triplet_refuses(text):
    with pytest.raises(ParameterError, match=r"--toward-mm .* is not allowed: must be three finite "
                                             r"numbers X,Y,Z \[mm\]"):
        parse_triplet_mm(text, "--toward-mm")


@pytest.mark.skipif(not HAVE_PHANTOM, reason="models.anatomy.phantom not written yet")
@pytest.mark.parametrize("name", ["phantom-1", "phantom-2"])
def test_builtin_phantoms(name):
    a = load_anatomy(name)
    assert a.name == name and a.source == "built-in"
    assert np.isclose(np.linalg.norm(a.entry_direction), 1.0)


@pytest.mark.skipif(not HAVE_PHANTOM, reason="models.anatomy.phantom not written yet")
def test_builtin_phantom_refuses_file_flags():
    with pytest.raises(ParameterError, match=r"built-in phantom 'phantom-1' takes no --units"):
        load_anatomy("phantom-1", units="mm")


@pytest.mark.skipif(not SCANS.is_dir(), reason="shared scans not present")
@pytest.mark.parametrize("scan, roll", [("larynx3_c1", 0.5), ("larynx5_c1", 1.4), ("larynx7a", 1.57)])
def test_real_scans(scan, roll):
    """The lab's revised 2021 entry poses (anatomy.toml)."""
    a = load_anatomy(str(SCANS / scan))
    assert a.name == scan and a.source == str((SCANS / scan).resolve())
    assert len(a.scored.faces) < len(a.tissue.faces)  # the cropped surface
    lo, hi = a.tissue.bounds
    assert np.all(a.entry_point > lo - 2e-3) and np.all(a.entry_point < hi + 2e-3)
    assert np.linalg.norm(a.entry_direction) == pytest.approx(1.0)
    assert a.entry_direction[2] < -0.95  # the scans look down -z
    assert a.start_configuration[1] == roll


@pytest.mark.skipif(not (SCANS / "larynx2_c2").is_dir(), reason="shared scans not present")
def test_table_ii_larynx_loads_from_its_cropped_surface():
    a = load_anatomy(str(SCANS / "larynx2_c2"))
    assert a.tissue is a.scored
    assert a.scored.face_areas.sum() * 1e4 == pytest.approx(36.82, abs=0.01)  # cm2, 2048.87 mm2 = 55.7 % of it
