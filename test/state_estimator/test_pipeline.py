"""The estimator's input logic without ROS (pipeline.EstimatorPipeline): samples in, what to
publish and report out, time injected."""

from __future__ import annotations

import math

import numpy as np
import pytest

from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from state_estimator.parameters import resolve_parameters
from state_estimator.pipeline import START_KEY, EstimatorPipeline, ImuSample, JointSample, Output

ROBOT = load_robot_config()
LEVEL = (1.0, 0.0, 0.0, 0.0)


def pipeline(*overrides: str) -> EstimatorPipeline:
    values, contact_point = resolve_parameters([config_file("state_estimator.yaml")], list(overrides))
    return EstimatorPipeline.from_parameters(values, contact_point, ROBOT)


def imu(t: float, roll: float = 0.0) -> ImuSample:
    return ImuSample(t, (math.cos(0.5 * roll), math.sin(0.5 * roll), 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 9.81))


def joints(t: float, offset: float = 0.0) -> JointSample:
    return JointSample(t, ROBOT.q_ref + offset, np.zeros(ROBOT.num_joints))


def stamps(first: float, count: int, period: float) -> list[float]:
    return [round(first + period * k, 6) for k in range(count)]


def published_stamps(outputs: list[Output]) -> list[float]:
    return [p.imu.stamp for out in outputs for p in out.published]


def test_500_hz_input_publishes_the_first_sample_of_each_10_ms_and_predicts_the_others() -> None:
    p = pipeline()
    outputs = []
    for t in stamps(10.0, 12, 0.002):  # 10.000 .. 10.022
        outputs += [p.on_joints(joints(t), now=t), p.on_imu(imu(t), now=t)]
    assert published_stamps(outputs) == [10.0, 10.01, 10.02]
    assert p.estimator.updates == 3 and p.estimator.propagations == 9
    assert [p.joints.stamp for out in outputs for p in out.published] == [10.0, 10.01, 10.02]


def test_a_late_sample_keeps_the_grid_and_a_gap_restarts_it() -> None:
    """Stamps 10.000, 10.0105 (0.5 ms late: due), 10.0195 (inside the 1 ms slack: due), then
    after a 30 ms gap 10.05 restarts the grid (next due 10.06, not 10.05's multiple)."""
    p = pipeline()
    outputs = []
    for t in (10.0, 10.0105, 10.0195, 10.05, 10.052, 10.058, 10.06):
        outputs += [p.on_joints(joints(t), now=t), p.on_imu(imu(t), now=t)]
    assert published_stamps(outputs) == [10.0, 10.0105, 10.0195, 10.05, 10.06]


def test_an_imu_sample_is_paired_with_the_joint_sample_of_its_stamp_whichever_comes_first() -> None:
    in_order, imu_first = pipeline(), pipeline()
    for p in (in_order, imu_first):
        p.on_joints(joints(9.99), now=10.0)
        p.on_imu(imu(9.99), now=10.0)
    in_order.on_joints(joints(10.0, 0.05), now=10.0)
    expected = in_order.on_imu(imu(10.0), now=10.0).published
    held = imu_first.on_imu(imu(10.0), now=10.0)
    assert held.published == [] and imu_first.holding  # waits for its joint sample
    got = imu_first.on_joints(joints(10.0, 0.05), now=10.0).published
    assert [p.joints.stamp for p in got] == [p.joints.stamp for p in expected] == [10.0]
    np.testing.assert_array_equal(got[0].estimate.velocity, expected[0].estimate.velocity)
    np.testing.assert_array_equal(got[0].estimate.position, expected[0].estimate.position)


def test_a_held_sample_released_without_its_joint_sample_takes_the_previous_one() -> None:
    p = pipeline()
    p.on_joints(joints(9.99), now=10.0)
    p.on_imu(imu(9.99), now=10.0)
    p.on_imu(imu(10.0), now=10.0)
    released = p.release_held(now=10.005).published
    assert [(x.imu.stamp, x.joints.stamp) for x in released] == [(10.0, 9.99)]
    assert not p.holding


