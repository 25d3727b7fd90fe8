"""Offline re-estimation of a recorded run: the estimator's pipeline on a bag's messages.

    state_estimator_replay BAG [--out CSV] [--compare] [--tolerance M/S] [--start STAMP]
                           [--params-file FILE ...] [-p NAME=VALUE ...]

Reads imu/data, joint_states and gait_phase from BAG (humanoid_common.bag_io: no ROS graph,
no node) and feeds them through pipeline.EstimatorPipeline in stamp order (gait phase, then
joint sample, then IMU sample at one stamp: the node's take order), with the node's
parameters (config/state_estimator.yaml, then --params-file, then -p) and each sample's
stamp as the pipeline's clock. The filter starts where the recorded one did: at the stamp
of the estimator's start report in the bag's diagnostics (pipeline.START_KEY), restarting
at each later one (an estimator/reset, an IMU timeout), or at --start, or, when the bag
holds no start report (the recorded filter started before the bag), at its first IMU
sample. Then compares the estimates with the bag's recorded odom by stamp: the worst
velocity difference (m/s), the worst displacement difference (from the first common stamp)
and the stamps missing on either side; --out writes one CSV row per stamp.

Exit status: 0; 1 with --compare when the worst velocity difference exceeds --tolerance,
no stamp is in common or recorded odom stamps are missing from the replay; 2 for bad
arguments, parameters or bag.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from humanoid_common import wire
from humanoid_common.bag_io import BagError, open_reader, read_messages
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from humanoid_common.wire import stamp_to_sec
from state_estimator.parameters import resolve_parameters
from state_estimator.pipeline import START_KEY, EstimatorPipeline
from state_estimator.samples import gait_phase_fields, imu_sample, joint_sample

# topic: (message type, rank among samples of one stamp: the node takes gait phases and
# joint samples queued with an IMU sample before the IMU sample)
INPUTS: dict[str, tuple[str, int]] = {
    "/gait_phase": ("std_msgs/msg/Float64MultiArray", 0),
    "/joint_states": ("sensor_msgs/msg/JointState", 1),
    "/imu/data": ("sensor_msgs/msg/Imu", 2),
}
ODOM = ("/odom", "nav_msgs/msg/Odometry")
DIAGNOSTICS = ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
DEFAULT_TOLERANCE = 1e-6  # m/s
STAMP_TOLERANCE = 1e-9  # s: a start report's stamp and its IMU sample's, as floats
LISTED = 10  # missing stamps printed at most (the CSV has them all)


@dataclass(frozen=True)
class BagInput:
    """One estimator input from the bag, with the stamp it is ordered by."""

    stamp: float
    rank: int
    topic: str
    message: Any


@dataclass
class Recording:
    """What the replay needs from a bag."""

    inputs: list[BagInput]
    odom: dict[float, np.ndarray]  # stamp: [x, y, z, vx, vy, vz]
    starts: list[float]  # stamps of the estimator's recorded start reports
    undecodable: int = 0


@dataclass(frozen=True)
class Comparison:
    """The replayed odometry against the recorded one, from the filter's start."""

    common: list[float]
    missing_from_replay: list[float]
    missing_from_bag: list[float]
    velocity: float  # m/s, worst |difference| of any component
    velocity_at: float | None
    displacement: float  # m, worst difference of the displacement from the first common stamp
    displacement_at: float | None
    position: float  # m, worst |difference| of any position component


def odom_row(msg: Any) -> np.ndarray:
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    return np.array([p.x, p.y, p.z, v.x, v.y, v.z], dtype=float)


def stamp_of(msg: Any) -> float:
    return stamp_to_sec(msg.header.stamp)


def input_stamp(topic: str, msg: Any, log_time: float) -> float:
    """The stamp a sample is filtered at: the header's, the gait phase's own field; a gait
    phase that cannot be read goes in at its log time (the pipeline refuses it there)."""
    if topic != "/gait_phase":
        return stamp_of(msg)
    try:
        return gait_phase_fields(msg)["stamp"]
    except ValueError:
        return log_time


def recorded_starts(msg: Any) -> Iterator[float]:
    for status in msg.status:
        for kv in status.values:
            if kv.key == START_KEY:
                yield float(kv.value)


