"""Observation terms against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from rl_locomotion_policy.observation import (
    OBSERVATION_SIZE,
    RobotState,
    StepCommand,
    build_observation,
    observation_slices,
    projected_gravity,
    rotate_inverse,
    yaw_of,
)

Q_REF = np.linspace(-0.5, 0.5, 10)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]])


def _state(yaw: float = np.pi / 2) -> RobotState:
    return RobotState(
        base_pos=np.array([[1.0, 2.0, 0.6]]), base_quat=_yaw_quat(yaw), base_lin_vel=np.array([[0.5, 0.1, 0.0]]),
        base_ang_vel=np.array([[0.0, 0.0, 0.3]]), joint_pos=Q_REF[None] + 0.1, joint_vel=np.full((1, 10), 2.0),
        feet_pos=np.array([[[1.0, 2.1, 0.0], [0.9, 2.0, 0.05]]]), feet_yaw=np.array([[np.pi / 2, np.pi]]),
    )


def _command() -> StepCommand:
    return StepCommand(steps_pos=np.array([[[1.3, 2.0, 0.0], [1.0, 1.8, 0.0]]]), steps_yaw=np.array([[0.0, np.pi / 2]]),
                       velocity=np.array([[0.0, 1.0]]), phase=np.array([0.25]))


def test_quaternion_helpers() -> None:
    q = _yaw_quat(np.pi / 2)
    np.testing.assert_allclose(rotate_inverse(q, np.array([[0.0, 1.0, 0.0]])), [[1.0, 0.0, 0.0]], atol=1e-12)
    assert yaw_of(q)[0] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(projected_gravity(q), [[0, 0, -1]], atol=1e-12)
    # pitched 0.3 rad nose-down about y: gravity appears along +x... in the body frame
    pitch = np.array([[np.cos(0.15), 0.0, np.sin(0.15), 0.0]])
    np.testing.assert_allclose(projected_gravity(pitch), [[np.sin(0.3), 0, -np.cos(0.3)]], atol=1e-12)


def test_terms_in_the_base_frame_by_hand() -> None:
    obs = build_observation(_state(), _command(), Q_REF)[0]
    s = observation_slices()
    assert obs.shape == (OBSERVATION_SIZE,) == (52,)
    assert obs[s["base_height"]] == pytest.approx([0.6])
    np.testing.assert_allclose(obs[s["base_lin_vel_world"]], [0.5, 0.1, 0.0])  # world frame, not rotated
    np.testing.assert_allclose(obs[s["base_heading"]], [0.0, 1.0], atol=1e-12)  # (cos, sin) of 90 deg
    # right foot 0.1 m along world +y = base +x (base yawed 90 deg), 0.6 m down
    np.testing.assert_allclose(obs[s["feet_pos_base"]], [0.1, 0, -0.6, 0.0, 0.1, -0.55], atol=1e-6)
    np.testing.assert_allclose(obs[s["feet_heading_base"]], [0.0, np.pi / 2], atol=1e-6)
    np.testing.assert_allclose(obs[s["steps_pos_base"]], [0.0, -0.3, -0.6, -0.2, 0.0, -0.6], atol=1e-6)
    np.testing.assert_allclose(obs[s["steps_heading_base"]], [-np.pi / 2, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs[s["phase_clock"]], [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs[s["joint_pos"]], 0.1, atol=1e-6)  # relative to q_ref
    np.testing.assert_allclose(obs[s["joint_vel"]], 2.0)


def test_base_heading_is_continuous_through_pi() -> None:
    """Yawed just either side of +-pi the heading input barely changes (a wrapped angle would jump 2 pi)."""
    s = observation_slices()["base_heading"]
    left = build_observation(_state(np.pi - 0.01), _command(), Q_REF)[0][s]
    right = build_observation(_state(-np.pi + 0.01), _command(), Q_REF)[0][s]
    assert np.abs(left - right).max() < 0.03
    np.testing.assert_allclose(left, [-np.cos(0.01), np.sin(0.01)], atol=1e-9)
