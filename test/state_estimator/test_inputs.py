"""Input checks of the node as pure functions."""

from __future__ import annotations

import math

import pytest

from state_estimator.inputs import (
    ImuJointPairing,
    JumpGate,
    RejectCounter,
    StampedHistory,
    imu_problem,
    quaternion_angle,
    stamp_problem,
)


def test_stamps_must_increase_and_be_recent() -> None:
    assert stamp_problem(10.0, None, 10.01, 0.5) is None
    assert stamp_problem(10.0, 10.0, 10.01, 0.5) == "out_of_order"
    assert stamp_problem(9.9, 10.0, 10.01, 0.5) == "out_of_order"
    assert stamp_problem(9.0, 8.0, 10.0, 0.5) == "stale"
    assert stamp_problem(11.0, 8.0, 10.0, 0.5) == "future"  # a wrong clock
    assert stamp_problem(10.03, 8.0, 10.0, 0.5, max_lead=0.02) == "future"  # ahead by more than the lead
    assert stamp_problem(10.01, 8.0, 10.0, 0.5, max_lead=0.02) is None
    assert stamp_problem(11.0, 8.0, 10.0, 0.0, max_lead=0.02) is None  # max_age 0: no stamp checks (replay)
    assert stamp_problem(9.0, 8.0, 10.0, 0.0) is None  # age checks disabled
    assert stamp_problem(11.0, 8.0, 10.0, 0.0) is None
    assert stamp_problem(math.nan, None, 10.0, 0.5) == "bad_stamp"


def test_imu_values_must_be_finite_and_the_quaternion_a_rotation() -> None:
    ok = ((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))
    assert imu_problem(*ok) is None
    assert imu_problem((1.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0), (0.0, 0.0, 9.81)) == "non_finite"
    assert imu_problem((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, math.inf, 9.81)) == "non_finite"
    assert imu_problem((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)) == "bad_quaternion"


def test_reject_counter_counts_per_source_and_reason() -> None:
    counter = RejectCounter()
    counter.add("imu", "non_finite")
    assert counter.add("imu", "non_finite") == 2
    counter.add("joint_states", "bad_joints")
    assert counter.counts == {"imu.non_finite": 2, "joint_states.bad_joints": 1}
    assert counter.total == 3


def test_stamped_history_pairs_by_stamp_not_by_arrival() -> None:
    history: StampedHistory[str] = StampedHistory(3)
    assert history.at(1.0) is None
    for stamp, value in ((1.00, "a"), (1.01, "b"), (1.02, "c")):
        history.add(stamp, value)
    assert history.at(1.01) == (1.01, "b")  # the IMU sample of 1.01 meets the joints of 1.01
    assert history.at(1.015) == (1.01, "b")  # between samples: the one before
    assert history.at(5.0) == (1.02, "c")
    assert history.at(0.5) == (1.00, "a")  # every sample later: the closest (the node checks the gap)
    history.add(1.03, "d")  # size 3: the oldest goes
    assert history.at(1.0) == (1.01, "b")
    assert history.newest_stamp == 1.03  # what the node checks the next sample's order against
    history.clear()
    assert history.at(1.0) is None and history.newest_stamp is None


def test_a_second_sample_at_the_newest_stamp_replaces_it() -> None:
    """motor_bridge publishes every bus cycle; in lockstep /clock may not have moved between two."""
    history: StampedHistory[str] = StampedHistory(3)
    history.add(1.00, "a")
    history.add(1.01, "b")
    history.add(1.01, "b2")
    assert history.at(1.01) == (1.01, "b2")
    assert history.at(1.005) == (1.00, "a")  # the earlier sample is kept
    history.add(1.02, "c")
    history.add(1.03, "d")
    assert history.at(1.0) == (1.01, "b2")  # the replacement did not take a slot


def test_an_imu_sample_that_arrives_first_waits_for_the_joint_sample_of_its_stamp() -> None:
    pairing: ImuJointPairing[str, str] = ImuJointPairing(history=5, wait=0.005)
    assert pairing.add_imu(0.0, "imu0", now=100.0) == []  # no joints yet: held
    assert pairing.holding
    [first] = pairing.add_joints(0.0, "q0")
    assert not pairing.holding
    assert (first.stamp, first.imu, first.joints) == (0.0, "imu0", (0.0, "q0"))
    # joints first, then the IMU sample: released at once with them
    assert pairing.add_joints(0.01, "q1") == []
    [second] = pairing.add_imu(0.01, "imu1", now=100.01)
    assert second.joints == (0.01, "q1")
    assert not pairing.holding
    # the IMU sample first, as an executor serving imu/data before joint_states does: it is
    # not paired with the 10 ms old q1 but with q2 when that comes
    assert pairing.add_imu(0.02, "imu2", now=100.02) == []
    [third] = pairing.add_joints(0.02, "q2")
    assert third.joints == (0.02, "q2")


def test_a_held_imu_sample_goes_with_older_joints_when_its_own_do_not_come() -> None:
    pairing: ImuJointPairing[str, str] = ImuJointPairing(history=5, wait=0.005)
    pairing.add_joints(0.0, "q0")
    pairing.add_imu(0.0, "imu0", now=100.0)
    assert pairing.add_imu(0.01, "imu1", now=100.01) == []
    assert pairing.release_due(now=100.014) == []  # 4 ms: still waiting
    [late] = pairing.release_due(now=100.016)
    assert (late.imu, late.joints) == ("imu1", (0.0, "q0"))  # the node's joint_timeout judges the age
    # the next IMU sample releases a held one first, in arrival order
    pairing.add_imu(0.02, "imu2", now=100.02)
    released = pairing.add_imu(0.03, "imu3", now=100.03)
    assert [r.imu for r in released] == ["imu2"]
    assert pairing.holding  # imu3
    pairing.clear()
    assert not pairing.holding
    assert pairing.release_due(now=200.0) == []


def test_history_before_excludes_the_same_stamp() -> None:
    history: StampedHistory[str] = StampedHistory(3)
    assert history.before(1.0) is None
    history.add(1.0, "a")
    history.add(2.0, "b")
    assert history.before(2.0) == (1.0, "a")  # a message stamped at the sample's instant is not before it
    assert history.before(2.5) == (2.0, "b")
    assert history.before(1.0) is None


def test_quaternion_angle_is_the_rotation_between_two_orientations() -> None:
    half = 0.25  # a 0.5 rad rotation about x: (cos 0.25, sin 0.25, 0, 0)
    assert quaternion_angle((1, 0, 0, 0), (math.cos(half), math.sin(half), 0, 0)) == pytest.approx(0.5)
    assert quaternion_angle((1, 0, 0, 0), (-1, 0, 0, 0)) == pytest.approx(0.0)  # q and -q: the same rotation


def test_jump_gate_refuses_one_outlier_and_takes_a_jump_that_persists() -> None:
    gate: JumpGate[float] = JumpGate(lambda a, b: abs(a - b), max_rate=10.0, tolerance=0.05, max_gap=0.05)
    assert gate.check(0.000, 0.0)  # the first sample
    assert gate.check(0.002, 0.07)  # 0.07 <= 10 * 0.002 + 0.05
    assert not gate.check(0.004, 1.0)  # an outlier
    assert gate.check(0.006, 0.08)  # the stream goes on from the last good sample
    assert not gate.check(0.008, 2.0)
    assert gate.check(0.010, 2.01)  # agrees with the refused one before it: a real jump
    assert gate.check(0.012, 2.02)
    assert gate.check(0.2, 9.0)  # after a gap longer than max_gap: anything
