"""Laser beam sampling: ray directions uniform over the spherical cap of the beam cone.

The beam leaves the fiber tip along its beam axis, the tip frame's +z axis or, for an
angled-tip fiber, [sin a, 0, cos a] in the tip frame (models.endoscope.instrument_choice), and
diverges with a full angle alpha, so every ray lies within `half_angle` = alpha / 2 of
the axis. The cap is drawn around +z and turned onto the axis by the minimal rotation
(models.endoscope.instrument_choice.axis_rotation). Rays are
uniform in solid angle: cos(theta) uniform in [cos(half_angle), 1], phi uniform in
[0, 2 pi). Every draw comes from the caller's `numpy.random.Generator`, so a given seed
gives the same rays.
"""

from __future__ import annotations

import numpy as np

from larynx_sim.models.endoscope.instrument_choice import axis_rotation
from larynx_sim.models.errors import ParameterError


def laser_directions(n_rays: int, half_angle: float, rng: np.random.Generator, axis=None) -> np.ndarray:
    """(n_rays, 3) float32 unit vectors uniform over the cap of `half_angle` [rad] around
    `axis` (unit (3,), in the caller's frame; None: +z). The draws do not depend on the
    axis: the same rng state gives the +z cap turned onto it."""
    if isinstance(n_rays, bool) or not isinstance(n_rays, (int, np.integer)) or n_rays < 0:
        raise ParameterError(f"n_rays must be a non-negative integer, got {n_rays!r}")
    half_angle = float(half_angle)
    if not np.isfinite(half_angle) or not 0.0 <= half_angle <= np.pi:
        raise ParameterError(f"half_angle must be in [0, pi] rad, got {half_angle!r}")
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    # float32 throughout: the ray engines cast in float32 anyway, and it halves the cost.
    u = rng.random((int(n_rays), 2), dtype=np.float32)
    out = np.empty((int(n_rays), 3), dtype=np.float32)
    cos_t = out[:, 2]
    np.multiply(u[:, 0], np.float32(1.0 - np.cos(half_angle)), out=cos_t)
    np.subtract(np.float32(1.0), cos_t, out=cos_t)
    sin_t = np.sqrt(np.clip(1.0 - cos_t * cos_t, 0.0, 1.0))
    phi = np.float32(2.0 * np.pi) * u[:, 1]
    np.multiply(sin_t, np.cos(phi), out=out[:, 0])
    np.multiply(sin_t, np.sin(phi), out=out[:, 1])
    if axis is not None:
        rotation = axis_rotation(axis)
        if not np.array_equal(rotation, np.eye(3)):
            out = out @ rotation.T.astype(np.float32)
    return out


def _check_pose(pose: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ParameterError(f"pose must be a finite 4x4 matrix, got shape {pose.shape}")
    rot = pose[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) <= 0.0:
        raise ParameterError("pose rotation (upper-left 3x3) must be a proper rotation matrix")
    return pose


def to_tip_frame(pose: np.ndarray, local_directions: np.ndarray) -> np.ndarray:
    """Directions given in the tip frame rotated into the world (n, 3)."""
    pose = _check_pose(pose)
    local = np.asarray(local_directions, dtype=float).reshape(-1, 3)
    return local @ pose[:3, :3].T


def beam_rays(
    pose: np.ndarray, n_rays: int, half_angle: float, rng: np.random.Generator, axis=None
) -> tuple[np.ndarray, np.ndarray]:
    """Origins (n, 3) [m] at the tip and unit world directions (n, 3) of one laser shot.

    pose: 4x4 tip pose in the world [m]; the beam points along `axis` in the tip frame
    (None: its z axis).
    """
    pose = _check_pose(pose)
    directions = to_tip_frame(pose, laser_directions(n_rays, half_angle, rng, axis))
    origins = np.broadcast_to(pose[:3, 3], directions.shape).copy()
    return origins, directions
