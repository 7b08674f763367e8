"""Rigid transforms: the SE(3) exponential of a twist, as 4x4 homogeneous matrices."""

import numpy as np


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector, so that hat(w) @ v == cross(w, v)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_twist(twist: np.ndarray, length: float) -> np.ndarray:
    """exp(hat(xi) * length) for a twist xi = [v, w] (linear part first, as in the paper).

    Closed form (Lynch and Park, Modern Robotics, eq. 3.88): with theta = |w| length,
    R = I + sin(theta) K + (1 - cos(theta)) K^2 and
    p = (I length + (1 - cos(theta)) / |w| K + (length - sin(theta) / |w|) K^2) v,
    where K = hat(w / |w|). Length in metres, v dimensionless, w in rad/m.
    """
    twist = np.asarray(twist, dtype=float)
    v, w = twist[:3], twist[3:]
    transform = np.eye(4)
    norm_w = float(np.linalg.norm(w))
    if norm_w * abs(length) < 1e-12:
        transform[:3, 3] = v * length
        return transform
    theta = norm_w * length
    k = hat(w / norm_w)
    k2 = k @ k
    transform[:3, :3] = np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * k2
    transform[:3, 3] = (np.eye(3) * length + (1.0 - np.cos(theta)) / norm_w * k
                        + (length - np.sin(theta) / norm_w) * k2) @ v
    return transform


def translation_z(length: float) -> np.ndarray:
    """Pure translation by `length` [m] along the local z axis."""
    transform = np.eye(4)
    transform[2, 3] = length
    return transform


def perpendicular(axis: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to the unit `axis`: cross([1, 0, 0], axis), or
    cross([0, 1, 0], axis) where the axis is within about 25 deg of x (a fixed rule, so
    equal axes give equal frames)."""
    axis = np.asarray(axis, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    side = np.cross(helper, axis)
    return side / np.linalg.norm(side)


class Stations:
    """Frames along a backbone for many configurations, kept compact: centres (N, S, 3)
    [m] and rotations, one (N, 3, 3) per run of stations that share it (a straight run)
    or one per station (an arc). `frames()` expands them to (N, S, 4, 4); `rotations`
    picks the rotations of chosen stations without expanding the others."""

    def __init__(self, n: int):
        self.n = n
        self._centres, self._rotations, self._counts = [], [], []  # per run: (N, s, 3), (N, r, 3, 3), (s, r)

    def straight(self, rotation: np.ndarray, origin: np.ndarray, offsets) -> None:
        """Stations origin + offset * rotation's z: (N, 3, 3), (N, 3), offsets [m] (S,) or
        (N, S); a station at the origin alone where offsets is [0]."""
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape == (1,) and offsets[0] == 0.0:
            centres = origin[:, None, :]
        else:
            along = offsets[None, :, None] if offsets.ndim == 1 else offsets[:, :, None]
            centres = origin[:, None, :] + along * rotation[:, None, :, 2]
        self._centres.append(centres)
        self._rotations.append(rotation[:, None])
        self._counts.append((centres.shape[1], 1))

    def each(self, rotations: np.ndarray, centres: np.ndarray) -> None:
        """Stations with a rotation each: (N, S, 3, 3), (N, S, 3)."""
        self._centres.append(centres)
        self._rotations.append(rotations)
        self._counts.append((centres.shape[1], centres.shape[1]))

    @property
    def centres(self) -> np.ndarray:
        """(N, S, 3) station centres [m]."""
        return np.concatenate(self._centres, axis=1)

    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        """All rotations (N, R, 3, 3) and the index into them of each station (S,)."""
        which, first = [], 0
        for stations, rotations in self._counts:
            which.append(first + (np.arange(stations) if rotations == stations else np.zeros(stations, dtype=int)))
            first += rotations
        return np.concatenate(self._rotations, axis=1), np.concatenate(which)

    def rotations(self, config: np.ndarray, station: np.ndarray) -> np.ndarray:
        """(K, 3, 3) rotations of stations `station` (K,) of configurations `config` (K,)."""
        table, which = self._table()
        return table[config, which[station]]

    def frames(self) -> np.ndarray:
        """(N, S, 4, 4) every station's frame."""
        table, which = self._table()
        centres = self.centres
        out = np.zeros(centres.shape[:2] + (4, 4))
        out[..., :3, :3] = table[:, which]
        out[..., :3, 3] = centres
        out[..., 3, 3] = 1.0
        return out
