"""Leg kinematics on the project's MJCF: positions, velocities (with the gyro term), headings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from state_estimator.kinematics import LegKinematics, quat_to_matrix, skew

ROBOT = load_robot_config()


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(ROBOT.model_path, ROBOT.joint_names)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_soles_at_q_ref_match_the_data_sheet(kin: LegKinematics) -> None:
    # data sheet: at q_ref the soles are about 0.613 below the base origin
    feet = kin.feet(ROBOT.q_ref, np.zeros(10), np.eye(3), np.zeros(3))
    np.testing.assert_allclose(feet.position[:, 2], -0.613, atol=0.005)
    np.testing.assert_allclose(feet.position[0] * [1, -1, 1], feet.position[1], atol=1e-9)  # mirror
    np.testing.assert_allclose(feet.velocity, 0.0, atol=1e-12)


def test_positions_are_rotated_into_the_world_and_headings_follow_the_base_yaw(kin: LegKinematics) -> None:
    body = kin.feet(ROBOT.q_ref, np.zeros(10), np.eye(3), np.zeros(3))
    rot = _rot_z(0.7)
    world = kin.feet(ROBOT.q_ref, np.zeros(10), rot, np.zeros(3))
    np.testing.assert_allclose(world.position, body.position @ rot.T, atol=1e-12)
    np.testing.assert_allclose(world.heading - body.heading, 0.7, atol=1e-12)
    assert abs(body.heading[0]) < 0.2  # q_ref: soles point forward (small toe-out from abduction only)


def test_velocity_is_the_time_derivative_of_the_world_relative_position(kin: LegKinematics) -> None:
    """Slow obvious reference: finite differences of R(t) p_body(q(t)) with R' = R [w]x."""
    rng = np.random.default_rng(3)
    q, qd, gyro = ROBOT.q_ref + rng.uniform(-0.2, 0.2, 10), rng.uniform(-2, 2, 10), rng.uniform(-1, 1, 3)
    quat = np.array([0.96, 0.1, -0.2, 0.15])
    rot = quat_to_matrix(quat)
    h = 1e-6

    def rel(t: float) -> np.ndarray:
        # R(t) = R exp([w]x t) to first order: R (I + [w]x t)
        rot_t = rot @ (np.eye(3) + skew(gyro) * t)
        return kin.feet(q + qd * t, np.zeros(10), rot_t, np.zeros(3)).position

    numeric = (rel(h) - rel(-h)) / (2 * h)
    np.testing.assert_allclose(kin.feet(q, qd, rot, gyro).velocity, numeric, atol=1e-6)


def test_jacobian_matches_finite_differences(kin: LegKinematics) -> None:
    q = ROBOT.q_ref + 0.1
    _, _, jac = kin.body_frame(q)
    h = 1e-7
    for j in range(10):
        dq = np.zeros(10)
        dq[j] = h
        column = (kin.body_frame(q + dq)[0] - kin.body_frame(q - dq)[0]) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], column, atol=1e-7)
    # each sole depends on its own leg only
    assert np.all(jac[0][:, 5:] == 0) and np.all(jac[1][:, :5] == 0)


def test_quat_to_matrix_matches_mujoco() -> None:
    quat = np.array([0.9, 0.1, 0.3, -0.2])
    expected = np.empty(9)
    mujoco.mju_quat2Mat(expected, quat / np.linalg.norm(quat))
    np.testing.assert_allclose(quat_to_matrix(quat * 3.0), expected.reshape(3, 3))


def test_bad_joint_name_is_named() -> None:
    with pytest.raises(ValueError, match="right_hip_yow"):
        LegKinematics(ROBOT.model_path, ("right_hip_yow", *ROBOT.joint_names[1:]))
