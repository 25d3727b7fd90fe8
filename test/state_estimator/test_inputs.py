"""Input checks of the node as pure functions."""

from __future__ import annotations

import math

from state_estimator.inputs import RejectCounter, StampedHistory, imu_problem, stamp_problem


def test_stamps_must_increase_and_be_recent() -> None:
    assert stamp_problem(10.0, None, 10.01, 0.5) is None
    assert stamp_problem(10.0, 10.0, 10.01, 0.5) == "out_of_order"
    assert stamp_problem(9.9, 10.0, 10.01, 0.5) == "out_of_order"
    assert stamp_problem(9.0, 8.0, 10.0, 0.5) == "stale"
    assert stamp_problem(11.0, 8.0, 10.0, 0.5) == "future"  # a wrong clock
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
