"""Analytic kinematics of the endoscope, as the lab framework computes it (facts.md, "The
lab framework in detail"), vectorised over many configurations.

Placement: the base frame's z axis is unit(toward - entry); its rotation is the minimal
rotation taking world z onto that axis (Rodrigues), then a +90 deg turn about its own
z; its origin is `base_offset` behind the entry point on the axis. From the base, per
configuration (curvature kappa [1/m], roll [rad], advance [m]):

    T_tip = T_base Rz(roll) Tz(advance) Arc(kappa, bending_length) Tz(tip_length)

where Arc bends in the frame's x-z plane, toward +x for kappa > 0. The camera and the
working channel sit on the tip face, on either side of the axis (models.endoscope.endoscope_spec,
`bending_plane`). All lengths in metres.
"""

from __future__ import annotations

import numpy as np

from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.se3 import Stations

_TURN_90_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def base_pose(entry: np.ndarray, toward: np.ndarray, design: EndoscopeDesign = EndoscopeDesign()) -> np.ndarray:
    """4x4 pose of the endoscope base in the mesh frame [m], from the entry point and a
    point toward the larynx (both [m])."""
    entry, toward = np.asarray(entry, dtype=float), np.asarray(toward, dtype=float)
    axis = toward - entry
    axis = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, axis), float(z @ axis)
    if v @ v < 1e-24:  # already along z (or against it: half a turn about x)
        rotation = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        k = _skew(v)
        rotation = np.eye(3) + k + k @ k * (1.0 - c) / (v @ v)
    pose = np.eye(4)
    pose[:3, :3] = rotation @ _TURN_90_Z
    pose[:3, 3] = entry - design.base_offset * axis
    return pose


def arc_transforms(kappa: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(N, 4, 4) constant-curvature arcs of `length` [m] bending in x-z toward +x for
    kappa [1/m] > 0 (rotation about y by kappa * length). Broadcasts its arguments."""
    kappa, length = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(length, dtype=float))
    theta = kappa * length
    c, s = np.cos(theta), np.sin(theta)
    small = np.abs(theta) < 1e-8
    safe = np.where(small, 1.0, kappa)
    x = np.where(small, 0.5 * kappa * length * length, (1.0 - c) / safe)
    z = np.where(small, length, s / safe)
    out = np.zeros(kappa.shape + (4, 4))
    out[..., 0, 0], out[..., 0, 2], out[..., 2, 0], out[..., 2, 2] = c, s, -s, c
    out[..., 1, 1] = out[..., 3, 3] = 1.0
    out[..., 0, 3], out[..., 2, 3] = x, z
    return out


def roll_advance(roll: np.ndarray, advance: np.ndarray) -> np.ndarray:
    """(N, 4, 4) Rz(roll) Tz(advance)."""
    roll, advance = np.broadcast_arrays(np.asarray(roll, dtype=float), np.asarray(advance, dtype=float))
    c, s = np.cos(roll), np.sin(roll)
    out = np.zeros(roll.shape + (4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = out[..., 3, 3] = 1.0
    out[..., 2, 3] = advance
    return out


def translation(offset: np.ndarray) -> np.ndarray:
    """4x4 pure translation by `offset` (3,) [m]."""
    out = np.eye(4)
    out[:3, 3] = offset
    return out


class EndoscopeKinematics:
    """The lab's endoscope model on one placement: base pose [m] and design."""

    def __init__(self, base: np.ndarray, design: EndoscopeDesign = EndoscopeDesign()):
        self.base, self.design = np.asarray(base, dtype=float), design
        self.camera_offset = translation(design.camera_position_on_tip_face)
        self.channel_offset = translation(design.channel_position_on_tip_face)

    def bend_start(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4) frame where the bending section starts: base, roll, advance."""
        q = np.atleast_2d(q)
        return self.base @ roll_advance(q[:, Q.ENDOSCOPE_ROLL], q[:, Q.ENDOSCOPE_ADVANCE])

    def tip(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4) pose of the tip face centre (z along the scope) for q (N, >=3) SI."""
        q = np.atleast_2d(q)
        d = self.design
        tip = self.bend_start(q) @ arc_transforms(q[:, Q.ENDOSCOPE_CURVATURE], d.bending_length)
        tip[:, :3, 3] += tip[:, :3, 2] * d.tip_length
        return tip

    def camera(self, tip: np.ndarray) -> np.ndarray:
        """(N, 4, 4) camera poses (looking along z) from tip poses."""
        return tip @ self.camera_offset

    def channel(self, tip: np.ndarray) -> np.ndarray:
        """(N, 4, 4) working-channel exit poses (the instrument's base) from tip poses."""
        return tip @ self.channel_offset

    def backbone(self, q: np.ndarray, spacing: float) -> Stations:
        """Frames along the scope's axis from the base to the tip face, at most `spacing`
        [m] apart (models.se3.Stations, N configurations): the straight advance (its
        longest length split into equal parts, so shorter advances have closer
        stations), the bend, the tip."""
        q = np.atleast_2d(q)
        d = self.design
        n_adv, n_bend, n_tip = (max(1, int(np.ceil(length / spacing - 1e-9)))
                                for length in (d.max_advance, d.bending_length, d.tip_length))
        stations = Stations(len(q))
        start = self.bend_start(q)  # base Rz(roll) Tz(advance): the advance moves along the base's z
        rotation, origin = start[:, :3, :3], start[:, :3, 3]
        base = np.broadcast_to(self.base[:3, 3], origin.shape)
        stations.straight(rotation, base, q[:, Q.ENDOSCOPE_ADVANCE, None] * (np.arange(n_adv) / n_adv)[None, :])
        # the bend: start @ arc_transforms(kappa, s) at each station s, without the 4x4 products
        kappa = q[:, Q.ENDOSCOPE_CURVATURE, None]
        length = d.bending_length * (np.arange(n_bend) / n_bend)[None, :]
        theta = kappa * length
        c, si = np.cos(theta)[..., None], np.sin(theta)[..., None]
        small = np.abs(theta) < 1e-8
        safe = np.where(small, 1.0, kappa)
        x = np.where(small, 0.5 * kappa * length * length, (1.0 - np.cos(theta)) / safe)[..., None]
        z = np.where(small, length, np.sin(theta) / safe)[..., None]
        ex, ey, ez = (rotation[:, None, :, i] for i in range(3))
        x_axis, z_axis = c * ex - si * ez, si * ex + c * ez
        bend = np.stack([x_axis, np.broadcast_to(ey, x_axis.shape), z_axis], axis=-1)
        stations.each(bend, origin[:, None, :] + x * ex + z * ez)
        tip = start @ arc_transforms(q[:, Q.ENDOSCOPE_CURVATURE], d.bending_length)
        stations.straight(tip[:, :3, :3], tip[:, :3, 3], d.tip_length * np.arange(n_tip + 1) / n_tip)
        return stations
