"""state_estimator_replay on a bag written here: a "live" pipeline fed in a scrambled
arrival order (IMU samples before their joint samples, gait phases after the IMU sample of
their stamp), reset in the middle, its odom and start report recorded from a point after it
started. The replay, in stamp order from the recorded start, must give the same odometry."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from humanoid_common import contract, wire
from humanoid_common.bag_io import BagWriter
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from state_estimator import replay, samples
from state_estimator.parameters import resolve_parameters
from state_estimator.pipeline import START_KEY, EstimatorPipeline, Output

ROBOT = load_robot_config()
BAG_FROM = 10.1  # s: the recorder's first message (the live pipeline started at 10.0)
RESET_AFTER = 10.15  # s: the live pipeline is reset after the IMU sample of this stamp
END = 10.6


def stamp(t: float) -> float:
    """t as a header stamp gives it back (sec + 1e-9 nanosec): what both sides filter at."""
    sec, nanosec = wire.stamp_fields(t)
    return sec + 1e-9 * nanosec


def header(msg: object, t: float) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = wire.stamp_fields(t)  # type: ignore[attr-defined]


def imu_msg(t: float) -> object:
    msg = wire.message("sensor_msgs/msg/Imu")
    header(msg, t)
    roll = 0.02 * math.sin(7.0 * t)
    msg.orientation.w, msg.orientation.x = math.cos(0.5 * roll), math.sin(0.5 * roll)
    msg.angular_velocity.x = 0.07 * math.cos(7.0 * t)
    msg.linear_acceleration.x, msg.linear_acceleration.z = 0.3 * math.sin(5.0 * t), 9.81 + 0.2 * math.cos(3.0 * t)
    return msg


def joint_msg(t: float) -> object:
    q = ROBOT.q_ref + 0.03 * np.sin(4.0 * t + np.arange(ROBOT.num_joints))
    qd = 0.12 * np.cos(4.0 * t + np.arange(ROBOT.num_joints))
    msg = wire.message("sensor_msgs/msg/JointState", name=list(ROBOT.joint_names), position=q, velocity=qd)
    header(msg, t)
    return msg


def gait_msg(t: float) -> object:
    fields = dict.fromkeys(contract.GAIT_PHASE_FIELDS, 0.0)
    fields.update(stamp=stamp(t), phase=((t - 10.0) / (2 * ROBOT.step_duration)) % 1.0,
                  step_duration=ROBOT.step_duration, right_stance=1.0, left_stance=0.0)
    if fields["phase"] >= 0.5:
        fields.update(right_stance=0.0, left_stance=1.0)
    dim = wire.message("std_msgs/msg/MultiArrayDimension", label=contract.GAIT_PHASE_LABEL, size=len(fields),
                       stride=len(fields))
    layout = wire.message("std_msgs/msg/MultiArrayLayout", dim=[dim])
    return wire.message("std_msgs/msg/Float64MultiArray", layout=layout,
                        data=np.array(contract.encode_gait_phase(fields)))


def odom_msg(t: float, row: np.ndarray) -> object:
    msg = wire.message("nav_msgs/msg/Odometry")
    header(msg, t)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    p.x, p.y, p.z, v.x, v.y, v.z = (float(x) for x in row)
    return msg


def diagnostics_msg(values: dict[str, str]) -> object:
    kvs = [wire.message("diagnostic_msgs/msg/KeyValue", key=k, value=v) for k, v in values.items()]
    status = wire.message("diagnostic_msgs/msg/DiagnosticStatus", name="state_estimator: estimator",
                          hardware_id="state_estimator", values=kvs)
    return wire.message("diagnostic_msgs/msg/DiagnosticArray", status=[status])


def arrivals() -> list[tuple[str, float, object]]:
    """(topic, stamp, message) in arrival order: 500 Hz IMU and joints, 100 Hz gait phases;
    every third IMU sample before its joint sample, each gait phase after the IMU sample
    of its stamp (it answers that period's odom)."""
    out: list[tuple[str, float, object]] = []
    for k in range(round((END - 10.0) / 0.002)):
        t = round(10.0 + 0.002 * k, 6)
        pair = [("/joint_states", t, joint_msg(t)), ("/imu/data", t, imu_msg(t))]
        out += pair[::-1] if k % 3 == 0 else pair
        if k % 5 == 0:
            out.append(("/gait_phase", t, gait_msg(t)))
    return out


def live_run(bag: Path, perturb: float = 0.0) -> dict[float, np.ndarray]:
    """The live pipeline on arrivals(), through the node's decoders; what arrived from BAG_FROM
    on is written to the bag, as a recorder that came up late has it. Reset after the gait
    phase of RESET_AFTER (between two IMU samples, as the node's lock makes it). perturb:
    added to the 20th recorded odom."""
    values, contact_point = resolve_parameters([config_file("state_estimator.yaml")], [])
    live = EstimatorPipeline.from_parameters(values, contact_point, ROBOT)
    index_of = {name: i for i, name in enumerate(ROBOT.joint_names)}
    writer = BagWriter(bag)
    for topic, msgtype in (*((t, m) for t, (m, _) in replay.INPUTS.items()), replay.ODOM, replay.DIAGNOSTICS):
        writer.add_topic(topic, msgtype, [])
    published: dict[float, np.ndarray] = {}
    log_ns = 0

    def write(topic: str, msg: object) -> None:
        nonlocal log_ns
        log_ns += 1000
        writer.write(topic, log_ns, wire.encode(msg))

    def emit(out: Output, recording: bool) -> None:
        for report in out.reports:
            if START_KEY in report.values and recording:
                write(replay.DIAGNOSTICS[0], diagnostics_msg({k: str(v) for k, v in report.values.items()}))
        for p in out.published:
            row = np.concatenate((p.estimate.position, p.estimate.velocity))
            if recording:
                published[p.imu.stamp] = row
                write(replay.ODOM[0], odom_msg(p.imu.stamp, row + (perturb if len(published) == 20 else 0.0)))

    for topic, t, msg in arrivals():
        recording, now = t >= BAG_FROM, stamp(t) + 0.001  # the sample is 1 ms in transit
        log_ns = max(log_ns, round((t - 10.0) * 1e9))
        if recording:
            write(topic, msg)
        if topic == "/imu/data":
            emit(live.on_imu(samples.imu_sample(msg), now), recording)
        elif topic == "/joint_states":
            emit(live.on_joints(samples.joint_sample(msg, index_of), now), recording)
        else:
            emit(live.on_gait_phase(samples.gait_phase_fields(msg)), recording)
            if math.isclose(t, RESET_AFTER):
                emit(live.reset(), recording)
    writer.close()
    return published


def test_the_replay_reproduces_the_live_odometry_from_the_recorded_restart(tmp_path: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    bag, table = tmp_path / "bag", tmp_path / "odom.csv"
    live = live_run(bag)
    assert replay.main([str(bag), "--compare", "--out", str(table)]) == 0
    said = capsys.readouterr().out
    assert f"filter started at {RESET_AFTER + 0.002:.6f} s (the estimator's start report in the bag)" in said
    rows = list(csv.DictReader(table.open()))
    compared = [r for r in rows if r["in_replay"] == "1" and r["in_bag"] == "1"]
    # the reset at 10.15: the filter restarts at 10.152 and publishes from there every 10 ms
    assert float(compared[0]["stamp"]) == pytest.approx(RESET_AFTER + 0.002)
    assert len(compared) == len([t for t in live if t > RESET_AFTER]) == 45
    assert max(float(r["velocity_difference"]) for r in compared) == 0.0
    walked = [float(r["bag_vx"]) for r in compared]
    assert max(map(abs, walked)) > 1e-3  # the estimate moves: a replay stuck at rest would not match


def test_started_anywhere_else_the_replay_differs_and_says_so(tmp_path: Path) -> None:
    """From the bag's first sample (the live filter had run 0.1 s by then) it is not the run."""
    bag = tmp_path / "bag"
    live_run(bag)
    assert replay.main([str(bag), "--compare", "--start", str(stamp(BAG_FROM))]) == 1


def test_a_recorded_odometry_2e_6_off_fails_the_comparison(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    live_run(bag, perturb=2e-6)
    assert replay.main([str(bag), "--compare"]) == 1
    assert replay.main([str(bag), "--compare", "--tolerance", "3e-6"]) == 0


def test_a_bad_parameter_or_bag_exits_2(tmp_path: Path) -> None:
    assert replay.main([str(tmp_path / "none")]) == 2
    bag = tmp_path / "bag"
    live_run(bag)
    assert replay.main([str(bag), "-p", "imu_timeout=0"]) == 2


def test_a_start_report_from_before_the_bags_first_imu_sample_is_not_replayed_from() -> None:
    """A recorder that joined late still gets the estimator's earlier reports (0.01 s) but
    not that filter's samples: the replay starts at the first report whose sample it holds."""
    from state_estimator.replay import starts_in_bag

    assert starts_in_bag([0.01, 0.22], 0.21) == [0.22]
    assert starts_in_bag([0.21, 0.5], 0.21) == [0.21, 0.5]
    assert starts_in_bag([0.01], 0.21) == []
    assert starts_in_bag([0.01], None) == []

