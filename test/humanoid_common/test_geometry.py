"""Quaternion helpers agree with each other and with MuJoCo; the fall check's limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from humanoid_common.geometry import (
    cross,
    fall_reason,
    gravity_fall_reason,
    projected_gravity,
    quat_to_matrix,
    rigid_offset_com,
    rotate,
    rotate_inverse,
    yaw_of,
)


def test_helpers_agree_with_mujoco_on_random_rotations() -> None:
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(20, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    vecs = rng.normal(size=(20, 3))
    for q, v in zip(quats, vecs, strict=True):
        ref = np.empty(9)
        mujoco.mju_quat2Mat(ref, q)
        rot = ref.reshape(3, 3)
        np.testing.assert_allclose(quat_to_matrix(q), rot, atol=1e-12)
        np.testing.assert_allclose(rotate_inverse(q[None], v[None])[0], rot.T @ v, atol=1e-12)
        np.testing.assert_allclose(rotate(q, v), rot @ v, atol=1e-12)
        np.testing.assert_allclose(projected_gravity(q), rot.T @ [0, 0, -1], atol=1e-12)
        assert np.isclose(yaw_of(q), np.arctan2(rot[1, 0], rot[0, 0]))


def test_rigid_offset_com_moves_with_the_base() -> None:
    """The CoM point fixed in a base that translates and spins: its velocity is the time
    derivative of its position (central difference of the closed-form motion)."""
    offset = np.array([0.0136, 0.0016, -0.0303])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    rate, vel, dt = 2.0, np.array([0.5, -0.2, 0.1]), 1e-6

    def pose(t: float) -> tuple[np.ndarray, np.ndarray]:
        half = 0.5 * rate * t
        return vel * t + [1.0, 2.0, 0.6], np.concatenate([[np.cos(half)], np.sin(half) * axis])

    pos, quat = pose(0.3)
    com, com_vel = rigid_offset_com(pos, quat, vel, rate * axis, offset)
    np.testing.assert_allclose(com, pos + quat_to_matrix(quat) @ offset, atol=1e-12)
    before, after = (rigid_offset_com(*pose(0.3 + h), vel, rate * axis, offset)[0] for h in (-dt, dt))
    np.testing.assert_allclose(com_vel, (after - before) / (2 * dt), atol=1e-6)
    # batched rows agree with single ones
    batch = rigid_offset_com(np.stack([pos, pos]), np.stack([quat, quat]), np.stack([vel, vel]),
                             np.stack([rate * axis] * 2), offset)
    np.testing.assert_allclose(batch[1][1], com_vel, atol=1e-12)


def test_fall_reason_uses_the_paper_limits() -> None:
    upright = np.array([1.0, 0.0, 0.0, 0.0])
    assert fall_reason(upright, 0.6) == ""
    assert "height" in fall_reason(upright, 0.29)
    roll = 0.8  # sin(0.8) = 0.717 > 0.7
    assert "tilt" in fall_reason(np.array([np.cos(roll / 2), np.sin(roll / 2), 0, 0]), 0.6)
    assert fall_reason(np.array([np.cos(0.7 / 2), np.sin(0.7 / 2), 0, 0]), 0.6) == ""  # sin(0.7) = 0.644


def test_gravity_fall_reason_is_fall_reason_on_projected_gravity() -> None:
    roll = 0.9  # projected gravity y = sin(0.9) = 0.78
    quat = np.array([np.cos(roll / 2), np.sin(roll / 2), 0, 0])
    g = projected_gravity(quat)
    assert gravity_fall_reason(g[0], g[1], 0.6) == fall_reason(quat, 0.6) != ""
    assert gravity_fall_reason(0.0, 0.0, 0.29) == fall_reason(np.array([1.0, 0, 0, 0]), 0.29) != ""


def test_quat_to_matrix_normalises_its_input() -> None:
    quat = np.array([0.9, 0.1, 0.3, -0.2])
    expected = np.empty(9)
    mujoco.mju_quat2Mat(expected, quat / np.linalg.norm(quat))
    np.testing.assert_allclose(quat_to_matrix(quat * 3.0), expected.reshape(3, 3))


@pytest.mark.parametrize(("shape_a", "shape_b"), [((3,), (3,)), ((5, 3), (5, 3)), ((4, 1, 3), (4, 7, 3))])
def test_cross_is_numpys_cross_product_with_broadcasting(shape_a: tuple[int, ...], shape_b: tuple[int, ...]) -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=shape_a), rng.normal(size=shape_b)
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-14)
    np.testing.assert_allclose(cross(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])), [0, 0, 1.0])  # x × y = z
