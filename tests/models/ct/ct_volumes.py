"""Small CT volumes for the tests: a synthetic neck (an air tube inside a tissue
cylinder, outside air around it) and crops of the shared CT, written with SimpleITK."""

from pathlib import Path

import numpy as np

from tests.paths import SHARED

SHARED_CT = SHARED / "ct" / "TCGA-BA-4074" / "ct.nrrd"
SHARED_LABEL = SHARED / "ct" / "TCGA-BA-4074" / "tissue-label.nrrd"


def neck_voxels(shape=(40, 48, 48), tube_radius_vox=6.0, neck_radius_vox=18.0, air=-1000, tissue=40) -> np.ndarray:
    """(K, J, I) int16: tissue inside a cylinder along k, an air tube along its axis,
    air outside (it reaches the image's sides)."""
    k, j, i = np.indices(shape)
    cj, ci = (shape[1] - 1) / 2, (shape[2] - 1) / 2
    r = np.hypot(j - cj, i - ci + 2.0 * np.sin(k / 8.0))  # a gently curved tube
    out = np.where(r <= neck_radius_vox, tissue, air).astype(np.int16)
    out[np.hypot(j - cj, i - ci) > neck_radius_vox] = air
    out[r <= tube_radius_vox] = air
    return out


def write_image(path: Path, voxels: np.ndarray, spacing=(0.5, 0.5, 1.0), origin=(10.0, -20.0, 100.0),
                direction=(-1, 0, 0, 0, -1, 0, 0, 0, 1)) -> Path:
    import SimpleITK as sitk

    image = sitk.GetImageFromArray(voxels)
    image.SetSpacing(spacing)
    image.SetOrigin(origin)
    image.SetDirection(direction)
    sitk.WriteImage(image, str(path), useCompression=True)
    return path


def write_dicom_series(folder: Path, voxels: np.ndarray, spacing=(0.5, 0.5, 1.0), origin=(10.0, -20.0, 100.0),
                       series_uid="1.2.826.0.1.3680043.2.1125.1.1", description="neck") -> Path:
    """One DICOM file per slice (k), identity direction, with its position and spacing."""
    import SimpleITK as sitk

    folder.mkdir(parents=True, exist_ok=True)
    writer = sitk.ImageFileWriter()
    writer.KeepOriginalImageUIDOn()
    for k in range(voxels.shape[0]):
        image = sitk.GetImageFromArray(voxels[k])
        image.SetSpacing(spacing[:2])
        z = origin[2] + k * spacing[2]
        for tag, value in (("0008|0060", "CT"), ("0020|000e", series_uid), ("0020|000d", series_uid + ".0"),
                           ("0008|103e", description), ("0020|0032", f"{origin[0]}\\{origin[1]}\\{z}"),
                           ("0020|0037", "1\\0\\0\\0\\1\\0"), ("0020|0013", str(k + 1)),
                           ("0018|0050", str(spacing[2])), ("0008|0008", "DERIVED\\SECONDARY"),
                           ("0008|0018", f"{series_uid}.{k + 1}")):
            image.SetMetaData(tag, value)
        writer.SetFileName(str(folder / f"{description}_{series_uid.rsplit('.', 1)[-1]}_{k:03d}.dcm"))
        writer.Execute(image)
    return folder


def shared_ct_crop(path: Path, kji=(slice(0, 29), slice(5, 90), slice(15, 115)), source: Path = SHARED_CT) -> Path:
    """The shared CT (or its label map) cropped to the airway's neighbourhood (geometry
    kept), as NRRD."""
    import SimpleITK as sitk

    image = sitk.ReadImage(str(source))
    k, j, i = kji
    crop = image[i.start:i.stop, j.start:j.stop, k.start:k.stop]
    sitk.WriteImage(crop, str(path), useCompression=True)
    return path
