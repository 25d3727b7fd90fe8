"""Fault injection on a walking robot: the lockstep graph (config/graph_demo.yaml, separate
processes) walks the committed policy at 0.5 m/s while a stranger on the same graph sends
one bad message of each kind, a second apart in simulated time; then the planner dies.

Asserted: the robot walks through every injected message without a fall or a damping
trip, each node says in its log what it refused, nothing non-finite reaches joint_targets,
and the planner's death ends in damping with the policy naming the dead input and that no
node publishes it any more. Lockstep, so the machine's speed does not change what
happens; the input-age and stamp checks judge simulated time. docs/safety.md lists each
row with this test.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from humanoid_common import contract, ros_io
from humanoid_common.demo_monitor import DemoMonitor, fall_reason
from humanoid_common.graph import load_graph
from humanoid_common.paths import config_dir
from humanoid_common.robot import load_robot_config
from humanoid_common.testing import NodeProcess, next_domain_id
from humanoid_common.walk_demo import wait_for_graph

WALK_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"
WALK_SPEED = 0.5  # m/s
SETTLE = 2.0  # s of sim time walking before the first fault (the gait is under way)
FAULT_SPACING = 1.0  # s of sim time between faults
# and of wall time at least: each node says a kind of refusal at most once a second of wall
# time, and two faults may be refused as the same kind (a fallen and a racing odom)
WALL_SPACING = 1.2  # s
AFTER_LAST = 2.0  # s of sim time walking after the last fault
TIMEOUT = 120.0  # wall s for any one wait
DELIVERY_ATTEMPTS = 5  # injections of one fault at most (see _deliver)
TILT = math.radians(60.0)


def _stamp(t: float) -> Time:
    return Time(sec=int(t), nanosec=round((t - int(t)) * 1e9) % 1_000_000_000)


@dataclass
class Fault:
    """One injected message: what it is, how to build it at sim time t, where it goes, and
    the line the receiving node must log."""

    name: str
    topic: str
    build: Callable[[float, DemoMonitor], object]
    node: str
    says: str


def _future_joint_states(t: float, mon: DemoMonitor) -> JointState:
    robot = load_robot_config()
    msg = JointState(name=list(robot.joint_names), position=[float(q) for q in robot.q_ref],
                     velocity=[0.0] * len(robot.joint_names))
    msg.header.stamp = _stamp(t + 0.3)
    return msg


def _tilted_imu(t: float, mon: DemoMonitor) -> Imu:
    msg = Imu()
    msg.header.stamp, msg.header.frame_id = _stamp(t + 0.001), contract.FRAME_BASE
    msg.orientation.w, msg.orientation.x = math.cos(TILT / 2), math.sin(TILT / 2)
    msg.linear_acceleration.z = 9.81
    return msg


def _fallen_odom(t: float, mon: DemoMonitor) -> Odometry:
    msg = Odometry(child_frame_id=contract.FRAME_BASE)
    msg.header.stamp, msg.header.frame_id = _stamp(t), contract.FRAME_ODOM
    x, y = mon.rec.estimate[-1][1:3] if mon.rec.estimate else (0.0, 0.0)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = x, y, 0.25
    msg.pose.pose.orientation.w, msg.pose.pose.orientation.x = math.cos(TILT / 2), math.sin(TILT / 2)
    return msg


def _racing_odom(t: float, mon: DemoMonitor) -> Odometry:
    msg = _fallen_odom(t, mon)
    msg.pose.pose.position.z, msg.pose.pose.orientation.w, msg.pose.pose.orientation.x = 0.6, 1.0, 0.0
    msg.twist.twist.linear.x = 60.0
    return msg


def _nan_targets(t: float, mon: DemoMonitor) -> JointState:
    robot = load_robot_config()
    msg = JointState(name=list(robot.joint_names), position=[math.nan] * len(robot.joint_names))
    msg.header.stamp = _stamp(t)
    return msg


def _huge_command(t: float, mon: DemoMonitor) -> Twist:
    msg = Twist()
    msg.linear.x = 1e9
    return msg


FAULTS = (
    Fault("joint_states stamped 0.3 s ahead", "joint_states", _future_joint_states, "state_estimator",
          "rejected joint_states sample (future"),
    # a stranger's sample races the simulator's: refused as a jump, or as out of order when
    # the true sample of a later stamp came first
    Fault("imu/data tilted 60 degrees in one sample", "imu/data", _tilted_imu, "state_estimator",
          "rejected imu sample ("),
    Fault("odom of a fallen robot (60 degrees, 0.25 m)", "odom", _fallen_odom, "policy",
          "holding the last targets, fall not confirmed"),
    Fault("odom at 60 m/s", "odom", _racing_odom, "footstep_planner", "odom rejected"),
    Fault("joint_targets of NaN", "joint_targets", _nan_targets, "sim_bridge", "joint_targets rejected"),
    Fault("cmd_vel of 1e9 m/s", "cmd_vel", _huge_command, "policy", "clamped to max_speed"),
)


@dataclass
class FaultRun:
    falls: list[str]
    policy_states: list[str]
    distance: float
    walked_for: float
    non_finite_targets: int
    logs: dict[str, str]
    sim_states_after_kill: list[str] = field(default_factory=list)


def _start_graph(domain: int, log_dir: Path) -> dict[str, NodeProcess]:
    graph = load_graph(config_dir() / "graph_demo.yaml", overrides={"policy": {"policy_path": str(WALK_POLICY)}})
    return {n.name: NodeProcess(n.package, n.executable, domain, log_dir, args=n.ros_args(graph.namespace,
                                                                                          graph.use_sim_time))
            for n in graph.nodes}


def _walk_until(mon: DemoMonitor, until: float) -> None:
    """Command WALK_SPEED ahead, every 0.1 s of sim time, until sim time `until`."""
    while (now := mon.sim_time or 0.0) < until:
        mon.send_command(WALK_SPEED, 0.0)
        target = min(now + 0.1, until)
        assert mon.spin_until(lambda t=target: (mon.sim_time or 0.0) >= t, TIMEOUT), f"sim time stuck at {now}"


def _deliver(fault: Fault, node: NodeProcess, pending: list[Fault], mon: DemoMonitor) -> None:
    """Inject a fault after the next odom until its node has said its line once more (at
    most DELIVERY_ATTEMPTS times). A message meant for a tick races the period's chain: sent
    after the node's tick, the next period's message replaces it unseen (the control path
    keeps the newest), and the probe reacting to an odom on this 2-core machine sometimes
    loses that race to the planner's hop."""
    said = node.log().count(fault.says)
    for attempt in range(DELIVERY_ATTEMPTS):
        if attempt:
            mon.send_command(WALK_SPEED, 0.0)  # before the fault, so a cmd_vel fault is still the last
        pending.append(fault)
        # no command of ours meanwhile: a cmd_vel fault is not replaced before the policy takes it
        assert mon.spin_until(lambda: not pending, TIMEOUT), f"{fault.name} was never sent"
        if mon.spin_until(lambda: node.log().count(fault.says) > said, 0.5):
            return


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory: pytest.TempPathFactory) -> FaultRun:
    domain = next_domain_id()
    procs = _start_graph(domain, tmp_path_factory.mktemp("fault_logs"))
    mon = DemoMonitor(domain)
    publishers = {topic: ros_io.make_publisher(mon.node, topic) for topic in {f.topic for f in FAULTS}}
    pending: list[Fault] = []
    non_finite = [0]

    def inject_after(msg: Odometry) -> None:
        # Right after one of the estimator's odom: every node the fault is for takes it
        # before the next period's messages replace it (the control path keeps the newest).
        if pending:
            fault = pending.pop()
            publishers[fault.topic].publish(fault.build(ros_io.stamp_to_sec(msg.header.stamp), mon))

    def check_targets(msg: JointState) -> None:
        non_finite[0] += int(not np.all(np.isfinite(np.asarray(msg.position, dtype=float))))

    ros_io.make_subscription(mon.node, "odom", inject_after, depth=10)
    ros_io.make_subscription(mon.node, "joint_targets", check_targets, depth=100)
    try:
        assert wait_for_graph(mon, lambda: all(p.alive() for p in procs.values())) is None
        assert mon.request("stand")[0] and mon.request("walk")[0]
        assert mon.spin_until(lambda: mon.sim_state == "running", TIMEOUT), "the harness was never released"
        start = mon.sim_time or 0.0
        x0 = mon.rec.ground_truth[-1][1:3]
        _walk_until(mon, start + SETTLE)
        for i, fault in enumerate(FAULTS):
            if i:
                wall_due = time.monotonic() + WALL_SPACING
                while time.monotonic() < wall_due:
                    _walk_until(mon, (mon.sim_time or 0.0) + 0.1)
            _deliver(fault, procs[fault.node], pending, mon)
            _walk_until(mon, start + SETTLE + (i + 1) * FAULT_SPACING)
        _walk_until(mon, start + SETTLE + len(FAULTS) * FAULT_SPACING + AFTER_LAST)
        walked_for = (mon.sim_time or 0.0) - start
        x1 = mon.rec.ground_truth[-1][1:3]
        falls = [r for r in (fall_reason(row) for row in mon.rec.ground_truth) if r]
        policy_states = [m for _, node, m in mon.rec.events if node == "policy"]
        procs["footstep_planner"].kill()  # SIGKILL, as a crash
        mon.spin_until(lambda: mon.policy_state == "damping", TIMEOUT)
        mon.spin_for(0.5)
        after = [s for _, s, _ in mon.rec.sim_states]
        return FaultRun(falls, policy_states, float(np.hypot(x1[0] - x0[0], x1[1] - x0[1])), walked_for,
                        non_finite[0], {name: p.log() for name, p in procs.items()}, after)
    finally:
        mon.close()
        for proc in procs.values():
            proc.stop()


