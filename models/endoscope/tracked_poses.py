"""Tracked tip poses of the phantom experiment (paper section V): fiber-tip positions and
beam directions, and optionally the endoscope camera's, read from a CSV in mm.

Pose file (CSV, any frame, mm): `x_mm,y_mm,z_mm,dx,dy,dz` (tip position and beam
direction, any length), optionally `cam_x_mm,cam_y_mm,cam_z_mm,cam_dx,cam_dy,cam_dz`
(camera position and view direction) on every row.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.csv_table import read_csv_table

TIP_COLUMNS = ("x_mm", "y_mm", "z_mm", "dx", "dy", "dz")
CAMERA_COLUMNS = ("cam_x_mm", "cam_y_mm", "cam_z_mm", "cam_dx", "cam_dy", "cam_dz")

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
    vectors = np.stack([table.numbers(c) for c in columns], axis=1)
    norms = np.linalg.norm(vectors, axis=1)
    for i in np.flatnonzero(~(norms > 0.0)):
        raise ParameterError(f"{table.where(i)}: {what} ({', '.join(columns)}) is zero: must be a direction")
    return vectors / norms[:, None]


def read_tip_poses(path: str | Path) -> TipPoses:
    """Tip (and camera) poses from a CSV in mm (see the module docstring)."""
    table = read_csv_table(path, TIP_COLUMNS, CAMERA_COLUMNS, what="tip poses file")
    given = [c for c in CAMERA_COLUMNS if table.has(c)]
    if given and len(given) != len(CAMERA_COLUMNS):
        missing = [c for c in CAMERA_COLUMNS if c not in given]
        raise ParameterError(f"{table.source}: camera columns are all or none; missing {', '.join(missing)}")
    positions = np.stack([table.numbers(c) for c in TIP_COLUMNS[:3]], axis=1) * 1e-3
    directions = _unit_rows(table, TIP_COLUMNS[3:], "the beam direction")
    if not given:
        return TipPoses(positions, directions)
    cameras = np.stack([table.numbers(c) for c in CAMERA_COLUMNS[:3]], axis=1) * 1e-3
    return TipPoses(positions, directions, cameras, _unit_rows(table, CAMERA_COLUMNS[3:], "the camera view"))
