import numpy as np
import pytest

from larynx_sim.models.ct.airway import air_mask, check_spacing, select_airway
from larynx_sim.models.ct.volume import read_ct
from larynx_sim.models.errors import InputFileError, ParameterError
from tests.models.ct.ct_volumes import neck_voxels, write_image


@pytest.fixture()
def neck(tmp_path):
    return read_ct(write_image(tmp_path / "neck.nrrd", neck_voxels()))


def test_the_airway_is_the_tube_not_the_outside_air(neck):
    airway = select_airway(neck, air_mask(neck.voxels, -500))
    assert airway.n_components == 2 and airway.n_outside == 1
    tube = (np.asarray(neck.voxels) < -500)[airway.box] & airway.mask
    assert airway.voxels == int(tube.sum()) and airway.voxels < 6000  # the tube, not the 53,000 outside
    assert airway.box[0] == slice(0, 40)  # it runs out through the top and bottom


def test_a_seed_picks_a_component_and_bad_seeds_are_refused(neck):
    centre = neck.index_to_ras(np.array([23.5, 23.5, 20.0]))[0]
    assert select_airway(neck, air_mask(neck.voxels, -500), seed_ras_mm=centre).chosen_by.startswith("seed")
    with pytest.raises(ParameterError, match="outside the image"):
        select_airway(neck, air_mask(neck.voxels, -500), seed_ras_mm=centre + [0.0, 0.0, 500.0])
    with pytest.raises(ParameterError, match="not in the air"):
        select_airway(neck, air_mask(neck.voxels, -500), seed_ras_mm=neck.index_to_ras(np.array([23.5, 10.0, 20]))[0])
    with pytest.raises(ParameterError, match="reaches the image's sides"):
        select_airway(neck, air_mask(neck.voxels, -500), seed_ras_mm=neck.index_to_ras(np.array([1.0, 1.0, 20]))[0])


def test_no_air_and_air_only_at_the_sides_are_refused(tmp_path):
    solid = read_ct(write_image(tmp_path / "solid.nrrd", np.full((10, 12, 12), 40, dtype=np.int16)))
    with pytest.raises(InputFileError, match="no air"):
        select_airway(solid, air_mask(solid.voxels, -500))
    outside = neck_voxels()
    outside[outside < -500] = 40
    outside[:, :, :3] = -1000  # air along one side only
    ct = read_ct(write_image(tmp_path / "outside.nrrd", outside))
    with pytest.raises(InputFileError, match="reach the image's sides"):
        select_airway(ct, air_mask(ct.voxels, -500))


def test_a_coarse_scan_is_refused_naming_its_spacing(tmp_path):
    ct = read_ct(write_image(tmp_path / "coarse.nrrd", neck_voxels(), spacing=(0.5, 0.5, 6.0)))
    with pytest.raises(ParameterError, match=r"spacing \[0.5, 0.5, 6.0\] mm .* too coarse"):
        check_spacing(ct)
    check_spacing(read_ct(write_image(tmp_path / "fine.nrrd", neck_voxels(), spacing=(0.5, 0.5, 3.0))))