def read_recording(bag: Path) -> Recording:
    """Inputs in stamp order, recorded odom and start reports; BagError when unreadable."""
    reader = open_reader(bag)
    rec = Recording([], {}, [])
    try:
        topics = [*INPUTS, ODOM[0], DIAGNOSTICS[0]]
        for topic, log_ns, data in read_messages(reader, topics):
            msgtype = INPUTS[topic][0] if topic in INPUTS else ODOM[1] if topic == ODOM[0] else DIAGNOSTICS[1]
            try:
                msg = wire.decode(data, msgtype)
            except wire.MalformedMessageError:
                rec.undecodable += 1  # the node's reader skips these too
                continue
            if topic == ODOM[0]:
                rec.odom[stamp_of(msg)] = odom_row(msg)
            elif topic == DIAGNOSTICS[0]:
                rec.starts += recorded_starts(msg)
            else:
                rec.inputs.append(BagInput(input_stamp(topic, msg, log_ns * 1e-9), INPUTS[topic][1], topic, msg))
    finally:
        reader.close()
    rec.inputs.sort(key=lambda item: (item.stamp, item.rank))  # stable: arrival order within a stamp
    rec.starts.sort()
    return rec


class Replay:
    """Feeds a recording's inputs through a pipeline, restarting it at the start stamps."""

    def __init__(self, pipeline: EstimatorPipeline, joint_names: tuple[str, ...], starts: list[float]) -> None:
        self.pipeline = pipeline
        self._index_of = {name: i for i, name in enumerate(joint_names)}
        self._starts = list(starts)
        self.odom: dict[float, np.ndarray] = {}
        self.imu_samples = 0

    def run(self, inputs: list[BagInput]) -> dict[float, np.ndarray]:
        first = self._starts[0] if self._starts else -np.inf
        for item in inputs:
            if item.topic == "/imu/data":
                if item.stamp < first:
                    continue  # before the recorded filter started: it never took these
                self._restart_if_due(item.stamp)
                self._take_imu(item)
            elif item.topic == "/joint_states":
                self._take_joints(item)
            else:
                self._take_gait_phase(item)
        return self.odom

    def _restart_if_due(self, stamp: float) -> None:
        """A recorded (re)start at or before this IMU sample: restart here, as the live filter did."""
        restart = False
        while self._starts and self._starts[0] <= stamp:
            self._starts.pop(0)
            restart = True
        if restart:
            self.pipeline.reset()

    def _take_imu(self, item: BagInput) -> None:
        self.imu_samples += 1
        self._collect(self.pipeline.on_imu(imu_sample(item.message), item.stamp))
        # in stamp order the joint sample of this stamp came first: a sample still held has
        # none in the bag, and the live node's wait ended without it too
        self._collect(self.pipeline.release_held(item.stamp))

    def _take_joints(self, item: BagInput) -> None:
        try:
            sample = joint_sample(item.message, self._index_of)
        except ValueError as err:
            self.pipeline.refuse("joint_states", "bad_joints", str(err))
            return
        self._collect(self.pipeline.on_joints(sample, item.stamp))

    def _take_gait_phase(self, item: BagInput) -> None:
        try:
            fields = gait_phase_fields(item.message)
        except ValueError as err:
            self.pipeline.refuse("gait_phase", "bad_layout", str(err))
            return
        self.pipeline.on_gait_phase(fields)

    def _collect(self, out: Any) -> None:
        for published in out.published:
            est = published.estimate
            self.odom[published.imu.stamp] = np.concatenate((est.position, est.velocity))


def compare(replayed: dict[float, np.ndarray], recorded: dict[float, np.ndarray], since: float) -> Comparison:
    """Velocity and displacement differences over the stamps both have, from `since`."""
    expected = {t for t in recorded if t >= since}
    common = sorted(expected & set(replayed))
    missing_from_replay = sorted(expected - set(replayed))
    missing_from_bag = sorted(set(replayed) - set(recorded))
    if not common:
        return Comparison(common, missing_from_replay, missing_from_bag, np.inf, None, np.inf, None, np.inf)
    again = np.array([replayed[t] for t in common])
    before = np.array([recorded[t] for t in common])
    velocity = np.abs(again[:, 3:] - before[:, 3:]).max(axis=1)
    displacement = np.abs((again[:, :3] - again[0, :3]) - (before[:, :3] - before[0, :3])).max(axis=1)
    return Comparison(common, missing_from_replay, missing_from_bag, float(velocity.max()),
                      common[int(velocity.argmax())], float(displacement.max()), common[int(displacement.argmax())],
                      float(np.abs(again[:, :3] - before[:, :3]).max()))


def write_csv(path: Path, replayed: dict[float, np.ndarray], recorded: dict[float, np.ndarray]) -> None:
    """One row per stamp of either side: both rows of odometry and their differences."""
    axes = ("x", "y", "z", "vx", "vy", "vz")
    with path.open("w", newline="", encoding="utf-8") as handle:
        out = csv.writer(handle)
        out.writerow(["stamp", "in_replay", "in_bag", *(f"replay_{a}" for a in axes), *(f"bag_{a}" for a in axes),
                      "velocity_difference"])
        for t in sorted(set(replayed) | set(recorded)):
            again, before = replayed.get(t), recorded.get(t)
            both = again is not None and before is not None
            out.writerow([repr(t), int(again is not None), int(before is not None),
                          *(again.tolist() if again is not None else [""] * 6),
                          *(before.tolist() if before is not None else [""] * 6),
                          repr(float(np.abs(again[3:] - before[3:]).max())) if both else ""])