def test_a_future_stamped_joint_sample_is_refused_and_counted() -> None:
    p = pipeline()  # max_stamp_lead 0.02 s as configured
    out = p.on_joints(joints(10.03), now=10.0)
    assert out.rejects[0].reason == "future" and out.rejects[0].count == 1
    assert p.rejects.counts == {"joint_states.future": 1}
    assert p.on_joints(joints(10.0), now=10.0).rejects == []  # not "out of order" after the refused one


def test_a_stale_imu_sample_is_refused_and_the_state_stays_waiting() -> None:
    p = pipeline()  # max_stamp_age 0.5 s
    p.on_joints(joints(9.4), now=9.4)
    out = p.on_imu(imu(9.4), now=10.0)
    assert [(r.source, r.reason) for r in out.rejects] == [("imu", "stale")]
    assert out.published == [] and p.state == "waiting"


def test_a_single_tilted_sample_is_one_outlier() -> None:
    p = pipeline()
    outputs = []
    for k, t in enumerate(stamps(10.0, 11, 0.002)):
        p.on_joints(joints(t), now=t)
        outputs.append(p.on_imu(imu(t, roll=math.radians(60.0) if k == 5 else 0.0), now=t))
    assert p.rejects.counts == {"imu.implausible_jump": 1}
    assert published_stamps(outputs) == [10.0, 10.012, 10.02]  # 10.01 refused: the next sample is published


def test_states_and_the_start_report_carry_the_first_imu_stamp() -> None:
    p = pipeline()
    first = p.on_imu(imu(10.0), now=10.0)  # no joint sample yet: held, then released without one
    first.add(p.release_held(now=10.0))
    assert {r.values.get(START_KEY) for r in first.reports} >= {repr(10.0)}
    assert p.state == "waiting" and first.published == []
    p.on_joints(joints(10.01), now=10.01)
    running = p.on_imu(imu(10.01), now=10.01)
    assert [r.message for r in running.reports] == ["estimating"]  # no second start report
    assert p.state == "running"


def test_the_watchdog_stops_after_imu_timeout_of_now_and_the_next_sample_starts_again() -> None:
    p = pipeline()  # imu_timeout 0.05 s
    p.on_joints(joints(10.0), now=10.0)
    p.on_imu(imu(10.0), now=10.0)
    assert p.watchdog(now=10.045).reports == []  # not yet more than 50 ms
    out = p.watchdog(now=10.06)
    assert p.state == "imu_timeout" and out.reports[0].level == "error"
    p.on_joints(joints(10.1), now=10.1)
    back = p.on_imu(imu(10.1), now=10.1)
    assert [x.imu.stamp for x in back.published] == [10.1]
    assert [r.values.get(START_KEY) for r in back.reports if START_KEY in r.values] == [repr(10.1)]
    assert p.state == "running" and back.published[0].estimate.status == "initialised"


def test_a_joint_sample_older_than_joint_timeout_is_not_published() -> None:
    p = pipeline()
    p.on_joints(joints(10.0), now=10.0)
    p.on_imu(imu(10.0), now=10.0)
    out = p.on_imu(imu(10.06), now=10.06)  # the newest joint sample is 60 ms old
    out.add(p.release_held(now=10.06))
    assert out.published == [] and p.state == "stale_joints"


