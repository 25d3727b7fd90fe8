"""The contact-slip check on hand-made ground truth: a still contact point and a sliding one."""

from __future__ import annotations

import numpy as np
import pytest

from humanoid_common.robot import load_robot_config
from state_estimator.contact_slip import Streams, estimate_shortfall, slip_of
from state_estimator.kinematics import LegKinematics

ROBOT = load_robot_config()
T = np.arange(0.0, 2.06, 0.002)  # joint samples at 500 Hz; the check starts after 2 s of settling


def _streams(base_vel: np.ndarray, yaw_rate: float, odom_pos: np.ndarray | None = None) -> Streams:
    """Joints frozen at q_ref, base orientation level and yaw-aligned, a right-stance gait
    message at phase 0.25 (mid-stance: full trust) just before the checked samples."""
    n = T.size
    gait = {"stamp": 2.0, "phase": 0.2, "contact_schedule": 1.0, "swing_foot": 1.0, "step_index": 4.0,
            "remaining_time": 0.2, "step_duration": ROBOT.step_duration, "right_stance": 1.0, "left_stance": 0.0}
    truth_pos = np.outer(T, base_vel) + [0.0, 0.0, 0.6]
    return Streams(
        joint_t=T, q=np.tile(ROBOT.q_ref, (n, 1)), qd=np.zeros((n, 10)), truth_t=T, truth_pos=truth_pos,
        truth_quat=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), truth_vel=np.tile(base_vel, (n, 1)),
        truth_angvel=np.tile([0.0, 0.0, yaw_rate], (n, 1)), gait=[gait],
        odom_t=T if odom_pos is not None else np.zeros(0),
        odom_pos=odom_pos if odom_pos is not None else np.zeros((0, 3)),
    )


def test_a_foot_pivoting_about_its_contact_point_does_not_slip() -> None:
    """Base turning at 1 rad/s about the right sole, joints still: that sole stays put."""
    sole = LegKinematics(ROBOT.model_path, ROBOT.joint_names, "sole").feet(
        ROBOT.q_ref, np.zeros(10), np.eye(3), np.zeros(3)).position[0]
    w = np.array([0.0, 0.0, 1.0])
    r = slip_of(_streams(-np.cross(w, sole), 1.0), "sole", settle=2.0, step_duration=ROBOT.step_duration)
    assert r["samples"] > 20
    assert r["base_speed"] == pytest.approx(np.hypot(sole[0], sole[1]), rel=1e-6)
    assert abs(r["point_velocity_along"]) < 1e-9 and r["point_speed_rms"] < 1e-9
    assert r["distance_share_lost"] == pytest.approx(0.0, abs=1e-9)


def test_a_foot_carried_along_with_the_base_loses_all_the_distance() -> None:
    """Base gliding at 0.5 m/s with frozen joints: the trusted foot slides at 0.5 m/s."""
    r = slip_of(_streams(np.array([0.5, 0.0, 0.0]), 0.0), "rolling", settle=2.0, step_duration=ROBOT.step_duration)
    assert r["point_velocity_along"] == pytest.approx(0.5)
    assert r["point_velocity_across"] == pytest.approx(0.0, abs=1e-12)
    assert r["distance_share_lost"] == pytest.approx(1.0)


def test_estimate_shortfall_compares_distances_after_settling() -> None:
    truth_v = np.array([0.5, 0.0, 0.0])
    odom = np.outer(T, 0.8 * truth_v) + [0.0, 0.0, 0.6]  # reads 80 % of the speed
    streams = _streams(truth_v, 0.0, odom)
    assert estimate_shortfall(streams, settle=0.5) == pytest.approx(0.2)
    assert estimate_shortfall(_streams(truth_v, 0.0), settle=0.5) is None
