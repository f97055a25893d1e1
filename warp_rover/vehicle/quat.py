"""Unit quaternions in numpy, in Warp's (x, y, z, w) order: the one host-side set.

Every function broadcasts over leading axes: quaternions (..., 4), vectors (..., 3).
"""

from __future__ import annotations

import numpy as np

__all__ = ["quat_heading", "quat_mul", "quat_rotate", "quat_x_axis", "roll_pitch"]


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a·b (apply b first, then a), (..., 4)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_x_axis(q: np.ndarray) -> np.ndarray:
    """The body x axis (forward) in world frame, (..., 3)."""
    return quat_rotate(q, np.array([1.0, 0.0, 0.0]))


def quat_heading(q: np.ndarray) -> np.ndarray:
    """Heading [rad] about +Z of the body x axis, (...)."""
    x_axis = quat_x_axis(q)
    return np.arctan2(x_axis[..., 1], x_axis[..., 0])


def roll_pitch(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll [rad] about the body x axis and nose-up pitch [rad] of orientations (..., 4)."""
    x_axis = quat_x_axis(q)
    y_axis = quat_rotate(q, np.array([0.0, 1.0, 0.0]))
    pitch = np.arcsin(np.clip(x_axis[..., 2], -1.0, 1.0))
    roll = np.arcsin(np.clip(y_axis[..., 2], -1.0, 1.0))
    return roll, pitch
