"""Hardware in the loop through separate processes: sim_bridge (actuation can_emulator) + motor_bridge.

Every CAN frame goes over udp_loopback on 127.0.0.1 (private ports). The harnessed robot's
right knee is commanded 0.4 rad further bent: motor_bridge's joint_states follow and the
simulated right sole lifts (ground_truth/feet, which only the simulator knows); when the
targets stop the bridge damps and the leg sinks back. The closed-loop walk through the CAN
path needs the trained policy and is skipped without it.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common.demo_monitor import DemoMonitor
from humanoid_common.graph import load_graph
from humanoid_common.paths import config_dir
from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import make_publisher, make_subscription
from humanoid_common.testing import NodeProcess, next_domain_id
from humanoid_common.walk_demo import EXIT_OK
from motor_bridge.testing import private_motor_config

COMMITTED_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"
WALK_POLICY = Path(os.environ.get("WALK_TEST_POLICY", str(COMMITTED_POLICY)))
ROBOT = load_robot_config()
KNEE = ROBOT.joint_names.index("right_knee")
KNEE_OFFSET = 0.4  # rad more bent: lifts the harnessed robot's right foot (~6 cm in the sim)




@pytest.mark.ros
@pytest.mark.slow
def test_motor_bridge_drives_the_simulated_robot_through_emulated_motors(start_node, probe, tmp_path: Path) -> None:
    config = private_motor_config(tmp_path, target_timeout=0.3)  # a starved test publisher must not damp it
    sim = start_node("mujoco_sim_bridge", "sim_bridge", ros_args=[
        "--params-file", str(config_dir() / "mujoco_sim_bridge.yaml"),
        "-p", "actuation:=can_emulator", "-p", f"motor_config_file:={config}"])
    bridge = start_node("motor_bridge", "motor_bridge", ros_args=[
        "--params-file", str(config), "-p", f"config_file:={config}"])
    states: list[JointState] = []
    soles: list[float] = []  # right sole height (m), from the simulator
    diags: list[str] = []
    make_subscription(probe.node, "joint_states", states.append)
    make_subscription(probe.node, "ground_truth/feet", lambda m: soles.append(m.poses[0].position.z))
    probe.node.create_subscription(DiagnosticArray, "diagnostics",
                                   lambda m: diags.extend(s.message for s in m.status), 50)
    targets = make_publisher(probe.node, "joint_targets")
    logs = lambda: sim.log()[-3000:] + bridge.log()[-3000:]  # noqa: E731

    probe.wait_for_publishers("imu/data", timeout=30.0)
    probe.wait_for_publishers("joint_states", timeout=30.0)
    probe.spin_until(lambda: len(states) >= 20 and len(soles) >= 5, 20.0, "joint_states and ground_truth/feet")
    assert probe.node.count_publishers("joint_states") == 1, "only motor_bridge may publish joint_states"
    assert probe.node.count_subscribers("joint_targets") == 1, "only motor_bridge may take joint_targets"
    # disabled: the bridge reads the simulated (harnessed) pose through the protocol
    assert abs(states[-1].position[KNEE] - ROBOT.q_ref[KNEE]) < 0.1, logs()
    sole_rest = soles[-1]

    assert probe.call(probe.node.create_client(Trigger, "bridge/enable"), Trigger.Request()).success
    probe.spin_until(lambda: any(m.startswith("active") for m in diags), 15.0, f"active; {diags}")
    probe.wait_for_subscribers("joint_targets")
    q_des = ROBOT.q_ref.copy()
    q_des[KNEE] += KNEE_OFFSET
    msg = JointState(name=list(ROBOT.joint_names), position=q_des.tolist())
    last = [-1.0]

    def publishing(condition) -> bool:  # type: ignore[no-untyped-def]
        now = time.monotonic()
        if now - last[0] >= 0.01:  # 100 Hz like the policy, inside the 100 ms target timeout
            targets.publish(msg)
            last[0] = now
        return condition()

    def knee() -> float:
        return states[-1].position[KNEE] - ROBOT.q_ref[KNEE]

    probe.spin_until(lambda: publishing(lambda: knee() > 0.2 and soles[-1] > sole_rest + 0.03), 20.0,
                     "the knee to follow and the simulated sole to lift")
    assert not any(m.startswith(("damping", "fault")) for m in diags), diags
    # stop the targets: motor_bridge damps (Kp 0, Kd kept) and the leg sinks under gravity
    probe.spin_until(lambda: any(m.startswith("damping: no joint_targets") for m in diags), 10.0,
                     f"damping after the targets stopped; {diags}")
    probe.spin_until(lambda: knee() < 0.15, 15.0, "the damped knee to sink back")
    assert sim.alive() and bridge.alive(), logs()


class _Graph:
    """The graph's processes, with the poll() walk_demo.drive expects of its launcher."""

    def __init__(self, procs: dict[str, NodeProcess]) -> None:
        self.procs = procs
        self.returncode: int | None = None

    def poll(self) -> int | None:
        dead = [p for p in self.procs.values() if not p.alive()]
        self.returncode = dead[0].proc.returncode if dead else None
        return self.returncode


