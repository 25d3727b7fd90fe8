"""Leg kinematics of the MIT Humanoid from the project's one MJCF (no ROS, no physics).

A private MjModel/MjData pair runs only ``mj_kinematics`` + ``mj_comPos`` (what
``mj_jacSite`` needs) with the floating base held at the identity, so every site position
and Jacobian comes out in the BASE frame. The IMU site sits at the base origin with the
base axes (checked at construction), so the IMU orientation is the base orientation.

Conventions: world = odom axes; R = world_from_base rotation (from the IMU quaternion);
feet rows are [right, left] (humanoid_common.contract.FEET); joint vectors are in the
robot configuration's joint order (right leg, then left), shape (10,).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

SOLE_SITES: tuple[str, str] = ("right_sole", "left_sole")
IMU_SITE = "imu"


@dataclass(frozen=True)
class FeetKinematics:
    """Sole kinematics relative to the base, expressed in world axes. Rows [right, left]."""

    position: np.ndarray  # (2, 3) m: p_sole - p_base, world axes
    velocity: np.ndarray  # (2, 3) m/s: d/dt (p_sole - p_base), world axes, base rotation included
    heading: np.ndarray  # (2,) rad: yaw of each sole's x axis in the world, in (-pi, pi]
    position_body: np.ndarray  # (2, 3) m: p_sole - p_base in the base frame


def quat_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z); normalises the input."""
    quat = np.asarray(quat_wxyz, dtype=float)
    quat = quat / np.linalg.norm(quat)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def yaw_of(rotation: np.ndarray) -> float:
    """Heading (rad) of a frame's x axis projected on the ground plane: atan2(R_yx, R_xx)."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


class LegKinematics:
    """Sole positions, velocities and headings from joint angles, on a private model/data."""

    def __init__(self, model_path: Path | str, joint_names: Sequence[str]) -> None:
        """Load the MJCF; joint_names gives the order of q and qd (10 hinge joints)."""
        self._model = mujoco.MjModel.from_xml_path(str(model_path))
        self._data = mujoco.MjData(self._model)
        model = self._model
        if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"{model_path}: the first joint must be the floating base (free joint)")
        try:
            ids = [model.joint(name).id for name in joint_names]
        except KeyError as err:
            raise ValueError(f"joint_names: {err} is not a joint of {model_path}") from err
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self._qpos_adr = np.array([model.jnt_qposadr[i] for i in ids], dtype=int)
        self._dof_adr = np.array([model.jnt_dofadr[i] for i in ids], dtype=int)
        self._sole_ids = [model.site(name).id for name in SOLE_SITES]
        imu = model.site(IMU_SITE)
        if not (np.allclose(imu.pos, 0.0) and np.allclose(imu.quat, [1, 0, 0, 0])):
            raise ValueError(f"{model_path}: site {IMU_SITE!r} must be at the base origin with the base axes")
        self._data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]  # base at the identity: outputs in the base frame
        self._jacp = np.zeros((2, 3, model.nv))  # per sole, reused

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def body_frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sole positions (2, 3) m, orientations (2, 3, 3) and position Jacobians (2, 3, 10)
        w.r.t. q (m/rad), all in the base frame, for joint angles q (10,) rad."""
        model, data = self._model, self._data
        data.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(model, data)  # site_xpos / site_xmat in the base frame
        mujoco.mj_comPos(model, data)  # cdof, needed by mj_jacSite
        for k, site in enumerate(self._sole_ids):
            mujoco.mj_jacSite(model, data, self._jacp[k], None, site)  # (3, nv) world = base frame
        positions = data.site_xpos[self._sole_ids]  # fancy indexing copies: (2, 3)
        rotations = data.site_xmat[self._sole_ids].reshape(2, 3, 3)
        jacobians = self._jacp[:, :, self._dof_adr]  # columns of the leg joints only: (2, 3, 10)
        return positions, rotations, jacobians

    def feet(
        self, q: np.ndarray, qd: np.ndarray, rotation: np.ndarray, gyro: np.ndarray
    ) -> FeetKinematics:
        """Sole kinematics in world axes.

        q, qd: (10,) rad, rad/s; rotation: (3, 3) world_from_base (IMU orientation);
        gyro: (3,) rad/s, base angular velocity in the base frame (IMU gyro).
        """
        p_body, r_body, jac = self.body_frame(q)
        # p_rel = R p_b (leg kinematics rotated into the world by the IMU orientation)
        position = p_body @ rotation.T
        # v_rel = R (w_b x p_b + J qd): rigid rotation of the base plus the leg's own motion
        # (Cheetah-Software: dp_f = R (omega x p_rel + dp_rel))
        v_body = p_body @ skew(gyro).T + jac @ qd  # rows: w x p_k = [w]x p_k
        velocity = v_body @ rotation.T
        # heading: yaw of each sole's x axis R r_sole e_x in the world
        x_axes = r_body[:, :, 0] @ rotation.T
        heading = np.arctan2(x_axes[:, 1], x_axes[:, 0])
        return FeetKinematics(position=position, velocity=velocity, heading=heading, position_body=p_body)


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix [w]x (3, 3) with [w]x p = w x p (np.cross is slow on tiny arrays)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
