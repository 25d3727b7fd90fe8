"""The footstep planner node as a separate process: outputs, frames, bad input, stale odometry."""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Pose, PoseArray, Twist
from nav_msgs.msg import Odometry
from rclpy.time import Time
from std_msgs.msg import Float32MultiArray, MultiArrayDimension

from humanoid_common import contract, wire
from humanoid_common.bag_qos import RECORD_DEPTH
from humanoid_common.ros_io import make_publisher, make_subscription, stamp_to_sec

pytestmark = pytest.mark.ros

FEET = ((0.0, -0.12, 0.0), (0.0, 0.12, 0.0))  # right, left soles, odom frame


class Harness:
    """The probe's side of the graph: inputs published at 100 Hz, outputs recorded in arrival order."""

    def __init__(self, probe: Any) -> None:
        self.probe = probe
        node = probe.node
        self.pubs = {name: make_publisher(node, name) for name in ("cmd_vel", "odom", "feet", "height_map")}
        self.received: list[tuple[str, Any]] = []
        # Deeper than the contract's keep-last-1: this records what the node published, and a
        # probe served late would otherwise keep only the newest of two ticks (a CI run lost a
        # tick's desired_steps that way while its gait_phase came through).
        for name in ("desired_steps", "gait_phase", "planner/markers", "diagnostics"):
            make_subscription(node, name, lambda msg, n=name: self.received.append((n, msg)), depth=RECORD_DEPTH)
        self.odom_on = True
        self.feet_poses = 2
        node.create_timer(0.01, self.publish_state)

    def publish_state(self) -> None:
        if self.odom_on:
            self.publish_odom()
        self.publish_feet()

    def publish_odom(self) -> None:
        odom = Odometry()
        odom.header.stamp = self.probe.node.get_clock().now().to_msg()  # the planner judges age by stamp
        odom.header.frame_id, odom.child_frame_id = contract.FRAME_ODOM, contract.FRAME_BASE
        odom.pose.pose.position.z = 0.62
        odom.pose.pose.orientation.w = 1.0
        self.pubs["odom"].publish(odom)

    def publish_feet(self) -> None:
        feet = PoseArray()
        feet.header.stamp = self.probe.node.get_clock().now().to_msg()
        feet.header.frame_id = contract.FRAME_ODOM
        for k in range(self.feet_poses):
            p = Pose()
            p.position.x, p.position.y, p.position.z = FEET[k % 2]
            p.orientation.w = 1.0
            feet.poses.append(p)
        self.pubs["feet"].publish(feet)

    def connect(self) -> None:
        for name in ("cmd_vel", "odom", "feet"):
            self.probe.wait_for_subscribers(name)
        for name in ("desired_steps", "gait_phase", "planner/markers"):
            self.probe.wait_for_publishers(name)

    def first(self, name: str) -> Any:
        return next((m for n, m in self.received if n == name), None)

    def latest(self, name: str) -> Any:
        return next((m for n, m in reversed(self.received) if n == name), None)

    def count(self, name: str) -> int:
        return sum(1 for n, _ in self.received if n == name)

    def wait_for(self, name: str, timeout: float = 10.0, count: int = 1) -> Any:
        start = self.count(name)
        self.probe.spin_until(lambda: self.count(name) >= start + count, timeout, f"{count} message(s) on {name}")
        return self.latest(name)

    def command_arrow(self) -> np.ndarray:
        """The command the planner uses, read off its "command" marker (m/s)."""
        marks = self.latest("planner/markers")
        arrow = next(m for m in marks.markers if m.ns == "command")
        return np.array([arrow.points[1].x - arrow.points[0].x, arrow.points[1].y - arrow.points[0].y])

    def send_cmd(self, vx: float, vy: float = 0.0) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y = vx, vy
        self.pubs["cmd_vel"].publish(msg)

    def send_cmd_until(self, vx: float, vy: float, condition: Any, what: str, timeout: float = 5.0) -> None:
        """Publish the command at every spin (cmd_vel keeps only the newest message) until condition()."""
        self.probe.spin_until(lambda: (self.send_cmd(vx, vy), condition())[1], timeout, what)

    def diagnostics_with(self, text: str) -> list[DiagnosticStatus]:
        return [s for n, m in self.received if n == "diagnostics" for s in m.status if text in s.message]


@pytest.fixture
def harness(probe: Any) -> Harness:
    return Harness(probe)


