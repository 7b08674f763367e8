"""The phantom experiment end to end on phantom-1: poses placed in the mesh frame, moved
to a "phantom frame" by a known transform, registered back by fiducials, and the area
reached equals the one computed directly in the mesh frame."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from larynx_sim.analysis.coverage_map import coverage_areas
from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.endoscope.tracked_poses import CAMERA_COLUMNS, TIP_COLUMNS, TipPoses, read_tip_poses
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.coverage.phantom_experiment import PhantomParams, beam_pose, run_phantom_experiment
from larynx_sim.sim.coverage.run import CoverageParams

STANDOFF_M = 1.5e-3  # tip to wall, within the 3 mm laser range
REGIONS = ("ventricles", "vocal_folds_superior", "vocal_folds_inferior")


@pytest.fixture(scope="module")
def anatomy():
    return build_phantom("phantom-1")


@pytest.fixture(scope="module")
def mesh_poses(anatomy):
    """Tips 1.5 mm in front of the wall, pointing at it, in three regions; the camera at
    the entry point looking down the airway."""
    scored = anatomy.scored
    centres = scored.vertices[scored.faces].mean(axis=1)
    tips, beams = [], []
    for name in REGIONS:
        faces = np.flatnonzero(anatomy.scored_regions == anatomy.region_names.index(name))
        for face in faces[:: max(1, len(faces) // 3)][:3]:
            inward = -centres[face] * [1.0, 1.0, 0.0]  # the airway's axis is z
            inward /= np.linalg.norm(inward)
            tips.append(centres[face] + STANDOFF_M * inward)
            beams.append(-inward)
    n = len(tips)
    cams = np.tile(anatomy.entry_point, (n, 1))
    views = np.tile(anatomy.entry_direction, (n, 1))
    return TipPoses(np.array(tips), np.array(beams), cams, views)


def _phantom_frame():
    """mesh -> phantom, a transform the experiment does not know."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_euler("xyz", [20.0, -35.0, 110.0], degrees=True).as_matrix()
    matrix[:3, 3] = [0.040, -0.015, 0.100]
    return matrix


def _write_csv(path, columns, rows):
    lines = [",".join(columns)] + [",".join(repr(float(v)) for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def test_defaults_are_the_coverage_run_s():
    """A coverage run's rays, range and seed, and the steerable sheath's own beam cone."""
    ours, theirs = PhantomParams(), CoverageParams()
    assert (ours.rays, ours.laser_range, ours.seed) == (theirs.rays, theirs.laser_range, theirs.seed)
    assert ours.divergence == pytest.approx(math.radians(60.0)) == Design().beam_cone("steerable")


def test_beam_pose_points_along_the_direction():
    pose = beam_pose(np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.6, 0.8]))
    assert np.allclose(pose[:3, 2], [0.0, 0.6, 0.8]) and np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3))
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)


def test_camera_check_keeps_only_what_the_camera_sees(anatomy, mesh_poses):
    params = PhantomParams(rays=200)
    seen = run_phantom_experiment(anatomy, mesh_poses, params)
    blind = TipPoses(mesh_poses.positions, mesh_poses.directions)
    everything = run_phantom_experiment(anatomy, blind, params)
    assert seen.camera_check == "rays" and everything.camera_check == "none"
    assert np.array_equal(seen.hits, everything.hits)  # the same rays
    assert np.all(seen.covered <= everything.covered) and everything.covered.sum() > 0
    assert seen.poses_reaching == len(mesh_poses.positions) and seen.outside_bounds == 0


