"""The estimator on MuJoCo PHYSICS with MuJoCo's own sensors: the robot standing in a
harness (a spring-damper on the base towards a swaying anchor), PD at q_ref.

This checks the conventions against the simulator's sensors (framequat w-x-y-z,
gyro in the IMU site frame, accelerometer = specific force) rather than against the
generator in synthetic.py. It is not the closed-loop validation against the simulator's
ground truth while walking (that needs the walking policy and the simulator node:
docs/estimator_closed_loop/).

With Kp = 30 the line-contact feet rock heel-to-toe by up to ~2 cm while swayed, so the
mid-foot sole point is not still in "stance": with contact_point="sole" the vertical
velocity RMSE is ~0.02 m/s and the height error ~1 cm; the default "rolling" contact point
(toe/heel blend towards the lower) brings them to ~0.003 m/s and ~3 mm.
"""

from __future__ import annotations

import mujoco
import numpy as np

from humanoid_common.robot import load_robot_config
from state_estimator.estimator import BaseStateEstimator
from state_estimator.kinematics import LegKinematics

ROBOT = load_robot_config()
DURATION = 1.5  # s
SETTLE = 0.3  # s


def _sensor(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    sensor = model.sensor(name)
    return data.sensordata[sensor.adr[0] : sensor.adr[0] + sensor.dim[0]].copy()


def _harness(model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
    """Spring-damper force and torque on the base towards a swaying upright anchor."""
    base = model.body("base").id
    anchor = np.array([0.05 * np.sin(2 * np.pi * 0.8 * t), 0.04 * np.sin(2 * np.pi * 1.1 * t + 1.0),
                       0.61 + 0.01 * np.sin(2 * np.pi * 1.5 * t)])
    data.xfrc_applied[base, :3] = 3000.0 * (anchor - data.qpos[0:3]) - 300.0 * data.qvel[0:3]
    tilt = np.zeros(3)
    mujoco.mju_quat2Vel(tilt, data.qpos[3:7], 1.0)  # rotation vector of the base
    data.xfrc_applied[base, 3:] = -300.0 * tilt - 30.0 * data.qvel[3:6]


def run_held(contact_point: str) -> tuple[np.ndarray, float, float]:
    """Velocity RMSE (3,) m/s, max height error (m) and max horizontal speed (m/s) after SETTLE."""
    model = mujoco.MjModel.from_xml_path(str(ROBOT.model_path))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("q_ref").id)
    data.ctrl[:] = ROBOT.motor_from_joint @ ROBOT.q_ref  # motor-space targets
    qpos = [model.jnt_qposadr[model.joint(n).id] for n in ROBOT.joint_names]
    qvel = [model.jnt_dofadr[model.joint(n).id] for n in ROBOT.joint_names]
    est = BaseStateEstimator(LegKinematics(ROBOT.model_path, ROBOT.joint_names, contact_point=contact_point))
    dt = model.opt.timestep
    v_err, h_err, speeds = [], [], []
    for i in range(round(DURATION / dt)):
        _harness(model, data, i * dt)
        # truth and joints at t; mj_step computes the sensors at t, then integrates to t + dt
        q, qd, v_true, z_true = data.qpos[qpos].copy(), data.qvel[qvel].copy(), data.qvel[0:3].copy(), data.qpos[2]
        mujoco.mj_step(model, data)
        out = est.update(dt, _sensor(model, data, "imu_quat"), _sensor(model, data, "imu_gyro"),
                         _sensor(model, data, "imu_acc"), q, qd, np.ones(2))  # standing: both feet trusted
        v_err.append(out.velocity - v_true)
        h_err.append(out.position[2] - z_true)
        speeds.append(np.linalg.norm(v_true[:2]))
    after = np.arange(len(v_err)) * dt > SETTLE
    v_err, h_err = np.array(v_err)[after], np.array(h_err)[after]
    return np.sqrt(np.mean(v_err**2, axis=0)), float(np.abs(h_err).max()), max(speeds)


def test_held_and_swayed_robot_in_physics() -> None:
    rmse, height, speed = run_held("rolling")
    assert speed > 0.2  # it really is swayed
    assert rmse[0] < 0.02 and rmse[1] < 0.02, f"horizontal velocity RMSE {rmse[:2]} m/s"
    assert rmse[2] < 0.01, f"vertical velocity RMSE {rmse[2]} m/s"
    assert height < 0.005, f"height error {height} m"
    rmse_sole, height_sole, _ = run_held("sole")  # the rocking foot, seen by the mid-sole point
    assert rmse_sole[2] > 2 * rmse[2] and height_sole > height