pytestmark = [pytest.mark.ros, pytest.mark.slow,
              pytest.mark.skipif(not WALK_POLICY.is_file(), reason="no walking policy committed")]


def test_the_robot_walks_through_every_injected_message(fault_run: FaultRun) -> None:
    assert fault_run.falls == []
    assert not any("damping" in s for s in fault_run.policy_states), fault_run.policy_states
    # walking on: 0.5 m/s for the whole window, most of it covered (the policy tracks 0.5 m/s
    # at 85-100 % in lockstep)
    assert fault_run.distance > 0.6 * WALK_SPEED * fault_run.walked_for, (fault_run.distance, fault_run.walked_for)
    # the one non-finite joint_targets on the topic is the injected one (the subscription
    # hears it too): the policy sent none, and the simulator refused that one (its log, below)
    assert fault_run.non_finite_targets == sum(f.build is _nan_targets for f in FAULTS)


@pytest.mark.parametrize("fault", FAULTS, ids=[f.name for f in FAULTS])
def test_each_injected_message_is_refused_with_a_reason_in_the_log(fault_run: FaultRun, fault: Fault) -> None:
    assert fault.says in fault_run.logs[fault.node], fault_run.logs[fault.node][-3000:]


def test_a_dead_planner_ends_in_damping_and_the_policy_names_the_stale_input_and_its_node(fault_run: FaultRun) -> None:
    """SIGKILL says no goodbye: the middleware still lists the dead planner's publishers
    until their lease runs out, so the policy names it as the source (a clean exit would
    read "no publisher left")."""
    policy_log = fault_run.logs["policy"]
    assert re.search(r"walking -> damping: stale input (desired_steps|gait_phase).*footstep_planner", policy_log), \
        policy_log[-3000:]
    assert "damping" in fault_run.sim_states_after_kill, fault_run.sim_states_after_kill