def test_whole_pipeline_through_the_cli(anatomy, mesh_poses, tmp_path, capsys):
    to_phantom = _phantom_frame()
    ph = mesh_poses.transformed(to_phantom)
    fid_mesh = _write_csv(tmp_path / "mesh_fiducials.csv", ("x_mm", "y_mm", "z_mm"), anatomy.fiducials * 1e3)
    fid_ph = _write_csv(tmp_path / "phantom_fiducials.csv", ("x_mm", "y_mm", "z_mm"),
                        (anatomy.fiducials @ to_phantom[:3, :3].T + to_phantom[:3, 3]) * 1e3)
    poses = _write_csv(tmp_path / "poses.csv", TIP_COLUMNS + CAMERA_COLUMNS,
                       np.hstack([ph.positions * 1e3, ph.directions, ph.camera_positions * 1e3,
                                  ph.camera_directions]))
    registration = tmp_path / "T.json"
    assert main(["register", "--phantom-fiducials", fid_ph, "--mesh-fiducials", fid_mesh,
                 "--out", str(registration)]) == 0
    capsys.readouterr()
    out = tmp_path / "run"
    assert main(["phantom", "--anatomy", "phantom-1", "--registration", str(registration), "--tip-poses", poses,
                 "--rays", "300", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)

    direct = run_phantom_experiment(anatomy, mesh_poses, PhantomParams(rays=300))
    expected = coverage_areas(anatomy.scored, direct.covered, anatomy.scored_regions, anatomy.region_names)
    assert doc["area_cm2"] > 0.0
    assert doc["area_cm2"] == pytest.approx(expected["area_cm2"], rel=1e-9)
    assert doc["faces_reached"] == expected["faces_reached"]
    assert set(doc["regions"]) == set(anatomy.region_names)
    for name in REGIONS:
        assert doc["regions"][name]["area_cm2"] == pytest.approx(expected["regions"][name]["area_cm2"], rel=1e-9)
    assert doc["regions"]["ventricles"]["area_cm2"] > 0.0
    assert doc["camera_check"] == "rays" and doc["poses"] == len(mesh_poses.positions)
    files = {p.name for p in out.iterdir()}
    assert {"phantom.json", "tip_poses_mesh.csv", "phantom-1_phantom.ply"} <= files
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left
    back = read_tip_poses(out / "tip_poses_mesh.csv")
    assert np.allclose(back.positions, mesh_poses.positions, atol=1e-12)


def test_table_output_and_bounds_warning(anatomy, tmp_path, capsys):
    poses = _write_csv(tmp_path / "p.csv", TIP_COLUMNS, [[0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
                                                        [500.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    registration = tmp_path / "T.json"
    registration.write_text(json.dumps({"matrix": np.eye(4).tolist()}), encoding="utf-8")
    assert main(["phantom", "--anatomy", "phantom-1", "--registration", str(registration), "--tip-poses", poses,
                 "--rays", "50", "--out", str(tmp_path / "o")]) == 0
    out, err = capsys.readouterr()
    assert "ventricles" in out and "total" in out and "camera check: none" in out
    assert "1 of 2 tip positions lie outside" in err


@pytest.mark.parametrize("case, match", [
    ("partial_camera", "camera columns are all or none"),
    ("zero_direction", "row 1 (line 2): the beam direction"),
    ("unknown_column", "unknown column 'roll'"),
    ("bad_matrix", "not a rigid transform"),
    ("missing_registration", "does not exist"),
    ("rays", "--rays 0 is not allowed"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, case, match):
    columns, row = list(TIP_COLUMNS), [1.0, 2.0, 3.0, 0.0, 0.0, 1.0]
    matrix, extra = np.eye(4), []
    if case == "partial_camera":
        columns, row = columns + ["cam_x_mm"], row + [0.0]
    elif case == "zero_direction":
        row[3:] = [0.0, 0.0, 0.0]
    elif case == "unknown_column":
        columns, row = columns + ["roll"], row + [0.0]
    elif case == "bad_matrix":
        matrix = np.diag([1.0, 1.0, 3.0, 1.0])
    elif case == "rays":
        extra = ["--rays", "0"]
    poses = _write_csv(tmp_path / "p.csv", columns, [row])
    registration = tmp_path / "T.json"
    if case != "missing_registration":
        registration.write_text(json.dumps({"matrix": matrix.tolist()}), encoding="utf-8")
    code = main(["phantom", "--anatomy", "phantom-1", "--registration", str(registration), "--tip-poses", poses,
                 "--out", str(tmp_path / "o"), *extra])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and match in err
    assert not (tmp_path / "o").exists()


def test_poses_file_errors_name_the_file(tmp_path):
    with pytest.raises(ParameterError, match="missing column 'dz'"):
        read_tip_poses(_write_csv(tmp_path / "p.csv", TIP_COLUMNS[:5], [[1, 2, 3, 0, 0]]))
