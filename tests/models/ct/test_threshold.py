import numpy as np
import pytest

from larynx_sim.models.ct.threshold import check_threshold, histogram, histogram_threshold
from larynx_sim.models.errors import InputFileError, ParameterError
from tests.models.ct.ct_volumes import SHARED_CT


def _two_peaks(air: float, tissue: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    values = np.concatenate([rng.normal(air, 30, 40_000), rng.normal(tissue, 30, 60_000),
                             rng.uniform(air, tissue, 4_000)])  # a few boundary voxels in between
    return values.astype(np.int16).reshape(10, 104, 100)


def test_the_valley_lies_between_the_peaks_and_moves_with_them():
    a = histogram_threshold(_two_peaks(-950, 40))
    b = histogram_threshold(_two_peaks(-800, 100))
    assert -950 < a.hu < 40 and -800 < b.hu < 100
    assert abs(a.air_peak_hu + 950) <= 10 and abs(b.tissue_peak_hu - 100) <= 10
    assert b.hu > a.hu  # a scan whose air reads higher gets a higher threshold


def test_the_histogram_is_counted_in_slabs_with_values_clipped_in():
    voxels = np.array([[[-2000, -1024, 0], [3071, 5000, 7]]], dtype=np.int16)
    counts = histogram(voxels)
    assert counts.sum() == 6 and counts[0] == 2 and counts[-1] == 2 and counts[1024] == 1


def test_no_air_is_refused_and_the_threshold_range_is_checked():
    with pytest.raises(InputFileError, match="no air"):
        histogram_threshold(np.full((4, 4, 4), 40, dtype=np.int16))
    for bad in (-1025, 3072, float("nan")):
        with pytest.raises(ParameterError, match=r"--threshold-hu .* must be in \[-1024, 3071\]"):
            check_threshold(bad)
    assert check_threshold(-600) == -600.0


@pytest.mark.skipif(not SHARED_CT.is_file(), reason="needs ../shared/data/ct")
def test_the_shared_ct_gets_a_threshold_near_the_lab_label():
    import SimpleITK as sitk

    choice = histogram_threshold(sitk.GetArrayViewFromImage(sitk.ReadImage(str(SHARED_CT))))
    # the lab's label map is this scan below -620 HU; the valley of its histogram is flat from about -650 to -500
    assert -650 <= choice.hu <= -500
