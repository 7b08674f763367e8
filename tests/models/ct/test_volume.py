import numpy as np
import pytest

from larynx_sim.models.ct.volume import read_ct
from larynx_sim.models.errors import InputFileError, ParameterError
from tests.models.ct.ct_volumes import SHARED_CT, neck_voxels, write_dicom_series, write_image


def test_a_nrrd_reads_as_a_view_with_its_geometry_and_ras_negates_x_and_y(tmp_path):
    voxels = neck_voxels()
    ct = read_ct(write_image(tmp_path / "neck.nrrd", voxels))
    assert ct.shape_ijk == (48, 48, 40) and np.array_equal(np.asarray(ct.voxels), voxels)
    assert ct.voxels.base is not None  # SimpleITK's buffer, not a copy
    # index (0, 0, 0) is the origin in LPS; RAS negates x and y; index i runs along -x (LPS), so +x (RAS)
    assert np.allclose(ct.index_to_ras(np.zeros(3)), [[-10.0, 20.0, 100.0]])
    assert np.allclose(ct.index_to_ras(np.array([2.0, 0.0, 3.0])), [[-10.0 + 1.0, 20.0, 103.0]])
    assert np.allclose(ct.ras_to_index(ct.index_to_ras(np.array([3.0, 4.0, 5.0]))), [[3.0, 4.0, 5.0]])
    assert ct.superior_axis == 2 and ct.superior_sign == 1.0 and len(ct.sha256) == 64


def test_a_dicom_series_reads_like_the_nrrd_and_mixed_series_are_named(tmp_path):
    voxels = neck_voxels(shape=(6, 16, 16), tube_radius_vox=3, neck_radius_vox=6)
    write_dicom_series(tmp_path / "dcm", voxels)
    ct = read_ct(tmp_path / "dcm")
    assert ct.kind == "dicom" and np.array_equal(np.asarray(ct.voxels), voxels)
    assert np.allclose(ct.spacing, [0.5, 0.5, 1.0]) and np.allclose(ct.origin, [10.0, -20.0, 100.0])
    write_dicom_series(tmp_path / "dcm", voxels, series_uid="1.2.826.0.1.3680043.2.1125.1.2", description="other")
    with pytest.raises(InputFileError, match=r"2 DICOM series: .*1125\.1\.1 \(6 slices\); .*1125\.1\.2 .*--series"):
        read_ct(tmp_path / "dcm")
    assert read_ct(tmp_path / "dcm", series="1.2.826.0.1.3680043.2.1125.1.2").shape_ijk == (16, 16, 6)


def test_not_an_image_and_a_2d_image_are_refused(tmp_path):
    (tmp_path / "notes.nrrd").write_text("this is not an image\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="not an image"):
        read_ct(tmp_path / "notes.nrrd")
    with pytest.raises(InputFileError, match="2-D image"):
        read_ct(write_image(tmp_path / "flat.nrrd", np.zeros((8, 8), np.int16), spacing=(1, 1), origin=(0, 0),
                            direction=(1, 0, 0, 1)))
    with pytest.raises(InputFileError, match="does not exist"):
        read_ct(tmp_path / "missing.nii.gz")
    with pytest.raises(ParameterError, match="--series is for a DICOM folder"):
        read_ct(write_image(tmp_path / "neck.nrrd", neck_voxels()), series="1.2")


@pytest.mark.skipif(not SHARED_CT.is_file(), reason="needs ../shared/data/ct")
def test_the_shared_ct_spans_the_lab_surface_in_ras():
    ct = read_ct(SHARED_CT)
    corners = ct.index_to_ras(np.array([[0, 0, 0], np.array(ct.shape_ijk) - 1]))
    # the lab's tissue.stl (Slicer, RAS) spans x -10.9..52.3, y 187.4..237.9, z 116.8..205.0 mm
    assert np.allclose(corners.min(axis=0), [-10.4, 188.1, 119.0], atol=0.1)
    assert np.allclose(corners.max(axis=0), [51.6, 237.4, 203.0], atol=0.2)
