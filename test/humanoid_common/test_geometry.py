"""Quaternion helpers agree with each other and with MuJoCo; the fall check's limits."""

from __future__ import annotations

import mujoco
import numpy as np

from humanoid_common.geometry import (
    fall_reason,
    gravity_fall_reason,
    projected_gravity,
    quat_to_matrix,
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
        np.testing.assert_allclose(projected_gravity(q), rot.T @ [0, 0, -1], atol=1e-12)
        assert np.isclose(yaw_of(q), np.arctan2(rot[1, 0], rot[0, 0]))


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
