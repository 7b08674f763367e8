"""The airway of a CT: one connected component of its air.

Air is every voxel below the threshold (or, from a label map, every voxel labelled as
air). Its components are face-connected (6-neighbour: a diagonal touch of two voxels
does not join two cavities). Air outside the body reaches the image's sides, so a
component that touches any face of the volume other than its superior and inferior
ones is outside air and never the airway (the airway itself runs out through the top
and bottom of a neck CT). Of the others, the automatic choice is the one that spans
the most of the superior axis (the air column from the pharynx to the trachea), the
larger on a tie; `seed_ras` picks the component at a point instead.

Memory: the air mask (1 byte a voxel) and the component labels (4 bytes a voxel) of
the whole volume, then only the chosen component's bounding box; the mask is freed
once labelled, so a 2-byte-a-voxel CT needs about 3.5x its size at the peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.ct.volume import CtVolume
from larynx_sim.models.errors import InputFileError, ParameterError

MAX_SPACING_MM = 5.0  # a voxel edge beyond this cannot resolve a 5-10 mm glottis
MAX_IN_PLANE_MM = 2.0  # across the superior axis
MIN_SPAN_MM = 10.0  # an airway spans at least this much of the superior axis
MIN_VOLUME_MM3 = 200.0
_SLAB_VOXELS = 8_000_000


@dataclass(frozen=True)
class AirwayComponent:
    """The chosen air component: its mask on the box `box` (slices of the volume's
    (k, j, i) axes, one voxel wider than the component where the volume allows), its
    voxel count and volume [mm^3], how it was chosen, and how many air components
    there were and how many of them touched the sides."""

    mask: np.ndarray
    box: tuple[slice, slice, slice]
    voxels: int
    volume_mm3: float
    chosen_by: str
    n_components: int
    n_outside: int


def check_spacing(ct: CtVolume) -> None:
    """ParameterError for a scan too coarse to resolve the airway."""
    axis = ct.superior_axis
    in_plane = [s for a, s in enumerate(ct.spacing) if a != axis]
    if max(ct.spacing) > MAX_SPACING_MM or max(in_plane) > MAX_IN_PLANE_MM:
        raise ParameterError(
            f"the CT's voxel spacing {np.round(ct.spacing, 3).tolist()} mm (i, j, k) is too coarse to resolve the "
            f"airway: at most {MAX_IN_PLANE_MM:g} mm across the superior axis and {MAX_SPACING_MM:g} mm along it")


def _slab_compare(voxels: np.ndarray, compare, value) -> np.ndarray:
    """(K, J, I) bool: compare(voxels, value), computed slab by slab into one mask."""
    out = np.empty(voxels.shape, dtype=bool)
    per_slab = max(1, _SLAB_VOXELS // max(1, int(np.prod(voxels.shape[1:]))))
    for start in range(0, voxels.shape[0], per_slab):
        compare(voxels[start:start + per_slab], value, out=out[start:start + per_slab])
    return out


def air_mask(voxels: np.ndarray, threshold_hu: float) -> np.ndarray:
    """(K, J, I) bool: voxels below the threshold."""
    return _slab_compare(voxels, np.less, threshold_hu)


def label_air_mask(labels: np.ndarray, air_value: int) -> np.ndarray:
    """(K, J, I) bool: voxels of a label map equal to `air_value`."""
    return _slab_compare(labels, np.equal, air_value)


def _side_labels(labels: np.ndarray, superior_array_axis: int) -> set[int]:
    """Component labels on the volume's faces other than the two normal to the superior axis."""
    found: set[int] = set()
    for axis in range(3):
        if axis == superior_array_axis:
            continue
        for end in (0, -1):
            face = np.take(labels, end, axis=axis)
            found |= set(np.unique(face).tolist())
    found.discard(0)
    return found


