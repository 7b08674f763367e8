"""The air/tissue threshold of one scan, chosen from its own histogram.

Method (`histogram_threshold`): the histogram of the whole volume in 1 HU bins,
smoothed by a Gaussian of 20 HU; the air peak is its highest point below -500 HU, the
soft-tissue peak its highest point in [-300, 300] HU; the threshold is the lowest point
of the smoothed histogram between the two (the valley: the fewest voxels, that is the
partial-volume voxels of the air-tissue boundary, sit there). Scans differ in noise,
reconstruction kernel and calibration, which moves that valley: the lab's label maps
correspond to about -600 HU on one scan and about -350 HU on another.

The histogram is counted slab by slab, so it needs no copy of the volume.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.errors import InputFileError, ParameterError

HU_RANGE = (-1024, 3071)  # the range a CT's 12 bits hold; a threshold outside it is refused
AIR_BELOW, TISSUE_RANGE = -500, (-300, 300)  # [HU] where the two peaks are looked for
SMOOTHING_HU = 20.0
_SLAB_VOXELS = 8_000_000


@dataclass(frozen=True)
class ThresholdChoice:
    """The threshold [HU] (air is below it), how it was chosen, and the peaks it came from."""

    hu: float
    method: str
    air_peak_hu: float | None = None
    tissue_peak_hu: float | None = None


def check_threshold(hu: float, flag: str = "--threshold-hu") -> float:
    """`hu` as a float if it lies in HU_RANGE, else ParameterError naming the flag."""
    value = float(hu)
    if not (np.isfinite(value) and HU_RANGE[0] <= value <= HU_RANGE[1]):
        raise ParameterError(f"{flag} {hu!r} is not allowed: must be in [{HU_RANGE[0]}, {HU_RANGE[1]}] HU")
    return value


def histogram(voxels: np.ndarray) -> np.ndarray:
    """(4096,) voxel counts per 1 HU bin over HU_RANGE (values outside are clipped in),
    counted in slabs of the first axis."""
    counts = np.zeros(HU_RANGE[1] - HU_RANGE[0] + 1, dtype=np.int64)
    per_slab = max(1, _SLAB_VOXELS // max(1, int(np.prod(voxels.shape[1:]))))
    for start in range(0, voxels.shape[0], per_slab):
        slab = np.asarray(voxels[start:start + per_slab])
        if slab.dtype.kind == "f":
            if not np.isfinite(slab).all():
                raise InputFileError("the CT has NaN or infinite voxels")
            slab = np.rint(slab)
        index = np.clip(slab, *HU_RANGE).astype(np.int64) - HU_RANGE[0]
        counts += np.bincount(index.ravel(), minlength=len(counts))
    return counts


def histogram_threshold(voxels: np.ndarray) -> ThresholdChoice:
    """The valley between the air and soft-tissue peaks (module doc)."""
    from scipy.ndimage import gaussian_filter1d

    counts = histogram(voxels)
    hu = np.arange(HU_RANGE[0], HU_RANGE[1] + 1)
    smooth = gaussian_filter1d(counts.astype(np.float64), SMOOTHING_HU)
    air_zone = hu < AIR_BELOW
    tissue_zone = (hu >= TISSUE_RANGE[0]) & (hu <= TISSUE_RANGE[1])
    if counts[air_zone].sum() == 0:
        raise InputFileError(f"the CT has no air: no voxel below {AIR_BELOW} HU")
    if counts[tissue_zone].sum() == 0:
        raise InputFileError(f"the CT has no soft tissue: no voxel in {list(TISSUE_RANGE)} HU (is it in Hounsfield "
                             "units?)")
    air = int(np.flatnonzero(air_zone)[np.argmax(smooth[air_zone])])
    tissue = int(np.flatnonzero(tissue_zone)[np.argmax(smooth[tissue_zone])])
    valley = air + int(np.argmin(smooth[air:tissue + 1]))
    return ThresholdChoice(hu=float(hu[valley]), method="histogram valley between the air and soft-tissue peaks "
                           f"(Gaussian {SMOOTHING_HU:g} HU)", air_peak_hu=float(hu[air]),
                           tissue_peak_hu=float(hu[tissue]))