def test_publishes_steps_phase_and_markers_in_the_odom_frame_and_rejects_bad_commands(
    start_node: Any, harness: Harness
) -> None:
    node = start_node("lip_footstep_planner", "footstep_planner")
    harness.connect()
    steps = harness.wait_for("desired_steps")
    assert steps.header.frame_id == contract.FRAME_ODOM and len(steps.poses) == 2
    phase = harness.wait_for("gait_phase")
    assert phase.layout.dim[0].label == contract.GAIT_PHASE_LABEL
    fields = contract.decode_gait_phase(phase.data, phase.layout.dim[0].label)
    assert fields["step_duration"] == pytest.approx(0.35) and 0.0 <= fields["phase"] < 1.0
    assert fields["right_stance"] + fields["left_stance"] == 1.0
    marks = harness.wait_for("planner/markers")
    assert {m.ns for m in marks.markers} == {"steps", "icp", "command"}
    assert all(m.header.frame_id == contract.FRAME_ODOM for m in marks.markers)
    # the first stance target is the foot where it stood; the swing target is on the swing side
    swing = int(fields["swing_foot"])
    steps = harness.latest("desired_steps")
    stance_pose = steps.poses[1 - swing].position
    np.testing.assert_allclose([stance_pose.x, stance_pose.y], FEET[1 - swing][:2], atol=1e-9)
    assert (steps.poses[swing].position.y > 0.0) == (swing == 1)
    # a valid command is used (clamped to max_speed), NaN and absurd ones are rejected
    harness.send_cmd_until(3.0, 0.0, lambda: np.allclose(harness.command_arrow(), [2.0, 0.0]),
                           "the clamped command on the markers")
    for bad, reason in ((math.nan, "non-finite"), (1e6, "absurd")):
        harness.send_cmd_until(bad, 0.0, lambda r=reason: f"cmd_vel rejected: {r}" in node.log(),
                               f"a {reason} cmd_vel rejection")
    harness.send_cmd(math.inf)
    harness.probe.spin_until(lambda: len(harness.diagnostics_with("cmd_vel rejected")) >= 2, 5.0,
                             "cmd_vel rejections on diagnostics")
    harness.wait_for("planner/markers")  # 10 Hz: well inside the 0.5 s command timeout
    assert np.allclose(harness.command_arrow(), [2.0, 0.0]) and node.alive()


def test_no_command_for_half_a_second_decays_to_zero(start_node: Any, harness: Harness) -> None:
    start_node("lip_footstep_planner", "footstep_planner")
    harness.connect()
    harness.wait_for("planner/markers")
    harness.send_cmd_until(0.0, 1.0, lambda: np.allclose(harness.command_arrow(), [0.0, 1.0]), "the command")
    last = time.monotonic()
    harness.probe.spin_until(lambda: not np.allclose(harness.command_arrow(), [0.0, 1.0]), 3.0, "the decay")
    started = time.monotonic() - last
    harness.probe.spin_until(lambda: np.allclose(harness.command_arrow(), 0.0), 3.0, "a zero command")
    stopped = time.monotonic() - last
    assert started >= 0.45, started  # held for the 0.5 s timeout (less the delivery latency)
    assert 0.7 <= stopped < 2.0, stopped  # then 1 m/s at 4 m/s^2: 0.25 s more


def test_stale_odom_stops_the_steps_and_reports_it(start_node: Any, harness: Harness) -> None:
    node = start_node("lip_footstep_planner", "footstep_planner")
    harness.connect()
    harness.wait_for("desired_steps")
    harness.odom_on = False
    harness.probe.spin_until(lambda: bool(harness.diagnostics_with("stale")), 5.0, "a stale-odom diagnostic")
    status = harness.diagnostics_with("stale")[0]
    assert status.level == DiagnosticStatus.ERROR and "odom" in status.message
    harness.feet_poses = 3  # malformed feet from now on: rejected, so the good ones go stale too
    harness.probe.spin_for(0.3)  # steps already in flight arrive; the last good feet age past 0.2 s
    before = harness.count("desired_steps")
    harness.odom_on = True
    harness.probe.spin_until(lambda: "feet rejected" in node.log(), 5.0, "a rejected feet message")
    harness.probe.spin_for(0.3)
    assert harness.count("desired_steps") == before and node.alive()
    # with good inputs back it walks again, the gait clock restarted
    harness.feet_poses = 2
    harness.wait_for("desired_steps")
    harness.probe.spin_until(lambda: len(harness.diagnostics_with("walking")) >= 2, 5.0, "walking again")


def gap_map() -> Float32MultiArray:
    """1 m x 1 m at 2 cm around the robot, NaN (a gap) everywhere except a strip at x <= -0.2."""
    res, x0, y0, nx, ny = 0.02, -0.5, -0.5, 51, 51
    heights = np.full((ny, nx), np.nan, dtype=np.float32)
    heights[:, :16] = 0.05  # x <= -0.2 m
    msg = Float32MultiArray(data=heights.ravel().tolist())
    msg.layout.dim = [
        MultiArrayDimension(label=contract.encode_height_map_label("y", y0, res), size=ny, stride=ny * nx),
        MultiArrayDimension(label=contract.encode_height_map_label("x", x0, res), size=nx, stride=nx),
    ]
    return msg