def _trigger(mon: DemoMonitor, service: str) -> tuple[bool, str]:
    client = mon.node.create_client(Trigger, service)
    if not mon.spin_until(client.service_is_ready, 15.0):
        return False, f"{service} not available"
    future = client.call_async(Trigger.Request())
    if not mon.spin_until(future.done, 10.0):
        return False, f"no answer from {service}"
    return bool(future.result().success), str(future.result().message)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.skipif(not WALK_POLICY.is_file(),
                    reason="no trained walking policy committed yet (src/rl_locomotion_policy/policies/walk/policy.pt)")
def test_ten_second_walk_through_the_can_path(tmp_path: Path) -> None:
    """The closed-loop walk of test_walk_demo, but through motor_bridge and emulated motors.

    config/graph_demo.yaml with bridge can: hil_sim (sim_bridge, actuation can_emulator,
    lockstep: one bridge period of physics per command cycle of the bus, held at the
    policy's last target plus a period) and motor_bridge in place of the simulator's PD, so
    the policy's targets reach the joints with the protocol's quantisation and the bus
    latency. Lockstep, because the realtime can graph needs more than this machine's 2
    cores (it tripped on 56 ms old inputs within 0.5 s, idle machine, 2026-12-13).
    """
    from humanoid_common.demo_report import metrics
    from humanoid_common.walk_demo import drive, parse_segments, wait_for_graph

    config = private_motor_config(tmp_path, target_timeout=0.3)  # a starved test publisher must not damp it
    graph = load_graph(config_dir() / "graph_demo.yaml", bridge="can", overrides={
        "policy": {"policy_path": str(WALK_POLICY)}, "motor_bridge": {"config_file": str(config)},
        "hil_sim": {"motor_config_file": str(config)}})
    assert graph.use_sim_time
    domain = next_domain_id()
    procs = {n.name: NodeProcess(n.package, n.executable, domain, tmp_path,
                                 args=n.ros_args(graph.namespace, graph.use_sim_time)) for n in graph.nodes}
    mon = DemoMonitor(domain)
    try:
        running = _Graph(procs)
        problem = wait_for_graph(mon, lambda: running.poll() is None)
        assert problem is None, problem
        assert _trigger(mon, "bridge/enable")[0]
        assert mon.spin_until(lambda: any(m.startswith("active") for _, _, m in mon.rec.events), 15.0), \
            "motor_bridge did not become active"
        assert mon.request("stand")[0]
        assert _trigger(mon, "sim/release")[0]  # no joint_targets reach the simulator to release it
        assert mon.request("walk")[0]
        outcome = drive(mon, running, parse_segments("1:0,10:0.5"))  # type: ignore[arg-type]
        assert outcome.code == EXIT_OK, outcome.summary
        m = metrics(mon.rec, outcome.sim_time_start)
        assert m["distance_walked"] == pytest.approx(m["distance_commanded"], rel=0.2), m
    finally:
        mon.close()
        for proc in procs.values():
            proc.stop()
