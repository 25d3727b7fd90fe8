"""Test harness for ROS tests: a private domain per test, nodes as separate processes,
waiting for discovery (publisher/subscriber matching) instead of sleeping.
"""

from __future__ import annotations

import itertools
import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

# Domain ids 1..101 are portable; each pytest process takes a distinct block by pid.
_DOMAIN_COUNTER = itertools.count()


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID not used by another test of this run (pid-spread, then sequential)."""
    return 1 + (os.getpid() * 7 + next(_DOMAIN_COUNTER)) % 100


def free_udp_ports(n: int) -> list[int]:
    """n loopback UDP ports free right now (bound to port 0, then released), so tests that
    run side by side each get their own CAN-over-UDP buses."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def ros_env(domain_id: int) -> dict[str, str]:
    """Environment for a child process: this one's, on loopback, in the given domain."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


class NodeProcess:
    """One node started as its own process by package and executable (like `ros2 run`)."""

    def __init__(
        self, package: str, executable: str, domain_id: int, log_dir: Path,
        ros_args: list[str] | None = None, args: list[str] | None = None,
    ) -> None:
        from humanoid_common.graph import find_executable

        self.name = f"{package}/{executable}"
        path = find_executable(package, executable)
        cmd = [str(path), *(args or [])]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        self.log_path = log_dir / f"{package}.{executable}.{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "w", encoding="utf-8")
        self.proc = subprocess.Popen(
            cmd, stdout=self._log, stderr=subprocess.STDOUT, env=ros_env(domain_id), start_new_session=True
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(encoding="utf-8", errors="replace")

    def kill(self) -> None:
        """SIGKILL, as a crash would."""
        if self.alive():
            self.proc.kill()
            self.proc.wait()

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT, then SIGKILL after timeout; return the exit status."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


class RosProbe:
    """An in-test node in its own context and domain, with an explicit executor."""

    def __init__(self, domain_id: int, name: str = "test_probe") -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until condition() holds; AssertionError naming `what` on timeout."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout, f"a publisher on {topic}")

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        self.spin_until(lambda: self.node.count_subscribers(topic) >= count, timeout, f"a subscriber on {topic}")

    def wait_for_service(self, client, timeout: float = 15.0) -> None:  # type: ignore[no-untyped-def]
        self.spin_until(client.service_is_ready, timeout, f"service {client.srv_name}")

    def call(self, client, request, timeout: float = 10.0):  # type: ignore[no-untyped-def]
        """Call a service and spin until the answer arrives."""
        self.wait_for_service(client, timeout)
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"an answer from {client.srv_name}")
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
