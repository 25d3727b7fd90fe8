"""Motor map (config/motor_bridge.yaml) and the knee-ankle transmission, against hand-computed values."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from humanoid_common.robot import load_robot_config
from motor_bridge.motor_map import (
    bridge_rate,
    joint_to_raw_positions,
    load_motor_map,
    raw_to_joint_positions,
    read_parameters,
)

ROBOT = load_robot_config()
MAP = load_motor_map(robot=ROBOT)
RK, RA = ROBOT.joint_names.index("right_knee"), ROBOT.joint_names.index("right_ankle")
LK, LA = ROBOT.joint_names.index("left_knee"), ROBOT.joint_names.index("left_ankle")


def test_map_covers_the_robot_joints_in_order_with_the_robot_gains_and_limits() -> None:
    assert MAP.joint_names == ROBOT.joint_names
    assert np.all(MAP.vector("kp") == ROBOT.kp) and np.all(MAP.vector("kd") == ROBOT.kd)
    np.testing.assert_array_equal(MAP.vector("torque_limit"), ROBOT.effort_limit)
    assert len(MAP.motor_index()) == 10  # (bus, id) pairs are unique
    assert all(len(MAP.motors_on(b)) <= 3 for b in MAP.buses)  # <= 3 motors per bus at 1 kHz


def test_transmission_matches_hand_computed_values_at_q_ref() -> None:
    m = MAP.transmission.to_motor(ROBOT.q_ref)
    # ankle motor = knee + ankle = 1.4087 + (-0.708876) = 0.699824; the others are unchanged
    assert m[RA] == pytest.approx(0.699824) and m[LA] == pytest.approx(0.699824)
    assert m[RK] == pytest.approx(1.4087)
    np.testing.assert_allclose(np.delete(m, [RA, LA]), np.delete(ROBOT.q_ref, [RA, LA]))


def test_joint_torque_is_j_transpose_of_motor_torque() -> None:
    tau_m = np.zeros(10)
    tau_m[RK], tau_m[RA] = 10.0, 5.0
    tau_q = MAP.transmission.joint_torque(tau_m)
    # knee joint feels both motors (10 + 5 = 15 N m), ankle joint only the ankle motor (5)
    assert tau_q[RK] == pytest.approx(15.0) and tau_q[RA] == pytest.approx(5.0)
    np.testing.assert_allclose(MAP.transmission.motor_torque(tau_q), tau_m)


def test_transmission_is_the_robot_configs() -> None:
    np.testing.assert_array_equal(MAP.transmission.motor_from_joint, ROBOT.motor_from_joint)


def test_joint_to_protocol_to_joint_round_trip() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(ROBOT.lower, ROBOT.upper)
        p = joint_to_raw_positions(MAP, q)
        np.testing.assert_allclose(raw_to_joint_positions(MAP, p), q, atol=1e-12)


def test_direction_and_zero_offset_in_protocol_units(tmp_path: Path) -> None:
    q = ROBOT.q_ref.copy()
    p = joint_to_raw_positions(MAP, q)
    # left motors are mounted mirrored (direction -1): p = -(knee + ankle) for the left ankle
    assert p[LA] == pytest.approx(-0.699824) and p[RA] == pytest.approx(0.699824)
    params = read_parameters()
    params["motors"]["right_knee"].update(zero_offset=0.5, gear_ratio=2.0)
    path = _write(tmp_path, params)
    spec = load_motor_map(path, ROBOT).motors[RK]
    # p = 1 * 2 * 1.4087 + 0.5 = 3.3174;  torque 10 N m at the motor -> 5 N m raw; kp 30 -> 7.5
    assert spec.to_raw_position(1.4087) == pytest.approx(3.3174)
    assert spec.from_raw_position(3.3174) == pytest.approx(1.4087)
    assert spec.to_raw_torque(10.0) == pytest.approx(5.0) and spec.to_raw_gain(30.0) == pytest.approx(7.5)


def _write(tmp_path: Path, params: dict) -> Path:
    path = tmp_path / "motor_bridge.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("joint", "change", "message"),
    [
        ("right_knee", {"can_id": 2}, "share CAN id"),
        ("right_knee", {"bus": "can9"}, "bus 'can9'"),
        ("right_knee", {"direction": 0.5}, "direction"),
        ("right_knee", {"t_range": [1.0]}, "t_range"),
        # the robot's facts have one home: a copy in the motor map is refused, naming both values
        ("right_knee", {"torque_limit": 500.0}, r"torque_limit 500.0 belongs to robot.yaml \(which says 144\)"),
        ("right_knee", {"kp": 30.0}, r"kp 30.0 belongs to robot.yaml \(which says 30\)"),
    ],
)
def test_bad_entries_are_rejected_naming_them(tmp_path: Path, joint: str, change: dict, message: str) -> None:
    params = read_parameters()
    params["motors"][joint].update(change)
    with pytest.raises(ValueError, match=message):
        load_motor_map(_write(tmp_path, params), ROBOT)


def test_robot_gains_and_limits_outside_a_motor_s_protocol_ranges_are_refused(tmp_path: Path) -> None:
    """The motor map takes kp, kd and the torque limit from robot.yaml, and checks them
    against each motor's firmware ranges (kp 0..500, t +/-144 for the knee)."""
    with pytest.raises(ValueError, match=r"robot.yaml's kp 900 outside kp_range"):
        load_motor_map(None, replace(ROBOT, kp=900.0))
    effort = ROBOT.effort_limit.copy()
    effort[RK] = 500.0
    with pytest.raises(ValueError, match=r"motors.right_knee: robot.yaml's torque limit 500.0"):
        load_motor_map(None, replace(ROBOT, effort_limit=effort))


def test_missing_joint_is_rejected(tmp_path: Path) -> None:
    params = read_parameters()
    del params["motors"]["left_ankle"]
    with pytest.raises(ValueError, match="differ from robot joints"):
        load_motor_map(_write(tmp_path, params), ROBOT)


def test_bridge_rate_is_read_from_the_same_file(tmp_path: Path) -> None:
    """Lockstep hardware in the loop steps 1 / (rate * dt) physics steps per bus cycle."""
    assert bridge_rate() == 500.0
    params = read_parameters()
    params["rate"] = 250.0
    assert bridge_rate(_write(tmp_path, params)) == 250.0
    params["rate"] = 0.0
    with pytest.raises(ValueError, match="rate must be > 0"):
        bridge_rate(_write(tmp_path, params))
