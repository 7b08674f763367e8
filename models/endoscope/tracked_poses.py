"""Tracked tip poses of the phantom experiment (paper section V): fiber-tip positions and
beam directions, and optionally the endoscope camera's, read from a CSV in mm.

Pose file (CSV, any frame, mm): `x_mm,y_mm,z_mm,dx,dy,dz` (tip position and beam
direction, any length), optionally `cam_x_mm,cam_y_mm,cam_z_mm,cam_dx,cam_dy,cam_dz`
(camera position and view direction) on every row. At most MAX_POSES rows; positions
within +-FRAME_LIMIT_MM (models.run_limits).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.csv_table import read_csv_table
from larynx_sim.models.run_limits import FRAME_LIMIT_MM

TIP_COLUMNS = ("x_mm", "y_mm", "z_mm", "dx", "dy", "dz")
CAMERA_COLUMNS = ("cam_x_mm", "cam_y_mm", "cam_z_mm", "cam_dx", "cam_dy", "cam_dz")
MAX_POSES = 100_000  # a phantom experiment's tracked poses: 100 s of video at 1,000 frames/s

@dataclass(frozen=True)
class TipPoses:
    """Tip positions (n, 3) [m] and unit beam directions (n, 3); camera positions
    (n, 3) [m] and unit view directions (n, 3), or None where not tracked."""

    positions: np.ndarray
    directions: np.ndarray
    camera_positions: np.ndarray | None = None
    camera_directions: np.ndarray | None = None

    def transformed(self, matrix: np.ndarray) -> TipPoses:
        """The poses in another frame: x' = R x + t for points, R d for directions."""
        rot, shift = matrix[:3, :3], matrix[:3, 3]
        cams = None if self.camera_positions is None else self.camera_positions @ rot.T + shift
        views = None if self.camera_directions is None else self.camera_directions @ rot.T
        return TipPoses(self.positions @ rot.T + shift, self.directions @ rot.T, cams, views)



def _unit_rows(table, columns: tuple[str, ...], what: str) -> np.ndarray:
    """Unit directions of any finite length: each row scaled by its largest component
    first, so that 1e300 (or 1e-300) normalises exactly, without overflow."""
    vectors = np.stack([table.numbers(c) for c in columns], axis=1)
    scale = np.abs(vectors).max(axis=1)
    for i in np.flatnonzero(~(scale > 0.0)):
        raise ParameterError(f"{table.where(i)}: {what} ({', '.join(columns)}) is zero: must be a direction")
    vectors = vectors / scale[:, None]
    return vectors / np.linalg.norm(vectors, axis=1)[:, None]


def _points(table, columns: tuple[str, ...]) -> np.ndarray:
    """(n, 3) positions [m] of mm columns, each within the frame limit (models.run_limits)."""
    return np.stack([table.numbers(c, FRAME_LIMIT_MM, "mm") for c in columns], axis=1) * 1e-3


def read_tip_poses(path: str | Path) -> TipPoses:
    """Tip (and camera) poses from a CSV in mm (see the module docstring)."""
    table = read_csv_table(path, TIP_COLUMNS, CAMERA_COLUMNS, what="tip poses file")
    given = [c for c in CAMERA_COLUMNS if table.has(c)]
    if given and len(given) != len(CAMERA_COLUMNS):
        missing = [c for c in CAMERA_COLUMNS if c not in given]
        raise ParameterError(f"{table.source}: camera columns are all or none; missing {', '.join(missing)}")
    if len(table.rows) > MAX_POSES:
        raise ParameterError(f"{table.source}: {len(table.rows)} tip poses are not allowed: at most {MAX_POSES}")
    positions = _points(table, TIP_COLUMNS[:3])
    directions = _unit_rows(table, TIP_COLUMNS[3:], "the beam direction")
    if not given:
        return TipPoses(positions, directions)
    cameras = _points(table, CAMERA_COLUMNS[:3])
    return TipPoses(positions, directions, cameras, _unit_rows(table, CAMERA_COLUMNS[3:], "the camera view"))
