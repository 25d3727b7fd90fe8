"""A recorded closed-loop run's imu/data, joint_states and gait_phase reproduce the odometry
recorded in the run: re-estimated offline (state_estimator_replay) exactly, at every
recorded stamp; replayed through bag_play into a fresh estimator process once the replayed
filter has converged from its initial covariance (see SETTLE_S).

The run is the walk demo's graph in lockstep (its bag, log time from /clock) with the
committed walking policy, or while none is committed the committed in-training checkpoint
(it balances and shuffles: the feet change contact, which is what the trust logic is about),
recorded once for both tests. It restarts the estimator once the recorder takes its inputs
(walk_demo --restart-estimator), so the bag holds the live filter's whole input from its
restart and the start report saying where that was.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from humanoid_common.bag_io import open_reader, read_messages
from humanoid_common.graph import load_graph
from humanoid_common.paths import config_dir, config_file
from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import stamp_to_sec
from humanoid_common.testing import next_domain_id
from state_estimator import replay
from state_estimator.parameters import resolve_parameters
from state_estimator.pipeline import EstimatorPipeline

POLICIES = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies"
POLICY = next((p for p in (POLICIES / "walk/policy.pt", POLICIES / "in_training/policy.pt") if p.is_file()), None)
REPLAYED = ("imu/data", "joint_states", "gait_phase")
# The live filter started with the simulator, the bag when the recorder had discovered the
# graph, and the replayed filter starts from its initial covariance at the first IMU sample
# it takes: the bag's first, or a later one when the replay's first messages arrive before
# the estimator has matched the player (bag_play saw the match from its side only; seen: the
# first 0.23 s lost). Where it starts matters: the bag starts about when the robot leaves the
# harness, and a filter started then converges slowly. In five runs on 2026-12-20 (one idle,
# four beside two busy loops) the replays started at the bag's first sample were 1e-2 /
# 7e-4 / 7e-5 / 3e-6 m/s off the recording 0.5 / 1 / 1.5 / 2 s later, the one started 20 ms
# later 5e-2 / 7e-2 / 4e-3 / 2e-4 (its bag, replayed offline from its first sample, matched
# within 6e-5); a CI run on 2026-12-20 failed at 0.067 m/s, 1 s after its replay's start.
# So bag_play waits REPLAY_DELAY after the match before it plays (its --delay), and
# the comparison starts SETTLE_S after the replayed filter's first sample.
# After that the replay is the run: each IMU sample is filtered with the joint sample and
# the gait phase of its stamp, whichever order they arrive in (inputs.ImuJointPairing, the
# node's subscription order). Before the pairing waited on the wall clock, a replayed /clock
# served between an IMU sample and its joint sample released the IMU sample with the
# previous joint sample (0.013 m/s in one run of six, traced offline). The wait itself was
# the next such mechanism: joint_wait (5 ms of wall time by default, for hardware latency)
# is exceeded on a loaded machine, live or in the replay, and the IMU sample then goes with
# the previous joint sample (a CI run on 2026-12-19 failed at 0.0224 m/s). The simulator
# publishes both samples of every period, so the recording and the replay here wait up to
# JOINT_WAIT for it: the pairing is then the stamp's, however the processes are scheduled.
# The bag's log time is the recorder's receive time on /clock, and the recorder is not in the
# lockstep chain: starved, it logs samples late and several at once (up to 0.09 s behind
# their stamps in those five bags). The replayed estimator's clock is that log time, so its
# watchdog (imu_timeout) and its staleness check (max_stamp_age) would judge the recorder's
# lag, not the sensors': the replay relaxes the first and turns the second off. The filter
# itself integrates header stamps.
# Velocities are compared as they are, positions as displacements from the first compared
# sample (x, y are unobservable, so an early difference would stay).
SETTLE_S = 2.0  # s of bag time after the replayed filter's first sample
REPLAY_DELAY = 2.0  # s of wall time between bag_play's match and its first message
REPLAY_IMU_TIMEOUT = 0.5  # s, see above
JOINT_WAIT = 0.1  # s of wall time, recording and replay (see above)
POSITION_TOLERANCE = 0.004  # m
VELOCITY_TOLERANCE = 0.02  # m/s


def _odom_rows(messages: list[Odometry]) -> dict[float, np.ndarray]:
    """Odometry by header stamp (rounded to the microsecond): [x, y, z, vx, vy, vz]."""
    rows = {}
    for m in messages:
        p, v = m.pose.pose.position, m.twist.twist.linear
        rows[round(stamp_to_sec(m.header.stamp), 6)] = np.array([p.x, p.y, p.z, v.x, v.y, v.z])
    return rows


def _recorded_odometry(bag: Path) -> list[Odometry]:
    reader = open_reader(bag)
    try:
        return [deserialize_message(data, Odometry) for _, _, data in read_messages(reader, ["/odom"])]
    finally:
        reader.close()


def _estimator_entry():  # type: ignore[no-untyped-def]
    return next(n for n in load_graph(config_dir() / "graph_demo.yaml").nodes if n.name == "state_estimator")


def _graph_overrides() -> list[str]:
    """The demo graph's estimator parameters and the recording's joint_wait, as -p NAME=VALUE."""
    return [*(f"{k}={v}" for k, v in _estimator_entry().parameters.items()), f"joint_wait={JOINT_WAIT}"]


@dataclass(frozen=True)
class RecordedRun:
    bag: Path
    odom: dict[float, np.ndarray]


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> RecordedRun:
    from humanoid_common import walk_demo

    out = tmp_path_factory.mktemp("bag_replay") / "run"
    args = walk_demo.parse_args(["--out", str(out), "--segments", "1:0,3:0.4", "--set", f"policy.policy_path={POLICY}",
                                 "--set", f"state_estimator.joint_wait={JOINT_WAIT}", "--restart-estimator"])
    outcome, _ = walk_demo.run(args, next_domain_id())
    assert outcome.code in (walk_demo.EXIT_OK, walk_demo.EXIT_FELL), outcome.summary
    recorded = _odom_rows(_recorded_odometry(out / "bag"))
    assert len(recorded) > 100, f"only {len(recorded)} odom messages in the bag"
    return RecordedRun(out / "bag", recorded)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.skipif(POLICY is None, reason="no committed policy to record a run with")
def test_offline_reestimation_reproduces_the_recorded_odometry_at_every_stamp(
        recorded_run: RecordedRun, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """From the recorded restart on, the pipeline on the bag's messages in stamp order is
    the live filter: the same odometry to 1e-6 m/s at every recorded stamp, none missing."""
    table = tmp_path / "odom.csv"
    code = replay.main([str(recorded_run.bag), "--compare", "--out", str(table),
                        *(arg for o in _graph_overrides() for arg in ("-p", o))])
    said = capsys.readouterr().out
    print(said)
    assert "(the estimator's start report in the bag)" in said, said
    assert code == 0, said
    rows = [r for r in csv.DictReader(table.open()) if r["in_bag"] == "1" and r["in_replay"] == "1"]
    assert len(rows) > 300, f"only {len(rows)} stamps compared"  # 1 s standing, 3 s walking at 100 Hz
    travelled = np.ptp(np.array([[float(r["bag_x"]), float(r["bag_y"])] for r in rows]), axis=0)
    assert np.max(travelled) > 0.03, f"the recorded run hardly moved ({travelled} m): nothing to reproduce"
    differences = [float(r["velocity_difference"]) for r in rows]
    worst = int(np.argmax(differences))
    around = "\n".join(f"{r['stamp']}: {float(r['velocity_difference']):.2e} m/s"
                        for r in rows[max(0, worst - 3):worst + 4])
    assert differences[worst] <= replay.DEFAULT_TOLERANCE, \
        f"first compared stamp {rows[0]['stamp']}; around the worst:\n{around}"


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.skipif(POLICY is None, reason="no committed policy to record a run with")
def test_replayed_sensor_bag_reproduces_the_recorded_odometry(recorded_run: RecordedRun, start_node,  # type: ignore[no-untyped-def]
                                                              probe) -> None:
    out_bag, recorded = recorded_run.bag, recorded_run.odom
    node = _estimator_entry()
    # the watchdog and the staleness check would judge the recorder's lag (see above)
    estimator = start_node(node.package, node.executable,
                           args=[*node.ros_args(use_sim_time=True), "-p", f"imu_timeout:={REPLAY_IMU_TIMEOUT}",
                                 "-p", "max_stamp_age:=0.0", "-p", f"joint_wait:={JOINT_WAIT}"])
    replayed: list[Odometry] = []
    odom = probe.node.create_subscription(Odometry, "odom", replayed.append,
                                          QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT))
    # matched, not only discovered: discovery on this loaded machine can take seconds
    probe.spin_until(lambda: odom.get_publisher_count() > 0, 60.0, "the estimator's odom publisher to match")
    starts: list[float] = []
    probe.node.create_subscription(DiagnosticArray, "diagnostics", lambda m: starts.extend(replay.recorded_starts(m)),
                                   50)
    player = start_node("humanoid_common", "bag_play",
                        args=[str(out_bag), "--topics", *REPLAYED, "--wait-for-subscribers",
                              "--delay", str(REPLAY_DELAY)])
    probe.spin_until(lambda: not player.alive(), 120.0, "the replay to finish")
    assert player.stop() == 0, player.log()
    probe.spin_for(0.5)
    assert estimator.alive(), estimator.log()

    again = _odom_rows(replayed)
    assert again, f"the replayed estimator published no odom: {estimator.log()[-2000:]}"
    start = max(min(recorded), min(again)) + SETTLE_S
    expected = [t for t in recorded if t >= start]
    common = sorted(set(expected) & set(again))
    assert len(common) >= 0.95 * len(expected), (len(common), len(expected), estimator.log()[-2000:])
    # positions as displacements from the first compared sample: the offset the replayed
    # filter picked up while converging stays (x, y are unobservable), what follows must not
    first = common[0]
    diff = np.array([np.concatenate([(again[t] - again[first])[:3] - (recorded[t] - recorded[first])[:3],
                                     (again[t] - recorded[t])[3:]]) for t in common])
    travelled = np.ptp(np.array([recorded[t][:2] for t in common]), axis=0)
    worst_position = float(np.abs(diff[:, :3]).max())
    worst_velocity = float(np.abs(diff[:, 3:]).max())
    assert np.max(travelled) > 0.03, f"the recorded run hardly moved ({travelled} m): nothing to reproduce"
    worst_at = common[int(np.abs(diff[:, 3:]).max(axis=1).argmax())]
    print(f"replay: {len(common)} of {len(expected)} odom samples matched by stamp, xy span {travelled.round(3)} m, "
          f"worst position difference {worst_position:.2e} m, worst velocity difference {worst_velocity:.2e} m/s "
          f"at {worst_at:.2f} s; replayed filter's first sample {min(again):.2f} s, the bag's first odom "
          f"{min(recorded):.2f} s, compared from {start:.2f} s")
    same_start = _offline_from(out_bag, starts, again)
    print(f"replay: the offline re-estimation started where the replayed filter did ({starts[0]:.3f} s) is "
          f"{same_start.velocity:.2e} m/s and {same_start.displacement:.2e} m from the live replay at "
          f"{len(same_start.common)} stamps ({len(same_start.missing_from_replay)} missing)")
    assert worst_position < POSITION_TOLERANCE
    assert worst_velocity < VELOCITY_TOLERANCE


def _offline_from(bag: Path, starts: list[float], live_replay: dict[float, np.ndarray]) -> replay.Comparison:
    """The live replay against the offline re-estimation with the replayed node's parameters,
    started at the replayed filter's start report: what is left is the live replay's own."""
    assert starts, "the replayed estimator reported no start"
    values, contact_point = resolve_parameters(
        [config_file("state_estimator.yaml")],
        [*_graph_overrides(), f"imu_timeout={REPLAY_IMU_TIMEOUT}", "max_stamp_age=0.0"])
    robot = load_robot_config()
    offline = replay.Replay(EstimatorPipeline.from_parameters(values, contact_point, robot), robot.joint_names,
                            starts[:1]).run(replay.read_recording(bag).inputs)
    return replay.compare({round(t, 6): row for t, row in offline.items()}, live_replay, starts[0])