def test_odom_trigger_publishes_phase_after_steps_and_uses_the_height_map(start_node: Any, harness: Harness) -> None:
    harness.pubs["height_map"].publish(gap_map())  # latched: the node gets it when it joins
    start_node("lip_footstep_planner", "footstep_planner",
               ros_args=["-p", "trigger:=odom", "-p", "max_terrain_shift:=0.6"])
    harness.connect()
    harness.probe.wait_for_subscribers("height_map")
    harness.probe.spin_until(lambda: bool(harness.diagnostics_with("height map received")), 10.0, "the height map")
    harness.wait_for("gait_phase", count=3)
    harness.probe.spin_for(0.2)  # the desired_steps of the last tick, if it came second
    # each gait_phase has the desired_steps of its tick (same stamp). Not checked by arrival
    # order: the probe's executor serves its two subscriptions in either order (a CI run saw
    # a tick's gait_phase before its desired_steps).
    step_stamps = [stamp_to_sec(msg.header.stamp) for name, msg in harness.received if name == "desired_steps"]
    gait_stamps = [contract.decode_gait_phase(msg.data)["stamp"] for name, msg in harness.received
                   if name == "gait_phase"]
    paired = [g for g in gait_stamps if g <= max(step_stamps) + 1e-6]  # a tick still in flight is left out
    assert len(paired) >= 2, (gait_stamps, step_stamps)
    unmatched = [g for g in paired if min(abs(g - s) for s in step_stamps) >= 1e-6]
    assert not unmatched, f"gait_phase stamps without desired_steps of the same stamp: {unmatched}"
    # every swing target lands on the flat strip (x <= -0.2 less the footprint) at its height
    steps = harness.latest("desired_steps")
    swing = int(contract.decode_gait_phase(harness.latest("gait_phase").data)["swing_foot"])
    target = steps.poses[swing].position
    assert target.x <= -0.2 - 0.08 + 1e-6 and target.z == pytest.approx(0.05)


def test_a_bad_parameter_stops_the_node_at_start_up(start_node: Any) -> None:
    node = start_node("lip_footstep_planner", "footstep_planner", ros_args=["-p", "trigger:=sometimes"])
    node.proc.wait(timeout=20.0)
    assert node.proc.returncode != 0 and "trigger 'sometimes'" in node.log()


def test_a_bad_speed_feedback_parameter_stops_the_node_at_start_up(start_node: Any) -> None:
    node = start_node("lip_footstep_planner", "footstep_planner", ros_args=["-p", "speed_integral_gain:=-0.5"])
    node.proc.wait(timeout=20.0)
    assert node.proc.returncode != 0 and "speed_integral_gain must be finite and >= 0" in node.log()


@pytest.mark.parametrize(("gain", "correction"), [(0.0, 0.0), (10.0, 0.7)])
def test_the_configured_speed_feedback_lengthens_b_x_by_the_correction(start_node: Any, harness: Harness,
                                                                      gain: float, correction: float) -> None:
    """The node plans with config/lip_footstep_planner.yaml's feedback: a robot standing still
    under a 1 m/s command winds the correction up to its 0.7 m/s clamp (gain raised, no
    settling time, so it gets there within 0.15 s), and eq. 9's b_x, read off the markers as
    final ICP minus swing target along the heading, is (1 + c) T_s / (e^(omega T_s) - 1)."""
    from humanoid_common.paths import config_file

    start_node("lip_footstep_planner", "footstep_planner",
               ros_args=["--params-file", str(config_file("lip_footstep_planner.yaml")),
                         "-p", f"speed_integral_gain:={gain}", "-p", "speed_settle_time:=0.0"])
    harness.connect()
    harness.send_cmd_until(1.0, 0.0, lambda: harness.latest("planner/markers") is not None
                           and np.allclose(harness.command_arrow(), [1.0, 0.0]), "the 1 m/s command in use")
    offsets: list[float] = []

    def sample() -> bool:
        harness.send_cmd(1.0)
        marks = harness.latest("planner/markers").markers
        swing = next(m for m in marks if m.ns == "steps" and m.color.a == 1.0)
        icp = next(m for m in marks if m.ns == "icp")
        offsets.append(icp.pose.position.x - swing.pose.position.x)
        return len(offsets) >= 200

    wound_up = time.monotonic() + 1.0  # the feedback winding up, the command kept coming
    harness.send_cmd_until(1.0, 0.0, lambda: time.monotonic() > wound_up, "1 s of the command", timeout=10.0)
    harness.probe.spin_until(sample, 10.0, "200 marker samples")
    # z_0 = odom z 0.62 + the CoM offset's -0.0303 above the support foot at z 0
    omega = math.sqrt(9.81 / (0.62 - 0.0303))
    expected = (1.0 + correction) * 0.35 / (math.exp(omega * 0.35) - 1.0)
    assert np.median(offsets[-100:]) == pytest.approx(expected, abs=1e-3)


