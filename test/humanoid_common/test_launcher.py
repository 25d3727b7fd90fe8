"""The launcher starts the graph as separate processes and supervises them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from humanoid_common.testing import ros_env


def _graph(tmp_path: Path, nodes: str, head: str = "") -> Path:
    path = tmp_path / "graph.yaml"
    path.write_text(head + "use_sim_time: false\nnodes:\n" + nodes)
    return path


def _launch(graph: Path, domain_id: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "humanoid_common.launcher", "--graph", str(graph)],
        env=ros_env(domain_id), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


@pytest.mark.ros
def test_launcher_streams_named_logs_and_stops_cleanly_on_sigint(tmp_path: Path, domain_id: int) -> None:
    """The node also runs under the graph's realtime_priority and says so in its log."""
    graph = _graph(tmp_path, "  - {name: est, package: state_estimator, executable: state_estimator}\n",
                   "realtime_priority: 20\n")
    proc = _launch(graph, domain_id)
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if line.startswith("[est") and ("scheduling" in line or "refused" in line):
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=20)
    log = "".join(lines)
    assert ("scheduling: SCHED_FIFO 20" if os.geteuid() == 0 else "SCHED_FIFO 20 refused") in log, log
    assert proc.returncode == 0, log + out


@pytest.mark.ros
def test_launcher_exits_non_zero_when_a_node_dies(tmp_path: Path, domain_id: int) -> None:
    # `run` with no arguments exits with status 2 at once: a node that dies.
    graph = _graph(tmp_path, "  - {name: dies, package: humanoid_common, executable: run}\n"
                             "  - {name: est, package: state_estimator, executable: state_estimator}\n")
    proc = _launch(graph, domain_id)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "dies died with status" in out


def test_launcher_rejects_unknown_executable_before_starting(tmp_path: Path, domain_id: int) -> None:
    graph = _graph(tmp_path, "  - {name: est, package: state_estimator, executable: state_estimator}\n"
                             "  - {name: bad, package: state_estimator, executable: nope}\n")
    proc = _launch(graph, domain_id)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "'bad'" in out and "started" not in out


@pytest.mark.parametrize("bridge", ["sim", "can"])
def test_every_node_of_the_default_graph_can_run_in_the_single_process(bridge: str) -> None:
    from rclpy.node import Node

    from humanoid_common.graph import load_graph
    from humanoid_common.single_process import component_class

    graph = load_graph(bridge=bridge)
    for node in graph.nodes:
        assert issubclass(component_class(node.package, node.executable), Node), node.name
    with pytest.raises(ValueError, match="cannot run in the single process"):
        component_class("humanoid_common", "run")


@pytest.mark.ros
def test_single_process_runs_each_node_with_its_own_name_and_remaps(tmp_path: Path, domain_id: int) -> None:
    """Two nodes in one process (one launcher child named `graph`): each has the name and
    the remaps its own process would have had, and SIGINT stops them with status 0."""
    from humanoid_common.testing import RosProbe

    graph = _graph(tmp_path, "  - {name: est, package: state_estimator, executable: state_estimator,"
                             " remaps: {odom: est/odom}}\n"
                             "  - {name: plan, package: lip_footstep_planner, executable: footstep_planner}\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "humanoid_common.launcher", "--graph", str(graph), "--single-process"],
        env=ros_env(domain_id), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    probe = RosProbe(domain_id)
    try:
        probe.spin_until(lambda: {"est", "plan"} <= set(probe.node.get_node_names()), 60.0, "both nodes")
        probe.wait_for_publishers("/est/odom", timeout=10.0)
        assert probe.node.count_publishers("/odom") == 0  # the remap applies to est only
    finally:
        probe.close()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    started = [line for line in out.splitlines() if line.startswith("[launch] started")]
    assert len(started) == 1 and "humanoid_common.single_process" in started[0], out


def test_the_robot_interface_is_stopped_after_the_nodes_that_command_it() -> None:
    """SIGINT goes to the estimator, planner and policy first; motor_bridge (and the
    simulator) only once they have exited, so the bridge damps a robot nobody commands."""
    from humanoid_common.graph import load_graph
    from humanoid_common.launcher import Supervisor

    events: list[str] = []

    class FakeProcess:
        def __init__(self, name: str) -> None:
            self.name, self.running = name, True

        def poll(self) -> int | None:
            return None if self.running else 0

        def send_signal(self, signum: int) -> None:
            events.append(f"signal {self.name}")

        def wait(self, timeout: float) -> int:
            self.running = False
            events.append(f"exited {self.name}")
            return 0

    graph = load_graph(bridge="can")
    assert {n.name for n in graph.nodes if n.robot_interface} == {"hil_sim", "motor_bridge"}
    supervisor = Supervisor(graph, {})
    supervisor.procs = {n.name: FakeProcess(n.name) for n in graph.nodes}  # type: ignore[misc]
    supervisor.stop()
    last_commander_exit = max(events.index(f"exited {n}") for n in ("state_estimator", "footstep_planner", "policy"))
    assert events.index("signal motor_bridge") > last_commander_exit, events
    assert events.index("signal hil_sim") > last_commander_exit, events
