"""Reading a CT volume with its geometry: NRRD, NIfTI or a DICOM series folder (SimpleITK).

A `CtVolume` holds the voxels as a NumPy view of SimpleITK's own buffer (no copy: a
300 MB scan stays 300 MB) in SimpleITK's (k, j, i) = (slice, row, column) order, and
the geometry that maps a voxel index to the patient frame. Scanners write LPS
(left-posterior-superior) millimetres; 3D Slicer exports STL in RAS (x and y negated),
and so does larynx-sim (`index_to_ras`), so that surfaces made here lie on the shared
ones. Lengths here are millimetres, as in the file: this module is at the file's edge.

Bad input is refused with one line: a file that is not an image, a 2-D image, a vector
(colour) image, a DICOM folder with mixed series (they are named, pick one with
`series`), a volume larger than MAX_VOXELS.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
from pathlib import Path

import numpy as np

from larynx_sim.models.errors import InputFileError, ParameterError

MAX_VOXELS = 800_000_000  # 1.6 GB of int16; 4x of it still fits a 24 GB machine
LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0])
_HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class CtVolume:
    """A CT volume: voxels (K, J, I) in Hounsfield units (a view of `image`'s buffer),
    spacing (3,) [mm] and origin (3,) [mm, LPS] in index order (i, j, k), direction
    (3, 3) (columns: the LPS direction of index axes i, j, k), the source's SHA-256, its
    path and kind ("nrrd", "nifti", "dicom")."""

    image: object  # the SimpleITK image that owns the buffer of `voxels`
    voxels: np.ndarray
    spacing: np.ndarray
    origin: np.ndarray
    direction: np.ndarray
    sha256: str
    source: str
    kind: str

    @property
    def shape_ijk(self) -> tuple[int, int, int]:
        """Voxels along index axes i, j, k."""
        k, j, i = self.voxels.shape
        return i, j, k

    def index_to_ras(self, ijk: np.ndarray) -> np.ndarray:
        """(n, 3) continuous voxel indices (i, j, k) -> (n, 3) RAS [mm]."""
        ijk = np.asarray(ijk, dtype=np.float64).reshape(-1, 3)
        lps = self.origin + (ijk * self.spacing) @ self.direction.T
        return lps @ LPS_TO_RAS.T

    def ras_to_index(self, ras: np.ndarray) -> np.ndarray:
        """(n, 3) RAS [mm] -> (n, 3) continuous voxel indices (i, j, k)."""
        lps = np.asarray(ras, dtype=np.float64).reshape(-1, 3) @ LPS_TO_RAS.T
        return np.linalg.solve(self.direction, (lps - self.origin).T).T / self.spacing

    @property
    def superior_axis(self) -> int:
        """Index axis (0 = i, 1 = j, 2 = k) closest to the patient's superior direction."""
        return int(np.argmax(np.abs(self.direction[2])))

    @property
    def superior_sign(self) -> float:
        """+1 if the index grows toward superior along `superior_axis`, else -1."""
        return float(np.sign(self.direction[2, self.superior_axis]))


def file_sha256(paths: list[Path]) -> str:
    """SHA-256 over the bytes of `paths` in the given order (one file, or a DICOM series
    in slice order)."""
    digest = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as handle:
            while chunk := handle.read(_HASH_CHUNK):
                digest.update(chunk)
    return digest.hexdigest()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    # ITK messages open with a source location; the last sentence says what went wrong
    return text[-240:]


def _series_files(folder: Path, series: str | None) -> list[str]:
    import SimpleITK as sitk

    ids = list(sitk.ImageSeriesReader.GetGDCMSeriesIDs(str(folder)))
    if not ids:
        raise InputFileError(f"CT folder '{folder}' holds no DICOM series (no readable .dcm slices)")
    if series is None and len(ids) > 1:
        named = "; ".join(f"{uid} ({len(sitk.ImageSeriesReader.GetGDCMSeriesFileNames(str(folder), uid))} slices)"
                          for uid in ids)
        raise InputFileError(f"CT folder '{folder}' holds {len(ids)} DICOM series: {named}; pick one with "
                             f"--series UID")
    if series is not None and series not in ids:
        raise InputFileError(f"--series {series!r} is not in '{folder}': it holds {', '.join(ids)}")
    return list(sitk.ImageSeriesReader.GetGDCMSeriesFileNames(str(folder), series or ids[0]))


def _read_header(reader, where: str) -> None:
    """Refuse before reading the voxels: not an image, not 3-D, colour, too large."""
    try:
        reader.ReadImageInformation()
    except RuntimeError as exc:
        raise InputFileError(f"{where} is not an image SimpleITK can read (NRRD, NIfTI, DICOM): "
                             f"{_one_line(exc)}") from None
    size = tuple(reader.GetSize())
    if len(size) != 3 or min(size) < 2:
        raise InputFileError(f"{where} is a {len(size)}-D image of size {list(size)}: a CT volume must be 3-D with "
                             "at least 2 voxels along each axis")
    if reader.GetNumberOfComponents() != 1:
        raise InputFileError(f"{where} has {reader.GetNumberOfComponents()} components per voxel: a CT volume "
                             "has one (Hounsfield units)")
    if int(np.prod(size)) > MAX_VOXELS:
        raise ParameterError(f"{where} has {int(np.prod(size)):,} voxels: at most {MAX_VOXELS:,} are allowed "
                             "(crop it to the neck first)")


def read_image(path: str | Path, series: str | None = None, what: str = "CT"):
    """(SimpleITK image, kind, files) of a NRRD or NIfTI file or a DICOM series folder."""
    import SimpleITK as sitk

    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{what} '{path}' does not exist")
    if path.is_dir():
        files = _series_files(path, series)
        reader = sitk.ImageSeriesReader()
        reader.SetFileNames(files)
        where, kind = f"DICOM series in '{path}'", "dicom"
        header = sitk.ImageFileReader()
        header.SetFileName(files[0])
        try:
            header.ReadImageInformation()
        except RuntimeError as exc:
            raise InputFileError(f"{where}: {_one_line(exc)}") from None
        if len(files) < 2:
            raise InputFileError(f"{where} has {len(files)} slice: a CT volume must be 3-D")
        if len(files) * int(np.prod(header.GetSize()[:2])) > MAX_VOXELS:
            raise ParameterError(f"{where} has more than {MAX_VOXELS:,} voxels (crop it to the neck first)")
    else:
        if series is not None:
            raise ParameterError(f"--series is for a DICOM folder; '{path}' is a file")
        reader = sitk.ImageFileReader()
        reader.SetFileName(str(path))
        where = f"{what} file '{path}'"
        _read_header(reader, where)
        name = path.name.lower()
        kind = "nifti" if name.endswith((".nii", ".nii.gz")) else "nrrd" if name.endswith((".nrrd", ".nhdr")) \
            else path.suffix.lstrip(".").lower() or "image"
        files = [str(path)]
    try:
        image = reader.Execute()
    except RuntimeError as exc:
        raise InputFileError(f"{where} could not be read: {_one_line(exc)}") from None
    if image.GetDimension() != 3 or min(image.GetSize()) < 2:
        raise InputFileError(f"{where} is a {image.GetDimension()}-D image of size {list(image.GetSize())}: a CT "
                             "volume must be 3-D with at least 2 voxels along each axis")
    if image.GetNumberOfComponentsPerPixel() != 1:
        raise InputFileError(f"{where} has {image.GetNumberOfComponentsPerPixel()} components per voxel: one is "
                             "needed")
    return image, kind, [Path(f) for f in files]


def read_ct(path: str | Path, series: str | None = None) -> CtVolume:
    """The CT volume at `path` (a NRRD or NIfTI file, or a folder with one DICOM series,
    or with several and `series` naming one)."""
    import SimpleITK as sitk

    image, kind, files = read_image(path, series)
    voxels = sitk.GetArrayViewFromImage(image)  # (k, j, i), no copy
    spacing = np.asarray(image.GetSpacing(), dtype=np.float64)
    if not (np.isfinite(spacing).all() and (spacing > 0).all()):
        raise InputFileError(f"CT '{path}' has voxel spacing {spacing.tolist()} mm: each must be finite and > 0")
    direction = np.asarray(image.GetDirection(), dtype=np.float64).reshape(3, 3)
    if abs(abs(np.linalg.det(direction)) - 1.0) > 1e-3:
        raise InputFileError(f"CT '{path}' has a degenerate direction matrix {direction.round(4).tolist()}")
    return CtVolume(image=image, voxels=voxels, spacing=spacing, origin=np.asarray(image.GetOrigin(), dtype=float),
                    direction=direction, sha256=file_sha256(files), source=str(Path(path).resolve()), kind=kind)


@dataclass(frozen=True)
class LabelMap:
    """A label map's voxels (K, J, I), a view of `image`'s buffer (kept alive here)."""

    image: object
    voxels: np.ndarray


def read_label(path: str | Path, ct: CtVolume) -> LabelMap:
    """The label map at `path` on `ct`'s grid (same size, spacing, origin and direction
    within 1e-3 mm); InputFileError otherwise."""
    import SimpleITK as sitk

    image, _, _ = read_image(path, what="label map")
    where = f"label map '{path}'"
    if tuple(image.GetSize()) != ct.shape_ijk:
        raise InputFileError(f"{where} has size {list(image.GetSize())}: it must be on the CT's grid "
                             f"{list(ct.shape_ijk)}")
    for name, mine, theirs in (("spacing", image.GetSpacing(), ct.spacing), ("origin", image.GetOrigin(), ct.origin),
                               ("direction", image.GetDirection(), ct.direction.ravel())):
        if not np.allclose(mine, theirs, atol=1e-3):
            raise InputFileError(f"{where} has {name} {np.round(mine, 4).tolist()}: the CT's is "
                                 f"{np.round(theirs, 4).tolist()} (resample it onto the CT's grid)")
    voxels = sitk.GetArrayViewFromImage(image)
    if voxels.dtype.kind not in "iub":
        raise InputFileError(f"{where} has {voxels.dtype} voxels: a label map has integer labels")
    return LabelMap(image=image, voxels=voxels)