def _seed_voxel(ct: CtVolume, seed_ras_mm) -> tuple[int, int, int]:
    """The (k, j, i) voxel holding `seed_ras_mm`, or ParameterError if outside the image."""
    ijk = ct.ras_to_index(np.asarray(seed_ras_mm, dtype=float))[0]
    index = np.rint(ijk).astype(int)
    size = np.array(ct.shape_ijk)
    if np.any(index < 0) or np.any(index >= size):
        lo, hi = ct.index_to_ras(np.zeros(3))[0], ct.index_to_ras(size - 1)[0]
        box = np.round(np.array([np.minimum(lo, hi), np.maximum(lo, hi)]), 1).tolist()
        raise ParameterError(f"--seed-mm {np.round(seed_ras_mm, 2).tolist()} lies outside the image: RAS box "
                             f"{box[0]}..{box[1]} mm")
    return int(index[2]), int(index[1]), int(index[0])


def select_airway(ct: CtVolume, air: np.ndarray, seed_ras_mm=None, what: str = "below the threshold") -> \
        AirwayComponent:
    """The airway component of the air mask `air` (consumed: its buffer is freed once
    labelled); module doc for the rule. `what` says how the air was found, for errors."""
    from scipy import ndimage

    if not air.any():
        raise InputFileError(f"the CT has no air: no voxel {what}")
    labels = np.empty(air.shape, dtype=np.int32)
    n = ndimage.label(air, output=labels)
    del air
    superior = 2 - ct.superior_axis  # array axes are (k, j, i)
    outside = _side_labels(labels, superior)
    boxes = ndimage.find_objects(labels)
    voxel_mm3 = float(np.prod(ct.spacing))
    if seed_ras_mm is not None:
        k, j, i = _seed_voxel(ct, seed_ras_mm)
        chosen = int(labels[k, j, i])
        if chosen == 0:
            raise ParameterError(f"--seed-mm {np.round(seed_ras_mm, 2).tolist()} is not in the air: voxel (i, j, k) = "
                                 f"{[i, j, k]} holds {float(ct.voxels[k, j, i]):g}, not {what}")
        if chosen in outside:
            raise ParameterError(f"--seed-mm {np.round(seed_ras_mm, 2).tolist()} lies in air that reaches the image's "
                                 "sides: air outside the body, not the airway")
        how = f"seed {np.round(seed_ras_mm, 2).tolist()} mm"
    else:
        spacing_along = ct.spacing[ct.superior_axis]
        candidates = []
        for index, box in enumerate(boxes, start=1):
            if box is None or index in outside:
                continue
            span = (box[superior].stop - box[superior].start) * spacing_along
            candidates.append((span, index))
        if not candidates:
            raise InputFileError(f"all {n} air component(s) of the CT reach the image's sides: that is air outside "
                                 "the body, and no air column is left for the airway (pass --seed-mm inside it, "
                                 "or crop the scan less tightly)")
        longest = max(span for span, _ in candidates)
        # voxel counts of the longest only, each in its own box (a bincount of the labels would copy them as int64)
        sizes = {index: int(np.count_nonzero(labels[boxes[index - 1]] == index))
                 for span, index in candidates if round(span, 6) == round(longest, 6)}
        chosen = max(sizes, key=lambda index: (sizes[index], -index))
        if longest < MIN_SPAN_MM or sizes[chosen] * voxel_mm3 < MIN_VOLUME_MM3:
            raise InputFileError(f"the largest air column inside the body spans {longest:.1f} mm and "
                                 f"{sizes[chosen] * voxel_mm3:.0f} mm^3: an airway spans at least {MIN_SPAN_MM:g} mm "
                                 f"and {MIN_VOLUME_MM3:g} mm^3")
        how = "automatic: the air component inside the body spanning most of the superior axis"
    box = tuple(slice(max(0, s.start - 1), min(size, s.stop + 1))
                for s, size in zip(boxes[chosen - 1], labels.shape))
    mask = labels[box] == chosen
    count = int(mask.sum())
    return AirwayComponent(mask=mask, box=box, voxels=count, volume_mm3=count * voxel_mm3, chosen_by=how,
                           n_components=int(n), n_outside=len(outside))