def test_an_oversized_height_map_is_refused_before_any_work(start_node: Any, harness: Harness) -> None:
    harness.pubs["height_map"].publish(gap_map())  # 51 x 51 = 2601 cells, latched
    node = start_node("lip_footstep_planner", "footstep_planner",
                      ros_args=["-p", "trigger:=odom", "-p", "max_height_map_cells:=1000"])
    harness.connect()
    harness.probe.wait_for_subscribers("height_map")
    harness.probe.spin_until(lambda: "2601 cells" in node.log(), 15.0, "the refusal in the log")
    assert "max_height_map_cells is 1000" in node.log()
    harness.wait_for("gait_phase", count=3)  # it plans on, on flat ground
    assert not harness.diagnostics_with("height map received")


def test_an_odom_stamped_ahead_of_the_clock_is_refused_and_never_planned_at(start_node: Any,
                                                                              harness: Harness) -> None:
    start_node("lip_footstep_planner", "footstep_planner", ros_args=["-p", "trigger:=odom"])
    harness.connect()
    harness.wait_for("gait_phase", count=3)
    clock = harness.probe.node.get_clock()
    future = Odometry()
    future.header.stamp = Time(nanoseconds=clock.now().nanoseconds + 300_000_000).to_msg()  # 0.3 s ahead
    future.header.frame_id, future.child_frame_id = contract.FRAME_ODOM, contract.FRAME_BASE
    future.pose.pose.position.z, future.pose.pose.orientation.w = 0.62, 1.0
    harness.pubs["odom"].publish(future)
    harness.probe.spin_until(lambda: bool(harness.diagnostics_with("odom rejected: stamped")), 5.0,
                             "the refusal on diagnostics")
    harness.wait_for("gait_phase", count=3)  # the true odometry goes on
    latest = clock.now().nanoseconds * 1e-9
    stamps = [contract.decode_gait_phase(m.data)["stamp"] for n, m in harness.received if n == "gait_phase"]
    assert max(stamps) <= latest, "a tick was planned at the future odom's stamp"


def test_the_reported_counts_match_the_messages_published_between_two_reports(start_node: Any,
                                                                              harness: Harness) -> None:
    """The 1 Hz `published/<topic>` counts are the node's, with the stamp of the last message
    each covers: between two reports the probe (reliable, deep) received exactly the
    difference, counted by stamp. Two reports rather than one, because what the node
    published before the probe's subscription matched never reached the probe."""
    from humanoid_common.publish_counts import REPORT_MESSAGE, parse_published

    node = start_node("lip_footstep_planner", "footstep_planner")
    harness.connect()
    harness.wait_for("desired_steps")

    def reports() -> list[dict[str, Any]]:
        return [parse_published({kv.key: kv.value for kv in s.values})
                for s in harness.diagnostics_with(REPORT_MESSAGE)]

    def walking_reports() -> list[dict[str, Any]]:  # reports after the first message reached the probe
        if harness.first("gait_phase") is None:  # published after desired_steps: may not be here yet
            return []
        first = {t: stamp_ns(harness.first(t)) for t in ("desired_steps", "gait_phase")}
        return [r for r in reports() if all(r[t].last_stamp_ns >= first[t] for t in first)]

    harness.probe.spin_until(lambda: len(walking_reports()) >= 3, 10.0, "three count reports while planning")
    first, last = walking_reports()[0], walking_reports()[-1]
    for topic in ("desired_steps", "gait_phase"):
        stamps = [stamp_ns(m) for n, m in harness.received if n == topic]
        between = [s for s in stamps if first[topic].last_stamp_ns < s <= last[topic].last_stamp_ns]
        assert last[topic].count - first[topic].count >= 150  # 100 Hz over two reports or more
        assert len(between) == last[topic].count - first[topic].count, topic
    assert node.stop() == 0
    counts = re.search(r"published in all: desired_steps (\d+), gait_phase (\d+)", node.log_path.read_text())
    assert counts is not None, node.log_path.read_text()
    assert int(counts.group(1)) >= last["desired_steps"].count and int(counts.group(2)) >= last["gait_phase"].count


def stamp_ns(msg: Any) -> int:
    """A message's stamp (ns): its header's, or the gait phase's `stamp` field."""
    if hasattr(msg, "header"):
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    seconds = contract.decode_gait_phase(msg.data, msg.layout.dim[0].label)["stamp"]
    sec, nanosec = wire.stamp_fields(seconds)
    return sec * 1_000_000_000 + nanosec
