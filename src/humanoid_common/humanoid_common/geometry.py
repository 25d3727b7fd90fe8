"""Quaternion helpers and the fall check, shared by every package (pure numpy).

Quaternions are (w, x, y, z), rotating the body frame into the world (odom) frame, in
arrays of shape (..., 4); ROS messages carry (x, y, z, w) and are converted at the edge.
"""

from __future__ import annotations

import numpy as np

# The paper's terminations (Table III), used as the fall check by the training
# environment, the simulator, the policy node and the demo.
FALL_MAX_TILT = 0.7  # |projected gravity x| or |y| at or above this is a fall
FALL_MIN_BASE_HEIGHT = 0.3  # m, base height above the ground below this is a fall


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (broadcasting), written out: np.cross costs ~60 us a call on
    small arrays (axis bookkeeping in Python), several times the control loop's arithmetic."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def rotate_inverse(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """R(q)^T v: a world vector in the body frame. quat (B, 4), vec (B, 3) or (B, K, 3)."""
    w, xyz = quat[..., :1], quat[..., 1:]
    if vec.ndim == quat.ndim + 1:
        w, xyz = w[..., None, :], xyz[..., None, :]
    # v' = v - 2w (u x v) + 2 u x (u x v) with u = xyz (the conjugate rotation)
    t = 2.0 * cross(xyz, vec)
    return vec - w * t + cross(xyz, t)


def rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """R(q) v: a body vector in the world frame. quat (..., 4), vec (..., 3)."""
    w, xyz = quat[..., :1], quat[..., 1:]
    t = 2.0 * cross(xyz, vec)
    return vec + w * t + cross(xyz, t)


def rigid_offset_com(
    base_pos: np.ndarray, base_quat: np.ndarray, base_lin_vel: np.ndarray, base_ang_vel_world: np.ndarray,
    com_offset: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The CoM as a point fixed in the base: r = p + R c, r_dot = v + omega x (R c).

    What the deployed planner can compute from odometry alone (world-frame velocities,
    c the CoM at q_ref in the base frame); training uses the same so that the planner's
    targets (eq. 2 and 7) do not change between training and the graph. Shapes (..., 3),
    quat (..., 4).
    """
    lever = rotate(base_quat, np.broadcast_to(com_offset, np.shape(base_pos)))
    return base_pos + lever, base_lin_vel + cross(base_ang_vel_world, lever)


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading (rotation about world z of the body x axis) of quaternions (..., 4), rad."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi)."""
    return np.mod(angle + np.pi, 2.0 * np.pi) - np.pi


def projected_gravity(quat: np.ndarray) -> np.ndarray:
    """The unit gravity direction in the body frame, (..., 3); (0, 0, -1) when upright.

    R^T (0, 0, -1) is minus the third row of R.
    """
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return -np.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], -1)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (4,), normalised first."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def fall_reason(
    quat: np.ndarray, base_height: float, max_tilt: float = FALL_MAX_TILT,
    min_base_height: float = FALL_MIN_BASE_HEIGHT,
) -> str:
    """'' when upright, else why the robot counts as fallen. quat (4,), base_height m."""
    g = projected_gravity(np.asarray(quat, dtype=float))
    return gravity_fall_reason(float(g[0]), float(g[1]), base_height, max_tilt, min_base_height)


def gravity_fall_reason(
    gx: float, gy: float, base_height: float, max_tilt: float = FALL_MAX_TILT,
    min_base_height: float = FALL_MIN_BASE_HEIGHT,
) -> str:
    """fall_reason from the projected gravity's x, y (what a recorded ground-truth row keeps)."""
    if abs(gx) >= max_tilt or abs(gy) >= max_tilt:
        return f"tilt (projected gravity x {gx:.2f}, y {gy:.2f})"
    if base_height < min_base_height:
        return f"base height {base_height:.3f} m < {min_base_height} m"
    return ""
