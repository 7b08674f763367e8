"""`larynx-sim import-ct`: every bad input of issue 23 gets one line and exit code 2."""

import numpy as np
import pytest

from larynx_sim.sim.cli.main import main
from tests.models.ct.ct_volumes import neck_voxels, write_dicom_series, write_image


def _fails(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err


def test_a_synthetic_neck_imports_and_the_folder_is_written(tmp_path, capsys):
    scan = write_image(tmp_path / "neck.nii.gz", neck_voxels(shape=(60, 48, 48)))
    assert main(["import-ct", str(scan), "--out", str(tmp_path / "out"), "--crop-below-mm", "10",
                 "--crop-above-mm", "10"]) == 0
    assert "glottis at" in capsys.readouterr().out
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"tissue.stl", "tissue_cropped.stl", "anatomy.toml"}


@pytest.mark.parametrize("case", ["not_an_image", "two_d", "mixed_series", "no_air", "outside_air_only",
                                  "threshold", "seed_outside", "seed_not_air", "coarse",
                                  "label_value_alone"])
def test_bad_input_gets_one_line_and_exit_2(tmp_path, capsys, case):
    out = str(tmp_path / "out")
    neck = neck_voxels()
    if case == "not_an_image":
        (tmp_path / "scan.nrrd").write_text("not an image\n", encoding="utf-8")
        _fails(capsys, ["import-ct", str(tmp_path / "scan.nrrd"), "--out", out], "not an image")
    elif case == "two_d":
        scan = write_image(tmp_path / "flat.nrrd", np.zeros((8, 8), np.int16), spacing=(1, 1), origin=(0, 0),
                           direction=(1, 0, 0, 1))
        _fails(capsys, ["import-ct", str(scan), "--out", out], "2-D image")
    elif case == "mixed_series":
        small = neck_voxels(shape=(4, 16, 16), tube_radius_vox=3, neck_radius_vox=6)
        write_dicom_series(tmp_path / "dcm", small)
        write_dicom_series(tmp_path / "dcm", small, series_uid="1.2.826.0.1.3680043.2.1125.1.2", description="b")
        _fails(capsys, ["import-ct", str(tmp_path / "dcm"), "--out", out], "holds 2 DICOM series")
    elif case == "no_air":
        scan = write_image(tmp_path / "solid.nrrd", np.full((10, 12, 12), 40, np.int16))
        _fails(capsys, ["import-ct", str(scan), "--out", out], "no air")
    elif case == "outside_air_only":
        neck[neck < -500] = 40
        neck[:, :, :3] = -1000
        scan = write_image(tmp_path / "outside.nrrd", neck)
        _fails(capsys, ["import-ct", str(scan), "--out", out, "--threshold-hu", "-500"], "reach the image's sides")
    elif case == "threshold":
        scan = write_image(tmp_path / "neck.nrrd", neck)
        _fails(capsys, ["import-ct", str(scan), "--out", out, "--threshold-hu", "3500"], "[-1024, 3071]")
    elif case == "seed_outside":
        scan = write_image(tmp_path / "neck.nrrd", neck)
        _fails(capsys, ["import-ct", str(scan), "--out", out, "--seed-mm", "0,0,900"], "outside the image")
    elif case == "seed_not_air":
        scan = write_image(tmp_path / "neck.nrrd", neck)
        # RAS of voxel (i, j, k) = (23.5, 10, 20): x = -(10 - 0.5 i), y = -(-20 - 0.5 j), z = 100 + k
        _fails(capsys, ["import-ct", str(scan), "--out", out, "--seed-mm", "1.75,25,120"], "not in the air")
    elif case == "coarse":
        scan = write_image(tmp_path / "coarse.nrrd", neck, spacing=(2.5, 2.5, 3.0))
        _fails(capsys, ["import-ct", str(scan), "--out", out], "too coarse")
    elif case == "label_value_alone":
        scan = write_image(tmp_path / "neck.nrrd", neck)
        _fails(capsys, ["import-ct", str(scan), "--out", out, "--label-value", "1"],
               "--label-value 1 is not allowed without --label")
    assert not (tmp_path / "out").exists()  # nothing half-written

