"""Leg kinematics of the MIT Humanoid from the project's one MJCF (no ROS, no physics).

A private MjModel/MjData pair runs only ``mj_kinematics`` + ``mj_comPos`` (what
``mj_jacSite`` needs) with the floating base held at the identity, so every site position
and Jacobian comes out in the BASE frame. The IMU site sits at the base origin with the
base axes (checked at construction), so the IMU orientation is the base orientation.

Contact point of a foot (the point the filter assumes still in stance):
- "sole": the mid-foot sole site (``*_sole``);
- "rolling" (default): the line foot rocks about its toe or heel, so the contact point is a
  blend of the toe and heel sites weighted towards the lower one (in the world):
  w_toe = 1 / (1 + exp((z_toe - z_heel) / blend_width)); a flat foot gives the mid-foot
  point, a foot on its toe the toe. Its velocity is the velocity of that material point
  (the weights are not differentiated): w v_toe + (1 - w) v_heel. As the weight moves,
  the point migrates along the sole by dw (p_toe - p_heel); FeetKinematics carries both so
  the filter can move its foot state with it (estimator.py).

Conventions: world = odom axes; R = world_from_base rotation (from the IMU quaternion);
feet rows are [right, left] (humanoid_common.contract.FEET); joint vectors are in the
robot configuration's joint order (right leg, then left), shape (10,).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

SOLE_SITES: tuple[str, str] = ("right_sole", "left_sole")
TOE_HEEL_SITES: tuple[str, str, str, str] = ("right_toe", "right_heel", "left_toe", "left_heel")
IMU_SITE = "imu"
CONTACT_POINTS = ("sole", "rolling")


@dataclass(frozen=True)
class FeetKinematics:
    """Contact-point kinematics relative to the base, in world axes. Rows [right, left]."""

    position: np.ndarray  # (2, 3) m: p_contact - p_base, world axes
    velocity: np.ndarray  # (2, 3) m/s: velocity of that material point relative to the base, world axes
    heading: np.ndarray  # (2,) rad: yaw of each foot's x axis in the world, in (-pi, pi]
    position_body: np.ndarray  # (2, 3) m: p_contact - p_base in the base frame
    # rolling contact point only (None for "sole"): toe weight (2,) and p_toe - p_heel (2, 3), world axes
    toe_weight: np.ndarray | None = None
    toe_minus_heel: np.ndarray | None = None

    @property
    def sole_minus_contact(self) -> np.ndarray:
        """(2, 3) m, world axes: the mid-sole site minus the contact point. The sole site is
        the toe-heel midpoint (checked at construction), so (1/2 - w_toe) (p_toe - p_heel);
        zero for the "sole" contact point."""
        if self.toe_weight is None or self.toe_minus_heel is None:
            return np.zeros((2, 3))
        return (0.5 - self.toe_weight)[:, None] * self.toe_minus_heel


def yaw_of(rotation: np.ndarray) -> float:
    """Heading (rad) of a frame's x axis projected on the ground plane: atan2(R_yx, R_xx)."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix [w]x (3, 3) with [w]x p = w x p (np.cross is slow on tiny arrays)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def toe_weight(z_toe: float, z_heel: float, blend_width: float) -> float:
    """Weight (0..1) of the toe in the rolling contact point: 1 / (1 + exp((z_toe - z_heel) / width));
    0.5 for a level foot, -> 1 when the toe is lower by several widths."""
    return 1.0 / (1.0 + math.exp(max(-50.0, min(50.0, (z_toe - z_heel) / blend_width))))


