"""The endoscope's body at a start pose, and how far it is from the tissue: the geometry
of the placement search (sim.planning.placement).

- `bodies_from_tips`: a start given by its tip face (position, direction, the
  direction the bending section curves toward, and its curvature) gives, back through
  the lab's kinematics (models.endoscope.endoscope_kinematics: T_tip = T_base Rz(roll)
  Arc(kappa) Tz(tip_length), zero advance), the base frame, hence the entry point, the
  axis and the roll, and the points of its backbone from the tip face back to the base.
  Of the two equal backbones (kappa and the scope turned half a turn with -kappa),
  the one whose roll is within the scope's +-100 deg; the tip frames returned are the
  scope's own (turned where it was), so its camera sits on their -y side.
- `DistanceGrid`: a lower bound on the distance to the tissue surface, looked up in a
  grid of Euclidean distances to the voxels the surface passes through (scipy's
  exact EDT; the voxels are those of points on every face no more than half a voxel
  apart), so a search over tens of thousands of poses costs array indexing; the
  poses it keeps are measured exactly (models.anatomy.surface_distance).
Lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from larynx_sim.models.anatomy.surface_distance import subdivision_points
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.endoscope.endoscope_kinematics import arc_transforms
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign

MAX_GRID_VOXELS = 40_000_000
_GRID_MARGIN = 8e-3  # [m] of grid around the surface's bounds


class DistanceGrid:
    """Lower bounds on the distance to a surface [m], from a voxel grid."""

    def __init__(self, mesh: TriangleMesh, voxel: float = 0.25e-3):
        from scipy.ndimage import distance_transform_edt

        lo, hi = mesh.bounds[0] - _GRID_MARGIN, mesh.bounds[1] + _GRID_MARGIN
        voxel = max(voxel, float(np.cbrt(np.prod(hi - lo) / MAX_GRID_VOXELS)))
        shape = np.ceil((hi - lo) / voxel).astype(np.int64) + 1
        points, _ = subdivision_points(mesh.vertices[mesh.faces], voxel / 2.0)
        index = np.clip(np.floor((points - lo) / voxel).astype(np.int64), 0, shape - 1)
        empty = np.ones(tuple(shape), dtype=bool)
        empty[index[:, 0], index[:, 1], index[:, 2]] = False
        self.distance = distance_transform_edt(empty).astype(np.float32) * voxel
        self.origin, self.voxel, self.shape = lo, voxel, shape
        # a point and its voxel's centre, a sample and its voxel's centre: each within half a diagonal; the
        # surface and its nearest sample: within half a voxel
        self.slack = float(np.sqrt(3.0) * voxel + voxel / 2.0)

    def lower_bound(self, points: np.ndarray) -> np.ndarray:
        """(n,) a distance no larger than each point's distance to the surface [m]
        (points outside the grid: at least the grid's margin less the slack)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        index = np.floor((p - self.origin) / self.voxel + 0.5).astype(np.int64)
        inside = np.all((index >= 0) & (index < self.shape), axis=1)
        out = np.full(len(p), _GRID_MARGIN - self.slack)
        i = index[inside]
        out[inside] = self.distance[i[:, 0], i[:, 1], i[:, 2]] - self.slack
        return np.maximum(out, 0.0)


@dataclass(frozen=True)
class StartBodies:
    """n start poses: entry points (n, 3) [m], base axes (n, 3), rolls (n,) [rad],
    curvatures (n,) [1/m], tip frames (n, 4, 4), backbone points (n, S, 3) from the tip
    face back to the base."""

    entry: np.ndarray
    axis: np.ndarray
    roll: np.ndarray
    curvature: np.ndarray
    tip: np.ndarray
    backbone: np.ndarray


def tip_frames(tips: np.ndarray, directions: np.ndarray, bend_toward: np.ndarray) -> np.ndarray:
    """(n, 4, 4) tip frames: z along `directions`, x the part of `bend_toward` normal to it."""
    z = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    x = bend_toward - np.einsum("ij,ij->i", bend_toward, z)[:, None] * z
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    frames = np.zeros((len(tips), 4, 4))
    frames[:, :3, 0], frames[:, :3, 1], frames[:, :3, 2] = x, np.cross(z, x), z
    frames[:, :3, 3], frames[:, 3, 3] = tips, 1.0
    return frames


def _zero_roll_axes(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) x and y axes of the base frame at zero roll for base axes `axis` (n, 3):
    base_pose's minimal rotation of world z onto the axis, turned 90 deg about it,
    applied to (0, 1, 0) and (-1, 0, 0)."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    c = axis @ z
    vv = np.einsum("ij,ij->i", v, v)
    k = np.where(vv > 1e-24, (1.0 - c) / np.where(vv > 1e-24, vv, 1.0), 0.0)

    def rotate(w: np.ndarray) -> np.ndarray:
        vw = np.cross(v, w)
        return w + vw + k[:, None] * np.cross(v, vw)

    x0, y0 = rotate(np.array([0.0, 1.0, 0.0])), rotate(np.array([-1.0, 0.0, 0.0]))
    down = (vv <= 1e-24) & (c < 0)  # against z: half a turn about x, as base_pose
    x0[down], y0[down] = np.array([0.0, -1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    return x0, y0


def bodies_from_tips(tips: np.ndarray, directions: np.ndarray, bend_toward: np.ndarray, curvature: np.ndarray,
                     design: EndoscopeDesign = EndoscopeDesign(), spacing: float = 1.0e-3) -> StartBodies:
    """The starts whose tip faces are at `tips` (n, 3) looking along `directions`, the
    bending section curving toward `bend_toward` by `curvature` [1/m] >= 0 (module doc)."""
    frames = tip_frames(tips, directions, bend_toward)
    kappa = np.asarray(curvature, dtype=float)
    arc = arc_transforms(kappa, np.full(len(kappa), design.bending_length))
    arc[:, :3, 3] += arc[:, :3, 2] * design.tip_length  # Arc(kappa) Tz(tip_length)
    base = frames @ np.linalg.inv(arc)  # T_base Rz(roll)
    axis, origin = base[:, :3, 2], base[:, :3, 3]
    entry = origin + design.base_offset * axis
    x0, y0 = _zero_roll_axes(axis)
    x = base[:, :3, 0]
    rolls = np.arctan2(np.einsum("ij,ij->i", x, y0), np.einsum("ij,ij->i", x, x0))
    turned = np.abs(rolls) > design.max_roll + 1e-9  # the same backbone, the scope turned half a turn
    rolls = np.where(turned, np.angle(np.exp(1j * (rolls + np.pi))), rolls)
    kappas = np.where(turned, -kappa, kappa)
    frames[turned, :3, :2] *= -1.0  # Rz(pi): x and y reversed
    n_bend = max(1, int(np.ceil(design.bending_length / spacing)))
    n_tip = max(1, int(np.ceil(design.tip_length / spacing)))
    s = design.bending_length * np.arange(n_bend + 1) / n_bend
    bend = base[:, None] @ arc_transforms(kappa[:, None], s[None, :])
    end = bend[:, -1]
    along = design.tip_length * np.arange(1, n_tip + 1) / n_tip
    tip_points = end[:, None, :3, 3] + along[None, :, None] * end[:, None, :3, 2]
    backbone = np.concatenate([tip_points[:, ::-1], bend[:, ::-1, :3, 3]], axis=1)
    return StartBodies(entry=entry, axis=axis, roll=rolls, curvature=kappas, tip=frames, backbone=backbone)


def select(bodies: StartBodies, rows: np.ndarray) -> StartBodies:
    """The starts `rows` of `bodies`."""
    return StartBodies(*(getattr(bodies, f)[rows] for f in ("entry", "axis", "roll", "curvature", "tip", "backbone")))
