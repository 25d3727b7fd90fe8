"""Leg kinematics on the project's MJCF: positions, velocities (with the gyro term), headings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from humanoid_common.geometry import quat_to_matrix
from humanoid_common.robot import load_robot_config
from state_estimator.kinematics import LegKinematics, skew, toe_weight

ROBOT = load_robot_config()


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    """The mid-foot sole point (contact_point='sole'), whose velocity is its derivative."""
    return LegKinematics(ROBOT.model_path, ROBOT.joint_names, contact_point="sole")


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


def test_bad_joint_name_is_named() -> None:
    with pytest.raises(ValueError, match="right_hip_yow"):
        LegKinematics(ROBOT.model_path, ("right_hip_yow", *ROBOT.joint_names[1:]))


def test_toe_weight_hand_computed() -> None:
    assert toe_weight(0.0, 0.0, 0.003) == pytest.approx(0.5)  # level foot: mid-sole
    assert toe_weight(-0.003, 0.0, 0.003) == pytest.approx(1 / (1 + np.exp(-1)))  # toe 1 width lower: 0.731
    assert toe_weight(0.02, 0.0, 0.003) == pytest.approx(0.0, abs=2e-3)  # on the heel
    assert toe_weight(-1.0, 0.0, 0.003) == pytest.approx(1.0)  # no overflow


def test_rolling_contact_point_blends_toe_and_heel_towards_the_lower(kin: LegKinematics) -> None:
    rolling = LegKinematics(ROBOT.model_path, ROBOT.joint_names, contact_point="rolling", blend_width=0.003)
    rng = np.random.default_rng(5)
    q, qd, gyro = ROBOT.q_ref + rng.uniform(-0.1, 0.1, 10), rng.uniform(-1, 1, 10), rng.uniform(-1, 1, 3)
    rot = quat_to_matrix(np.array([0.98, 0.05, 0.1, 0.1]))
    out = rolling.feet(q, qd, rot, gyro)
    p_body, _, jac = rolling.toe_heel_frame(q)
    p_world = p_body @ rot.T
    v_world = (np.cross(gyro, p_body) + jac @ qd) @ rot.T  # slow obvious reference
    for f in range(2):
        toe, heel = 2 * f, 2 * f + 1
        w = 1 / (1 + np.exp((p_world[toe, 2] - p_world[heel, 2]) / 0.003))
        np.testing.assert_allclose(out.position[f], w * p_world[toe] + (1 - w) * p_world[heel], atol=1e-12)
        np.testing.assert_allclose(out.velocity[f], w * v_world[toe] + (1 - w) * v_world[heel], atol=1e-12)
    np.testing.assert_allclose(out.heading, kin.feet(q, qd, rot, gyro).heading, atol=1e-12)  # same foot axes
    with pytest.raises(ValueError, match="contact_point"):
        LegKinematics(ROBOT.model_path, ROBOT.joint_names, contact_point="heel")


def test_contact_point_plus_its_sole_offset_is_the_sole_site(kin: LegKinematics) -> None:
    """/feet carries the mid-sole site (as ground_truth/feet and training): the rolling
    contact point (toe, heel or between) moved by sole_minus_contact must land on it."""
    rolling = LegKinematics(ROBOT.model_path, ROBOT.joint_names, contact_point="rolling", blend_width=0.003)
    rng = np.random.default_rng(8)
    rot = quat_to_matrix(np.array([0.95, 0.02, 0.2, 0.1]))  # pitched: one foot on its toe or heel
    for _ in range(5):
        q, qd = ROBOT.q_ref + rng.uniform(-0.3, 0.3, 10), rng.uniform(-1, 1, 10)
        out = rolling.feet(q, qd, rot, np.zeros(3))
        sole = kin.feet(q, qd, rot, np.zeros(3)).position  # the sole site itself
        assert np.abs(out.position - sole).max() > 0.01  # the contact point is elsewhere
        np.testing.assert_allclose(out.position + out.sole_minus_contact, sole, atol=1e-12)
    np.testing.assert_array_equal(kin.feet(q, qd, rot, np.zeros(3)).sole_minus_contact, np.zeros((2, 3)))


def test_a_model_whose_sole_is_not_mid_foot_is_refused(tmp_path: Path) -> None:
    original = ROBOT.model_path.read_text()
    xml = original.replace('name="left_sole" pos="0.03 0 -0.04"', 'name="left_sole" pos="0.05 0 -0.04"')
    assert xml != original
    (tmp_path / "robot.xml").write_text(xml)  # self-contained: no mesh or include files
    with pytest.raises(ValueError, match="'left_sole' must be the midpoint"):
        LegKinematics(tmp_path / "robot.xml", ROBOT.joint_names)