class LegKinematics:
    """Foot contact points, velocities and headings from joint angles, on a private model/data."""

    def __init__(self, model_path: Path | str, joint_names: Sequence[str], contact_point: str = "rolling",
                 blend_width: float = 0.003) -> None:
        """Load the MJCF; joint_names gives the order of q and qd (10 hinge joints);
        contact_point in CONTACT_POINTS; blend_width (m) of the rolling toe/heel blend."""
        if contact_point not in CONTACT_POINTS:
            raise ValueError(f"contact_point must be one of {CONTACT_POINTS}, got {contact_point!r}")
        if not blend_width > 0.0:
            raise ValueError(f"blend_width must be > 0, got {blend_width!r}")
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
        self.contact_point = contact_point
        self.blend_width = float(blend_width)
        self._qpos_adr = np.array([model.jnt_qposadr[i] for i in ids], dtype=int)
        self._dof_adr = np.array([model.jnt_dofadr[i] for i in ids], dtype=int)
        self._sole_ids = [model.site(name).id for name in SOLE_SITES]
        self._toe_heel_ids = [model.site(name).id for name in TOE_HEEL_SITES]
        for k, sole in enumerate(self._sole_ids):  # FeetKinematics.sole_minus_contact relies on it
            toe, heel = self._toe_heel_ids[2 * k : 2 * k + 2]
            same_body = model.site_bodyid[toe] == model.site_bodyid[heel] == model.site_bodyid[sole]
            midpoint = 0.5 * (model.site_pos[toe] + model.site_pos[heel])
            if not (same_body and np.allclose(model.site_pos[sole], midpoint)):
                raise ValueError(f"{model_path}: site {SOLE_SITES[k]!r} must be the midpoint of its toe and heel sites")
        imu = model.site(IMU_SITE)
        if not (np.allclose(imu.pos, 0.0) and np.allclose(imu.quat, [1, 0, 0, 0])):
            raise ValueError(f"{model_path}: site {IMU_SITE!r} must be at the base origin with the base axes")
        self._data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]  # base at the identity: outputs in the base frame
        self._jacp = np.zeros((4, 3, model.nv))  # per site, reused

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def foot_half_length(self) -> float:
        """Distance (m) from the mid-sole site to the toe (and to the heel) site."""
        model = self._model
        return float(np.linalg.norm(model.site("right_toe").pos - model.site("right_sole").pos))

    def site_frames(self, q: np.ndarray, site_ids: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (k, 3) m, orientations (k, 3, 3) and position Jacobians (k, 3, 10) w.r.t.
        q (m/rad) of up to 4 sites, all in the base frame, for joint angles q (10,) rad."""
        model, data = self._model, self._data
        data.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(model, data)  # site_xpos / site_xmat in the base frame
        mujoco.mj_comPos(model, data)  # cdof, needed by mj_jacSite
        for k, site in enumerate(site_ids):
            mujoco.mj_jacSite(model, data, self._jacp[k], None, site)  # (3, nv)
        positions = data.site_xpos[site_ids]  # fancy indexing copies
        rotations = data.site_xmat[site_ids].reshape(len(site_ids), 3, 3)
        jacobians = self._jacp[: len(site_ids)][:, :, self._dof_adr]  # leg joint columns only
        return positions, rotations, jacobians

    def body_frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """site_frames of the two sole sites: (2, 3), (2, 3, 3), (2, 3, 10)."""
        return self.site_frames(q, self._sole_ids)

    def toe_heel_frame(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """site_frames of [right toe, right heel, left toe, left heel]: (4, 3), (4, 3, 3), (4, 3, 10)."""
        return self.site_frames(q, self._toe_heel_ids)

    def feet(
        self, q: np.ndarray, qd: np.ndarray, rotation: np.ndarray, gyro: np.ndarray
    ) -> FeetKinematics:
        """Contact-point kinematics in world axes.

        q, qd: (10,) rad, rad/s; rotation: (3, 3) world_from_base (IMU orientation);
        gyro: (3,) rad/s, base angular velocity in the base frame (IMU gyro).
        """
        rolling = self.contact_point == "rolling"
        p_body, r_body, jac = self.toe_heel_frame(q) if rolling else self.body_frame(q)
        # p_rel = R p_b (leg kinematics rotated into the world by the IMU orientation)
        position = p_body @ rotation.T
        # v_rel = R (w_b x p_b + J qd): rigid rotation of the base plus the leg's own motion
        # (Cheetah-Software: dp_f = R (omega x p_rel + dp_rel))
        velocity = (p_body @ skew(gyro).T + jac @ qd) @ rotation.T  # rows: w x p_k = [w]x p_k
        # heading: yaw of each foot's x axis R r_foot e_x in the world (one site per foot)
        x_axes = r_body[::2, :, 0] @ rotation.T if rolling else r_body[:, :, 0] @ rotation.T
        heading = np.arctan2(x_axes[:, 1], x_axes[:, 0])
        if not rolling:
            return FeetKinematics(position=position, velocity=velocity, heading=heading, position_body=p_body)
        # blend toe (even rows) and heel (odd rows) towards the lower one, all three at once
        w_toe = [toe_weight(position[2 * f, 2], position[2 * f + 1, 2], self.blend_width) for f in range(2)]
        weights = np.array([[[w_toe[0]], [1.0 - w_toe[0]]], [[w_toe[1]], [1.0 - w_toe[1]]]])  # (2 feet, 2 points, 1)
        blended = (np.stack([p_body, position, velocity]).reshape(3, 2, 2, 3) * weights).sum(axis=2)  # (3, 2, 3)
        toe_minus_heel = position[0::2] - position[1::2]  # rows [toe, heel, toe, heel] before the blend
        position_body, position, velocity = blended
        return FeetKinematics(position=position, velocity=velocity, heading=heading, position_body=position_body,
                              toe_weight=np.array(w_toe), toe_minus_heel=toe_minus_heel)
