"""The graph's DDS profile (config/fastdds_loopback.xml): UDP on 127.0.0.1, no shared-memory
transport, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST as every node runs (docs/real_time.md,
"Transport"). Fast DDS names its receive threads after the transport and port
(dds.udp.<port>, dds.shm.<port>), and /proc/net/udp gives each socket's bound address."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from humanoid_common.graph import DDS_PROFILE_ENV, load_graph
from humanoid_common.testing import next_domain_id, ros_env

pytestmark = pytest.mark.ros

PARTICIPANT = """
import time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("profile_probe")
node.create_publisher(String, "chatter", 10)
node.create_subscription(String, "chatter", lambda m: None, 10)
time.sleep(60)
"""


def _thread_names(pid: int) -> list[str]:
    return [(task / "comm").read_text().strip() for task in Path(f"/proc/{pid}/task").iterdir()]


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = fd.readlink().as_posix()
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _udp_bindings(pid: int) -> dict[int, str]:
    """Local port -> bound IPv4 address of each UDP socket the process holds."""
    inodes = _socket_inodes(pid)
    bound = {}
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if int(fields[9]) in inodes:
            address, port = fields[1].split(":")
            octets = bytes.fromhex(address)[::-1]  # little-endian on x86 and arm64
            bound[int(port, 16)] = ".".join(str(b) for b in octets)
    return bound


def _participant_threads(env: dict[str, str]) -> tuple[list[str], dict[int, str]]:
    """A process with one node: its thread names and UDP bindings once DDS is up."""
    proc = subprocess.Popen([sys.executable, "-c", PARTICIPANT], env=env)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            names = _thread_names(proc.pid)
            if any(n.startswith("dds.udp.") for n in names) and any(n.startswith("dds.ev") for n in names):
                time.sleep(0.5)  # the receive threads of every locator are up together
                return _thread_names(proc.pid), _udp_bindings(proc.pid)
            assert proc.poll() is None, "the participant process ended"
            time.sleep(0.1)
        raise AssertionError("no Fast DDS receive thread within 20 s")
    finally:
        proc.kill()
        proc.wait()


def _listening_ports(names: list[str], kind: str) -> set[int]:
    prefix = f"dds.{kind}."
    return {int(n[len(prefix):]) for n in names if n.startswith(prefix) and n[len(prefix):].isdigit()}


def test_the_graph_profile_listens_on_loopback_udp_only() -> None:
    profile = load_graph().node_environment()[DDS_PROFILE_ENV]
    env = {**ros_env(next_domain_id()), DDS_PROFILE_ENV: profile}
    names, bindings = _participant_threads(env)
    assert not _listening_ports(names, "shm"), f"shared-memory receive threads: {names}"
    udp = _listening_ports(names, "udp")
    assert len(udp) >= 2, names  # metatraffic and user unicast at least
    assert {bindings.get(port) for port in udp} == {"127.0.0.1"}, (udp, bindings)


def test_without_the_profile_the_middleware_takes_shared_memory_and_every_interface() -> None:
    """The control: Fast DDS's defaults under LOCALHOST discovery, which the profile replaces."""
    env = ros_env(next_domain_id())
    env.pop(DDS_PROFILE_ENV, None)
    names, bindings = _participant_threads(env)
    assert _listening_ports(names, "shm"), names
    assert "0.0.0.0" in {bindings.get(port) for port in _listening_ports(names, "udp")}, bindings
