"""The q_ref pose and the harness that holds the robot there before a run (pure MuJoCo).

The harness is a weld equality between the base and the world, switched on and off with
data.eq_active, so while held the legs still feel the joint PD and the ground, and the
IMU reads a supported body (accelerometer about +g), as on a real gantry.
The training environment reuses harness_qpos for its reset pose.
"""

from __future__ import annotations

import mujoco
import numpy as np

from humanoid_common.robot import RobotConfig

HARNESS_NAME = "harness"
KEYFRAME = "q_ref"
BASE_BODY = "base"
# Weld stiffness: time constant 5 ms (>= 2 physics steps keeps it stable), critical damping.
_HARNESS_SOLREF = (0.005, 1.0)


def add_harness(spec: mujoco.MjSpec) -> None:
    """Add the (inactive) base-to-world weld to spec; engage_harness sets its pose."""
    weld = spec.add_equality(
        name=HARNESS_NAME, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=BASE_BODY,
    )
    weld.solref = list(_HARNESS_SOLREF)
    # anchor (3), relative pose of world in base (pos 3, quat 4), torque scale: set at run time
    weld.data = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    weld.active = False


def harness_qpos(model: mujoco.MjModel, robot: RobotConfig, ground_z: float = 0.0) -> np.ndarray:
    """qpos (nq,) of the q_ref stance with the soles on ground at height ground_z (m).

    The base pose comes from the MJCF keyframe "q_ref" (base height chosen there so the
    soles touch z = 0), joints from robot.q_ref.
    """
    qpos = model.key(KEYFRAME).qpos.copy()
    qpos[2] += ground_z
    qpos[7:] = robot.q_ref
    return qpos


def engage_harness(model: mujoco.MjModel, data: mujoco.MjData, pos: np.ndarray, quat: np.ndarray) -> None:
    """Hold the base at world pose (pos (3,) m, quat (4,) w x y z) from now on.

    The weld keeps the pose of body2 (the world) in body1 (the base) constant; that pose
    is the inverse of the base pose: position -R^T p, orientation conj(q).
    """
    eq = model.equality(HARNESS_NAME).id
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(quat, dtype=float))
    conj = np.zeros(4)
    mujoco.mju_negQuat(conj, np.asarray(quat, dtype=float))
    model.eq_data[eq, 0:3] = 0.0
    model.eq_data[eq, 3:6] = -rot.reshape(3, 3).T @ np.asarray(pos, dtype=float)
    model.eq_data[eq, 6:10] = conj
    data.eq_active[eq] = 1


def release_harness(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Let the base go."""
    data.eq_active[model.equality(HARNESS_NAME).id] = 0


def harness_engaged(model: mujoco.MjModel, data: mujoco.MjData) -> bool:
    return bool(data.eq_active[model.equality(HARNESS_NAME).id])
