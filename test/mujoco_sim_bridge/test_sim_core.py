"""The pure simulator: PD law, harness, damping, sensors, determinism, reset, bad input."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from humanoid_common.geometry import fall_reason
from humanoid_common.robot import load_robot_config
from mujoco_sim_bridge.config import ImuNoise, SimConfig
from mujoco_sim_bridge.harness import harness_engaged, harness_qpos
from mujoco_sim_bridge.simulator import ModelLoadError, SimState, Simulator, TargetError

ROBOT = load_robot_config()
Q_REF = ROBOT.q_ref


@pytest.fixture
def sim() -> Simulator:
    return Simulator(ROBOT)


def _set_state(sim: Simulator, q: np.ndarray, qd: np.ndarray) -> None:
    sim.data.qpos[7:] = q
    sim.data.qvel[6:] = qd
    sim.forward()


def test_pd_law_in_motor_space_matches_hand_computed_torques(sim: Simulator) -> None:
    # right leg: hip_pitch +0.2 rad error, knee +0.1, ankle -0.05; velocities below
    q_des = Q_REF.copy()
    q_des[2] += 0.2
    q_des[3] += 0.1
    q_des[4] -= 0.05
    qd = np.zeros(10)
    qd[2], qd[3], qd[4] = 1.0, 0.5, -0.2
    sim.set_targets(q_des)
    _set_state(sim, Q_REF, qd)
    effort = sim.joint_state().effort
    # hip pitch: 30 * 0.2 - 1 * 1.0 = 5.0
    # knee motor: 30 * 0.1 - 1 * 0.5 = 2.5; ankle motor (knee + ankle): 30 * 0.05 - 1 * 0.3 = 1.2
    # joint torques J^T tau_m: knee = 2.5 + 1.2 = 3.7, ankle = 1.2
    np.testing.assert_allclose(effort[[0, 1, 2, 3, 4]], [0.0, 0.0, 5.0, 3.7, 1.2], atol=1e-9)


def test_torques_are_clipped_per_motor_at_the_effort_limit(sim: Simulator) -> None:
    q_des = Q_REF.copy()
    q_des[1] = -1.2  # right hip_abad: 30 * (-1.3) = -39 -> clipped to -34
    q_des[0] = 0.9  # right hip_yaw: 30 * 0.9 = 27, under the 34 limit
    q_des[8], q_des[9] = 2.2, 0.8  # left knee motor 30 * 0.7913 = 23.739; ankle motor 30 * 2.300124 = 69.0 -> 68
    sim.set_targets(q_des)
    _set_state(sim, Q_REF, np.zeros(10))
    effort = sim.joint_state().effort
    knee_motor = 30.0 * (2.2 - 1.4087)
    np.testing.assert_allclose(effort[[0, 1]], [27.0, -34.0], atol=1e-9)
    np.testing.assert_allclose(effort[[8, 9]], [knee_motor + 68.0, 68.0], atol=1e-9)


def test_harness_holds_the_base_at_q_ref_and_the_imu_reads_gravity(sim: Simulator) -> None:
    start = harness_qpos(sim.model, ROBOT)
    sim.step(300)
    assert sim.state is SimState.HELD and harness_engaged(sim.model, sim.data)
    gt = sim.ground_truth()
    np.testing.assert_allclose(gt.base_pos, start[:3], atol=1e-3)
    np.testing.assert_allclose(sim.joint_state().position, Q_REF, atol=0.02)
    np.testing.assert_allclose(sim.imu().linear_acceleration, [0, 0, 9.81], atol=0.05)
    assert np.all(gt.contact_force > 0.0)  # feet rest on the ground


def test_drop_released_with_pd_holding_q_ref_settles_without_penetration_or_explosion(sim: Simulator) -> None:
    """PD alone folds the crouch within about a second; assert only the first 0.3 s."""
    sim.release()
    for _ in range(30):
        sim.set_targets(Q_REF)
        sim.step(sim.steps_per_policy)
        penetration = -min((c.dist for c in sim.data.contact[: sim.data.ncon]), default=0.0)
        assert penetration < 0.005
        assert np.abs(sim.data.qvel).max() < 10.0
        assert sim.ground_truth().base_pos[2] > 0.45
    assert sim.state is SimState.RUNNING
    assert sim.ground_truth().contact_force.sum() > 0.5 * 24.9 * 9.81


def test_damping_after_100_ms_without_targets_keeps_kd_and_recovers_on_targets(sim: Simulator) -> None:
    sim.set_targets(Q_REF)  # releases the harness
    assert sim.state is SimState.RUNNING
    sim.step(99)
    assert sim.state is SimState.RUNNING
    sim.step(2)
    assert sim.state is SimState.DAMPING and "no joint_targets" in sim.reason
    np.testing.assert_array_equal(sim.model.actuator_gainprm[:, 0], 0.0)
    np.testing.assert_array_equal(sim.model.actuator_biasprm[:, 1], 0.0)
    np.testing.assert_array_equal(sim.model.actuator_biasprm[:, 2], -ROBOT.kd)
    qd = np.linspace(-0.5, 0.5, 10)
    _set_state(sim, Q_REF + 0.1, qd)
    jac = ROBOT.motor_from_joint
    np.testing.assert_allclose(sim.joint_state().effort, -ROBOT.kd * jac.T @ jac @ qd, atol=1e-9)
    sim.set_targets(Q_REF)
    assert sim.state is SimState.RUNNING
    np.testing.assert_array_equal(sim.model.actuator_gainprm[:, 0], ROBOT.kp)


def test_commanded_damping_is_latched_until_reset(sim: Simulator) -> None:
    sim.release()
    sim.damp()
    sim.set_targets(Q_REF)
    assert sim.state is SimState.DAMPING
    sim.reset()
    assert sim.state is SimState.HELD
    np.testing.assert_array_equal(sim.model.actuator_gainprm[:, 0], ROBOT.kp)


@pytest.mark.parametrize(
    ("q", "names", "match"),
    [
        (np.full(9, 0.0), None, "expected 10"),
        (np.where(np.arange(10) == 3, np.nan, Q_REF), None, "non-finite"),
        (np.where(np.arange(10) == 3, 2.5, Q_REF), None, "outside the limits"),
        (Q_REF, [*ROBOT.joint_names[:9], "tail"], "every joint"),
    ],
)
def test_bad_targets_are_rejected_and_the_last_valid_kept(
    sim: Simulator, q: np.ndarray, names: list[str] | None, match: str
) -> None:
    good = Q_REF + 0.05
    sim.set_targets(good)
    ctrl = sim.data.ctrl.copy()
    with pytest.raises(TargetError, match=match):
        sim.set_targets(q, names)
    np.testing.assert_array_equal(sim.targets, good)
    np.testing.assert_array_equal(sim.data.ctrl, ctrl)


def test_targets_by_name_map_onto_the_joint_order(sim: Simulator) -> None:
    names = list(reversed(ROBOT.joint_names))
    sim.set_targets(np.array(list(reversed(Q_REF + 0.01))), names)
    np.testing.assert_allclose(sim.targets, Q_REF + 0.01)


def test_lockstep_runs_with_the_same_inputs_are_identical() -> None:
    def run() -> np.ndarray:
        s = Simulator(ROBOT, SimConfig(imu=ImuNoise(seed=3, gyro_noise_std=0.01)))
        for k in range(40):
            s.set_targets(Q_REF + 0.1 * np.sin(0.3 * k + np.arange(10)) * 0.5)
            s.step(s.steps_per_policy)
        return np.concatenate([s.data.qpos, s.data.qvel, s.imu().angular_velocity])

    np.testing.assert_array_equal(run(), run())


def test_reset_returns_to_the_harness_pose_and_keeps_the_clock(sim: Simulator) -> None:
    sim.release()
    sim.push([0.5, 0.0, 0.0])
    sim.step(200)
    t = sim.time
    sim.reset()
    assert sim.state is SimState.HELD and harness_engaged(sim.model, sim.data)
    np.testing.assert_allclose(sim.data.qpos, harness_qpos(sim.model, ROBOT))
    np.testing.assert_array_equal(sim.data.qvel, 0.0)
    assert sim.time == pytest.approx(t)


def test_after_a_reset_only_release_lets_go(sim: Simulator) -> None:
    sim.set_targets(Q_REF)  # at start the first target releases
    assert sim.state is SimState.RUNNING
    sim.reset()
    sim.set_targets(Q_REF + 0.01)  # a policy still publishing: the targets apply, the harness holds
    sim.step(sim.steps_per_policy)
    assert sim.state is SimState.HELD and harness_engaged(sim.model, sim.data)
    np.testing.assert_allclose(sim.targets, Q_REF + 0.01)
    sim.release()
    assert sim.state is SimState.RUNNING and not harness_engaged(sim.model, sim.data)


def test_push_changes_base_velocity(sim: Simulator) -> None:
    sim.release()
    before = sim.ground_truth().base_lin_vel
    sim.push([0.3, -0.2, 0.0])
    np.testing.assert_allclose(sim.data.qvel[:3] - before, [0.3, -0.2, 0.0])
    with pytest.raises(ValueError, match="push"):
        sim.push([np.nan, 0, 0])


def test_sensors_match_mujoco_ground_truth(sim: Simulator) -> None:
    sim.release()
    sim.push([0.2, 0.1, 0.0])
    sim.data.qvel[3:6] = [0.3, -0.2, 0.1]
    for _ in range(5):
        sim.set_targets(Q_REF)
        sim.step(10)
    imu, gt, joints = sim.imu(), sim.ground_truth(), sim.joint_state()
    m, d = sim.model, sim.data
    base = m.body("base").id
    np.testing.assert_allclose(imu.orientation, d.xquat[base], atol=1e-12)
    np.testing.assert_allclose(imu.angular_velocity, d.qvel[3:6], atol=1e-12)  # body-frame rates
    acc = np.zeros(6)
    mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, m.site("imu").id, acc, 1)
    np.testing.assert_allclose(imu.linear_acceleration, acc[3:], atol=1e-9)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, base, vel, 0)
    np.testing.assert_allclose(gt.base_ang_vel, vel[:3], atol=1e-12)
    np.testing.assert_allclose(gt.base_lin_vel, d.qvel[:3])
    np.testing.assert_allclose(gt.sole_pos[0], d.site_xpos[m.site("right_sole").id])
    np.testing.assert_allclose(joints.position, d.qpos[7:])
    np.testing.assert_allclose(joints.effort, d.qfrc_actuator[6:])
    # touch sensor = sum of normal forces of the foot's contacts
    for k, geom in enumerate(("right_sole", "left_sole")):
        gid, total, force = m.geom(geom).id, 0.0, np.zeros(6)
        for i in range(d.ncon):
            if gid in (d.contact[i].geom1, d.contact[i].geom2):
                mujoco.mj_contactForce(m, d, i, force)
                total += force[0]
        assert gt.contact_force[k] == pytest.approx(total, rel=1e-6, abs=1e-9)


def test_imu_noise_and_bias_from_config() -> None:
    noise = ImuNoise(seed=1, gyro_noise_std=0.02, gyro_bias=(0.1, 0.0, -0.1), accel_bias=(0.0, 0.5, 0.0))
    s = Simulator(ROBOT, SimConfig(imu=noise))
    truth_acc = s.data.sensordata[s.model.sensor("imu_acc").adr[0]:][:3].copy()
    np.testing.assert_allclose(s.imu().linear_acceleration, truth_acc + [0.0, 0.5, 0.0])
    gyro = np.array([s.imu().angular_velocity for _ in range(2000)])
    np.testing.assert_allclose(gyro.mean(axis=0), [0.1, 0.0, -0.1], atol=0.003)
    np.testing.assert_allclose(gyro.std(axis=0), 0.02, rtol=0.1)


def test_fall_detection_uses_the_paper_limits(sim: Simulator) -> None:
    tilt = np.deg2rad(44.5)  # |g_y| = sin(44.5 deg) = 0.7009
    assert "tilt" in fall_reason(np.array([np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0]), 0.6)
    tilt = np.deg2rad(43.0)
    assert fall_reason(np.array([np.cos(tilt / 2), 0.0, np.sin(tilt / 2), 0.0]), 0.6) == ""
    assert "height" in fall_reason(np.array([1.0, 0.0, 0.0, 0.0]), 0.29)
    sim.release()
    sim.data.qpos[2] = 0.25
    sim.step(1)
    assert sim.state is SimState.FALLEN
    sim.set_targets(Q_REF)
    assert sim.state is SimState.FALLEN  # only a reset ends it


def test_missing_or_broken_model_names_the_path_and_mujocos_message(tmp_path: Path) -> None:
    missing = tmp_path / "nope.xml"
    with pytest.raises(ModelLoadError, match=r"nope\.xml.*Error opening file"):
        Simulator(ROBOT, SimConfig(model_path=missing))
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><geom type='sphere'/></worldbody></mujoco>")
    with pytest.raises(ModelLoadError, match=r"broken\.xml.*size 0 must be positive"):
        Simulator(ROBOT, SimConfig(model_path=broken))