def test_reset_starts_again_at_the_origin_as_a_fresh_pipeline_does() -> None:
    """After reset the output equals that of a pipeline started at the next sample (what
    the offline replay does at a recorded start): filter, publish grid and all. Without
    the reset the same samples give another estimate on another grid."""
    p, fresh, kept = pipeline(), pipeline(), pipeline()
    for t in stamps(10.0, 30, 0.002):  # 10.000 .. 10.058: published every 10 ms
        for q in (p, kept):
            q.on_joints(joints(t, 0.001 * (t - 10.0)), now=t)
            q.on_imu(imu(t), now=t)
    p.reset()
    outputs: dict[str, list[Output]] = {"p": [], "fresh": [], "kept": []}
    for t in (10.065, 10.07, 10.075):  # a fresh grid starts at 10.065: due again at 10.075, not 10.07
        for name, q in (("p", p), ("fresh", fresh), ("kept", kept)):
            outputs[name].append(q.on_joints(joints(t, 0.02), now=t).add(q.on_imu(imu(t), now=t)))
    assert published_stamps(outputs["p"]) == published_stamps(outputs["fresh"]) == [10.065, 10.075]
    assert published_stamps(outputs["kept"]) == [10.065, 10.07]
    for a, b in zip([x for o in outputs["p"] for x in o.published], [x for o in outputs["fresh"] for x in o.published],
                    strict=True):
        np.testing.assert_array_equal(a.estimate.position, b.estimate.position)
        np.testing.assert_array_equal(a.estimate.velocity, b.estimate.velocity)
    first_kept = outputs["kept"][0].published[0].estimate
    assert np.abs(first_kept.position - outputs["fresh"][0].published[0].estimate.position).max() > 1e-4
    assert p.estimator.updates == 6 + 2


def test_gait_phase_is_the_newest_stamped_before_the_imu_sample_and_not_before_the_start() -> None:
    """Right stance at phase 0.25 gives trust [1, 0]; a phase stamped at the IMU instant
    itself is not used yet (it may come before or after the sample). The filter's first
    sample (10.0) trusts both feet, though a phase stamped before it arrived: a bag that
    starts at that sample has none, and its replay must give the same."""
    p = pipeline("publish_rate=0.0")
    fields = {"stamp": 9.99, "phase": 0.25, "step_duration": ROBOT.step_duration, "right_stance": 1.0,
              "left_stance": 0.0}
    p.on_gait_phase(fields)
    p.on_joints(joints(10.0), now=10.0)
    assert p.on_imu(imu(10.0), now=10.0).published[0].estimate.trust.tolist() == [1.0, 1.0]
    p.on_gait_phase({**fields, "stamp": 10.0})
    p.on_gait_phase({**fields, "stamp": 10.01, "phase": 0.75, "right_stance": 0.0, "left_stance": 1.0})
    p.on_joints(joints(10.01), now=10.01)
    out = p.on_imu(imu(10.01), now=10.01)
    assert out.published[0].estimate.trust.tolist() == [1.0, 0.0]
    assert p.on_gait_phase({**fields, "stamp": math.nan}).rejects[0].reason == "non_finite"


def test_a_bag_that_starts_at_the_filters_first_sample_reproduces_it() -> None:
    """The live filter heard the planner before its start (10.0); a bag recorded from that
    sample on has not. Fed the same samples from there, both give the same estimates to the
    last bit (a walking gait: the trust depends on the phase)."""
    fields = {"phase": 0.25, "step_duration": ROBOT.step_duration, "right_stance": 1.0, "left_stance": 0.0}
    live, replayed = pipeline("publish_rate=0.0"), pipeline("publish_rate=0.0")
    live.on_gait_phase({**fields, "stamp": 9.99})
    estimates = {id(live): [], id(replayed): []}
    for k, t in enumerate(stamps(10.0, 20, 0.01)):
        swing_left = (k // 5) % 2 == 0
        gait = {**fields, "stamp": t, "phase": (0.25 + 0.1 * k) % 1.0,
                "right_stance": float(swing_left), "left_stance": float(not swing_left)}
        for p in (live, replayed):
            p.on_gait_phase(gait)
            p.on_joints(joints(t, 0.01 * k), now=t)
            estimates[id(p)] += [(e.estimate.velocity.tolist(), e.estimate.trust.tolist())
                                 for e in p.on_imu(imu(t), now=t).published]
    assert len(estimates[id(live)]) == 20 and estimates[id(live)] == estimates[id(replayed)]


@pytest.mark.parametrize("text", ["publish_rate=-1", "imu_timeout=0", "kalman.sensor_velocity=0.0", "nope=1"])
def test_parameters_are_validated_as_the_node_does(text: str) -> None:
    with pytest.raises(ValueError, match=text.split("=")[0].split(".")[-1]):
        pipeline(text)