def listed(stamps: list[float]) -> str:
    shown = ", ".join(f"{t:.3f}" for t in stamps[:LISTED])
    return f"{len(stamps)}" + (f" ({shown}{', ...' if len(stamps) > LISTED else ''})" if stamps else "")


def start_stamps(rec: Recording, start: float | None) -> tuple[list[float], str]:
    """Where the replayed filter (re)starts, and why there."""
    if start is not None:
        return [start, *(t for t in rec.starts if t > start)], "--start"
    first = next((i.stamp for i in rec.inputs if i.topic == "/imu/data"), None)
    if usable := starts_in_bag(rec.starts, first):
        return usable, "the estimator's start report in the bag"
    why = ("the bag's first IMU sample: the bag holds no start report, so the recorded filter started before "
           "the bag and the replayed one converges to it from its initial covariance")
    return ([] if first is None else [first]), why


def starts_in_bag(starts: list[float], first_imu: float | None) -> list[float]:
    """The start reports whose filter's first IMU sample the bag holds: a report stamped
    before the bag's first IMU sample (a recorder that got the estimator's earlier reports,
    diagnostics being kept for late joiners, but not its first samples) names a filter the
    bag cannot replay from its start."""
    if first_imu is None:
        return []
    return [t for t in starts if t >= first_imu - STAMP_TOLERANCE]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="state_estimator_replay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", type=Path, help="rosbag2 directory (MCAP or sqlite3)")
    p.add_argument("--out", type=Path, default=None, help="CSV of the replayed and recorded odometry per stamp")
    p.add_argument("--compare", action="store_true", help="exit 1 when the replay does not reproduce the odom")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, help="m/s (default %(default)g)")
    p.add_argument("--start", type=float, default=None, help="IMU stamp (s) to start the filter at")
    p.add_argument("--params-file", type=Path, action="append", default=[],
                   help="parameter file after config/state_estimator.yaml")
    p.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                   help="a node parameter, last")
    args = p.parse_args(argv)
    if not args.tolerance >= 0.0:
        p.error(f"--tolerance must be >= 0, got {args.tolerance}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        values, contact_point = resolve_parameters([config_file("state_estimator.yaml"), *args.params_file],
                                                   args.overrides)
        robot = load_robot_config()
        pipeline = EstimatorPipeline.from_parameters(values, contact_point, robot)
        rec = read_recording(args.bag)
    except (ValueError, OSError, BagError) as err:
        print(f"state_estimator_replay: error: {err}", file=sys.stderr)
        return 2
    starts, why = start_stamps(rec, args.start)
    if not starts:
        print(f"state_estimator_replay: error: no imu/data in {args.bag}", file=sys.stderr)
        return 2
    replay = Replay(pipeline, robot.joint_names, starts)
    replayed = replay.run(rec.inputs)
    result = compare(replayed, rec.odom, starts[0])
    if args.out is not None:
        write_csv(args.out, replayed, rec.odom)
    skipped = [t for t in rec.starts if t < starts[0]] if args.start is None else []
    if skipped:
        shown = ", ".join(f"{t:.6f}" for t in skipped)
        print(f"state_estimator_replay: start report(s) at {shown} s skipped: before the bag's first IMU "
              f"sample, so the bag holds none of that filter's first samples")
    print(f"state_estimator_replay: {args.bag}: filter started at {starts[0]:.6f} s ({why}), "
          f"{len(starts) - 1} restart(s) after; {replay.imu_samples} IMU samples filtered, "
          f"rejected {pipeline.rejects.counts or 'none'}, undecodable messages {rec.undecodable}")
    print(f"state_estimator_replay: odom: {len(replayed)} replayed, "
          f"{sum(t >= starts[0] for t in rec.odom)} recorded from the start, {len(result.common)} in common; "
          f"missing from the replay {listed(result.missing_from_replay)}; "
          f"missing from the bag {listed(result.missing_from_bag)}")
    if result.common:
        print(f"state_estimator_replay: worst velocity difference {result.velocity:.3e} m/s at "
              f"{result.velocity_at:.3f} s, worst displacement difference {result.displacement:.3e} m at "
              f"{result.displacement_at:.3f} s (position {result.position:.3e} m)")
    if not args.compare:
        return 0
    ok = bool(result.common) and not result.missing_from_replay and result.velocity <= args.tolerance
    print(f"state_estimator_replay: {'reproduced' if ok else 'NOT reproduced'} within {args.tolerance:g} m/s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
