"""Paired-point registration: a known transform from noisy fiducials, degenerate input
refused, and the register command's JSON that `phantom` reads back."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from larynx_sim.analysis.registration import (
    load_registration,
    register_points,
    rigid_matrix,
    rotation_angle_deg,
)
from larynx_sim.models import __version__ as larynx_sim_version
from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.cli.main import main

NOISE_M = 0.05e-3  # per coordinate


def _transform(seed=0):
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_euler("zyx", [40.0, -25.0, 15.0], degrees=True).as_matrix()
    matrix[:3, 3] = [0.012, -0.030, 0.045]
    return matrix


def _fiducials(n=6, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.015, 0.015, (n, 3))


def _apply(matrix, points):
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def test_recovers_a_known_transform_from_noisy_fiducials():
    truth = _transform()
    phantom = _fiducials(8)
    rng = np.random.default_rng(3)
    mesh = _apply(truth, phantom) + rng.normal(0.0, NOISE_M, phantom.shape)
    reg = register_points(phantom, mesh)
    assert rotation_angle_deg(reg.matrix, truth) < 0.5
    assert np.linalg.norm(reg.matrix[:3, 3] - truth[:3, 3]) < 0.1e-3
    point_noise = NOISE_M * np.sqrt(3.0)  # RMS 3-D distance of the noise
    assert 0.4 * point_noise < reg.fre < 1.2 * point_noise
    assert reg.errors.shape == (8,) and np.sqrt(np.mean(reg.errors**2)) == pytest.approx(reg.fre)


def test_exact_fiducials_give_the_transform_and_zero_fre():
    truth = _transform()
    phantom = _fiducials(4)
    reg = register_points(phantom, _apply(truth, phantom))
    assert np.allclose(reg.matrix, truth, atol=1e-12) and reg.fre < 1e-12


@pytest.mark.parametrize("phantom, mesh, match", [
    (np.zeros((3, 3)), np.zeros((3, 3)), "not enough: need at least 4"),
    (_fiducials(4), _fiducials(5), "4 phantom fiducials but 5 mesh fiducials"),
    (np.outer(np.arange(5.0), [1.0, 2.0, 3.0]) * 1e-3, _fiducials(5), "phantom fiducials lie on one line"),
    (_fiducials(4), np.outer(np.arange(4.0), [1.0, 0.0, 0.0]) * 1e-3, "mesh fiducials lie on one line"),
    (np.full((4, 3), 0.01), _fiducials(4), "all the same point"),
    (np.where(np.eye(4, 3) > 0, np.nan, _fiducials(4)), _fiducials(4), "NaN"),
    (np.zeros((4, 2)), np.zeros((4, 2)), "must be \\(n, 3\\)"),
])
def test_degenerate_input_is_refused(phantom, mesh, match):
    with pytest.raises(ParameterError, match=match):
        register_points(phantom, mesh)


def test_rigid_matrix_refuses_scale_and_bad_shapes():
    with pytest.raises(ParameterError, match="not a rigid transform"):
        rigid_matrix(np.diag([2.0, 1.0, 1.0, 1.0]).tolist())
    with pytest.raises(ParameterError, match="4x4"):
        rigid_matrix([[1, 0], [0, 1]])
    assert rigid_matrix(np.eye(4).tolist())[3, 3] == 1.0


def _write_points(path, points_m):
    rows = ["x_mm,y_mm,z_mm"] + [",".join(repr(float(v)) for v in p) for p in points_m * 1e3]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return str(path)


def test_cli_json_and_out_file_round_trip(tmp_path, capsys):
    truth = _transform()
    phantom = _fiducials(5)
    a = _write_points(tmp_path / "a.csv", phantom)
    b = _write_points(tmp_path / "b.csv", _apply(truth, phantom))
    out = tmp_path / "T.json"
    assert main(["register", "--phantom-fiducials", a, "--mesh-fiducials", b, "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc == json.loads(out.read_text(encoding="utf-8"))
    assert np.allclose(np.array(doc["matrix"])[:3, 3], truth[:3, 3] * 1e3)  # mm
    assert doc["fre_mm"] < 1e-9
    assert doc["versions"]["larynx_sim"] == larynx_sim_version  # recorded in T.json too
    assert np.allclose(load_registration(out), truth, atol=1e-12)
    assert main(["register", "--phantom-fiducials", a, "--mesh-fiducials", b]) == 0
    assert "FRE" in capsys.readouterr().out


@pytest.mark.parametrize("rows_a, rows_b, match", [
    ("0,0,0\n1,0,0\n2,0,0\n3,0,0\n", "0,0,0\n1,0,0\n0,1,0\n0,0,1\n", "lie on one line"),
    ("0,0,0\n1,0,0\n0,1,0\n0,0,1\n", "0,0,0\n1,0,0\n0,1,0\n", "but 3 mesh fiducials"),
    ("0,0,0\n1,0,0\n0,1,0\nx,0,1\n", "0,0,0\n1,0,0\n0,1,0\n0,0,1\n", "row 4 (line 5): x_mm = 'x'"),
])
def test_cli_bad_fiducials_exit_2(tmp_path, capsys, rows_a, rows_b, match):
    (tmp_path / "a.csv").write_text("x_mm,y_mm,z_mm\n" + rows_a, encoding="utf-8")
    (tmp_path / "b.csv").write_text("x_mm,y_mm,z_mm\n" + rows_b, encoding="utf-8")
    code = main(["register", "--phantom-fiducials", str(tmp_path / "a.csv"),
                 "--mesh-fiducials", str(tmp_path / "b.csv"), "--out", str(tmp_path / "T.json")])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and match in err
    assert not (tmp_path / "T.json").exists()
