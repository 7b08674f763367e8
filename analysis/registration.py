"""Paired-point rigid registration: phantom fiducials onto the mesh's (paper section V).

Given the same fiducials measured in two frames, the rotation R and translation t with
mesh = R phantom + t that minimise the summed squared distances (Kabsch/Umeyama, here
scipy's `Rotation.align_vectors` on the centred points; always a proper rotation, no
scale). FRE, the fiducial registration error, is the RMS distance between the mapped
phantom fiducials and the mesh ones. Four or more pairs are needed (the phantom has
four divots), not all on one line. Inside in metres; the JSON file of `larynx-sim
register` holds the 4x4 matrix in mm.
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.csv_table import read_csv_table
from larynx_sim.models.files.input_files import read_text
from larynx_sim.models.run_limits import FRAME_LIMIT_MM, SHIFT_LIMIT_MM

MIN_PAIRS = 4
MAX_PAIRS = 10_000
POINT_COLUMNS = ("x_mm", "y_mm", "z_mm")
# Points whose second principal spread is below this fraction of the first lie on a line.
_COLLINEAR = 1e-3
_ROTATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Registration:
    """matrix: 4x4 phantom -> mesh [m]; fre: RMS fiducial error [m]; errors: each
    pair's distance after the fit (n,) [m]."""

    matrix: np.ndarray
    fre: float
    errors: np.ndarray

    def to_json_dict(self) -> dict:
        """{"matrix": 4x4 in mm, "fre_mm", "fiducial_errors_mm", "rotation_deg"}."""
        mm = self.matrix.copy()
        mm[:3, 3] *= 1e3
        angle = float(np.degrees(Rotation.from_matrix(self.matrix[:3, :3]).magnitude()))
        return {"matrix": mm.tolist(), "fre_mm": self.fre * 1e3,
                "fiducial_errors_mm": (self.errors * 1e3).tolist(), "rotation_deg": angle}


def _points(name: str, points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ParameterError(f"{name} fiducials have shape {p.shape}: must be (n, 3)")
    if not np.all(np.isfinite(p)):
        raise ParameterError(f"{name} fiducials hold a NaN or infinite coordinate")
    if np.abs(p).max(initial=0.0) > FRAME_LIMIT_MM * 1e-3:
        raise ParameterError(f"{name} fiducials reach {np.abs(p).max() * 1e3:.3g} mm: must be within "
                             f"+-{FRAME_LIMIT_MM:g} mm")
    return p


def _check_spread(name: str, centred: np.ndarray) -> None:
    spread = np.linalg.svd(centred, compute_uv=False)
    if not spread[0] > 0.0:
        raise ParameterError(f"{name} fiducials are all the same point: a rotation is undetermined")
    if spread[1] <= _COLLINEAR * spread[0]:
        raise ParameterError(f"{name} fiducials lie on one line (spread ratio {spread[1] / spread[0]:.2g}): "
                             "the rotation about it is undetermined; use points not all in a row")


def register_points(phantom, mesh) -> Registration:
    """Rigid transform phantom -> mesh from paired points (n >= 4, n, 3) [m], row i of
    one the same fiducial as row i of the other."""
    a, b = _points("phantom", phantom), _points("mesh", mesh)
    if len(a) != len(b):
        raise ParameterError(f"{len(a)} phantom fiducials but {len(b)} mesh fiducials: the rows must pair up")
    if len(a) < MIN_PAIRS:
        raise ParameterError(f"{len(a)} fiducial pairs are not enough: need at least {MIN_PAIRS}")
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    _check_spread("phantom", a - ca)
    _check_spread("mesh", b - cb)
    rotation, _ = Rotation.align_vectors(b - cb, a - ca)
    matrix = np.eye(4)
    matrix[:3, :3] = rotation.as_matrix()
    matrix[:3, 3] = cb - matrix[:3, :3] @ ca
    errors = np.linalg.norm(a @ matrix[:3, :3].T + matrix[:3, 3] - b, axis=1)
    return Registration(matrix=matrix, fre=float(np.sqrt(np.mean(errors**2))), errors=errors)


def read_fiducials_csv(path: str | Path, what: str) -> np.ndarray:
    """(n, 3) fiducials [m] from a CSV with columns x_mm,y_mm,z_mm."""
    table = read_csv_table(path, POINT_COLUMNS, what=f"{what} fiducials file")
    if len(table.rows) > MAX_PAIRS:
        raise ParameterError(f"{table.source}: {len(table.rows)} fiducials are not allowed: at most {MAX_PAIRS}")
    return np.stack([table.numbers(c, FRAME_LIMIT_MM, "mm") for c in POINT_COLUMNS], axis=1) * 1e-3


def rigid_matrix(values, source: str = "matrix") -> np.ndarray:
    """A 4x4 rigid transform [m] from a 4x4 nested list in mm, checked: finite, a
    proper rotation, last row 0 0 0 1."""
    try:
        matrix = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{source}: \"matrix\" must be a 4x4 array of numbers") from None
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ParameterError(f"{source}: \"matrix\" must be a 4x4 array of finite numbers, got shape "
                             f"{matrix.shape}")
    rot = matrix[:3, :3]
    if (not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0])
            or not np.allclose(rot.T @ rot, np.eye(3), atol=_ROTATION_TOLERANCE) or np.linalg.det(rot) <= 0.0):
        raise ParameterError(f"{source}: \"matrix\" is not a rigid transform (its 3x3 part must be a rotation, "
                             "its last row 0 0 0 1)")
    largest = float(np.abs(matrix[:3, 3]).max())
    shift = largest * float(np.linalg.norm(matrix[:3, 3] / largest)) if largest > 0.0 else 0.0  # no overflow
    if shift > SHIFT_LIMIT_MM:
        raise ParameterError(f"{source}: \"matrix\" shifts by {shift:.3g} mm: at most {SHIFT_LIMIT_MM:g} mm is "
                             f"allowed (fiducials lie within +-{FRAME_LIMIT_MM:g} mm)")
    matrix[:3, 3] *= 1e-3
    return matrix


def load_registration(path: str | Path) -> np.ndarray:
    """The 4x4 phantom -> mesh transform [m] from the JSON of `larynx-sim register`."""
    path = Path(path)
    text = read_text(path, "registration file")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"registration file {str(path)!r} is not JSON ({exc})") from None
    if not isinstance(document, dict) or "matrix" not in document:
        raise ParameterError(f"{path}: must be a JSON object with a \"matrix\" (4x4, mm), as written by "
                             "larynx-sim register --json")
    return rigid_matrix(document["matrix"], str(path))


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [deg] of the rotation between two rotation matrices (for tests and reports)."""
    cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))
