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
