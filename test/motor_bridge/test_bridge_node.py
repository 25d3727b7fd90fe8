"""End to end: motor_bridge and motor_emulator as separate processes, every frame on 127.0.0.1."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import make_publisher, make_subscription
from motor_bridge.testing import private_motor_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]




def test_joint_states_flow_and_target_timeout_damps(start_node, probe, tmp_path: Path) -> None:
    config = private_motor_config(tmp_path)
    ros_args = ["--params-file", str(config), "-p", f"config_file:={config}"]
    emulator = start_node("motor_bridge", "motor_emulator", ros_args=ros_args)
    bridge = start_node("motor_bridge", "motor_bridge", ros_args=ros_args)
    robot = load_robot_config()
    states: list[JointState] = []
    messages: list[str] = []
    make_subscription(probe.node, "joint_states", states.append)
    probe.node.create_subscription(DiagnosticArray, "diagnostics",
                                   lambda m: messages.extend(s.message for s in m.status), 50)
    targets = make_publisher(probe.node, "joint_targets")
    probe.wait_for_publishers("joint_states")
    probe.spin_until(lambda: len(states) >= 20, 15.0, "20 joint_states")
    assert tuple(states[-1].name) == robot.joint_names and len(states[-1].position) == 10

    enable = probe.node.create_client(Trigger, "bridge/enable")
    assert probe.call(enable, Trigger.Request()).success
    probe.spin_until(lambda: any(m.startswith("active") for m in messages), 10.0, "the active state")

    probe.wait_for_subscribers("joint_targets")
    target = JointState(name=list(robot.joint_names), position=robot.q_ref.tolist())
    start, last = time.monotonic(), -1.0

    def publish_for_a_while() -> bool:
        nonlocal last
        now = time.monotonic()
        if now - last >= 0.01:  # 100 Hz like the policy, well inside the 100 ms target timeout
            targets.publish(target)
            last = now
        return now - start >= 0.4

    probe.spin_until(publish_for_a_while, 5.0, "targets published")
    assert not any(m.startswith("damping") for m in messages), messages
    probe.spin_until(lambda: any(m.startswith("damping: no joint_targets") for m in messages), 5.0,
                     f"damping after the targets stopped (diagnostics so far: {messages})")
    n = len(states)
    probe.spin_until(lambda: len(states) > n + 10, 5.0, "joint_states while damping")
    assert bridge.alive() and emulator.alive(), bridge.log() + emulator.log()


def test_an_invalid_target_followed_at_once_by_a_valid_one_still_damps(start_node, probe, tmp_path: Path) -> None:
    """Every queued joint_targets message is judged, not only the newest: a NaN target is
    refused (damping) even when the next valid one arrives before the bridge's next cycle."""
    config = private_motor_config(tmp_path)
    ros_args = ["--params-file", str(config), "-p", f"config_file:={config}"]
    start_node("motor_bridge", "motor_emulator", ros_args=ros_args)
    bridge = start_node("motor_bridge", "motor_bridge", ros_args=ros_args)
    robot = load_robot_config()
    messages: list[str] = []
    probe.node.create_subscription(DiagnosticArray, "diagnostics",
                                   lambda m: messages.extend(s.message for s in m.status), 50)
    targets = make_publisher(probe.node, "joint_targets")
    assert probe.call(probe.node.create_client(Trigger, "bridge/enable"), Trigger.Request()).success
    probe.spin_until(lambda: any(m.startswith("active") for m in messages), 10.0, "the active state")
    probe.wait_for_subscribers("joint_targets")
    valid = JointState(name=list(robot.joint_names), position=robot.q_ref.tolist())
    nan = JointState(name=list(robot.joint_names), position=[float("nan")] * robot.num_joints)
    for _ in range(10):
        targets.publish(valid)
        probe.spin_for(0.01)
    assert not any(m.startswith("damping") for m in messages), messages
    targets.publish(nan)
    targets.publish(valid)  # back to back: both are queued before the next 2 ms cycle
    probe.spin_until(lambda: any(m.startswith("damping: invalid joint_targets") for m in messages), 5.0,
                     f"damping on the invalid target (diagnostics so far: {messages})")
    assert bridge.alive(), bridge.log()


class InTestMotors:
    """The 10 emulated motors served in this process on the mirrored buses of a motor
    config: every frame the bridge sends is recorded (monotonic s, motor index, data), and
    drop(i, k) may swallow the reply to motor i's k-th frame."""

    def __init__(self, config: Path, drop: Callable[[int, int], bool] | None = None) -> None:
        from motor_bridge.emulator import MotorEmulator
        from motor_bridge.motor_map import load_motor_map
        from motor_bridge.runner import EmulatorLoop
        from motor_bridge.transport import open_bus

        self.mmap = load_motor_map(config)
        self.seen: list[tuple[float, int, bytes]] = []
        self._served = {n: open_bus(b, mirrored=True) for n, b in self.mmap.buses.items()}
        emulator = MotorEmulator.with_rotors(self.mmap, load_robot_config().q_ref)
        index, serve, frames = self.mmap.motor_index(), emulator.on_frame, [0] * len(self.mmap.motors)

        def recording(bus: str, can_id: int, data: bytes, now: float) -> bytes | None:
            i = index.get((bus, can_id), -1)
            self.seen.append((time.monotonic(), i, data))
            reply = serve(bus, can_id, data, now)
            frames[i] += 1
            return None if drop is not None and drop(i, frames[i]) else reply

        emulator.on_frame = recording  # type: ignore[method-assign]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=EmulatorLoop(emulator, self._served).run, args=(self._stop,),
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for bus in self._served.values():
            bus.shutdown()


def _enable(probe, messages: list[str], motors: InTestMotors) -> None:  # type: ignore[no-untyped-def]
    probe.node.create_subscription(DiagnosticArray, "diagnostics",
                                   lambda m: messages.extend(s.message for s in m.status), 50)
    probe.spin_until(lambda: len(motors.seen) > 100, 15.0, "the bridge's frames")
    assert probe.call(probe.node.create_client(Trigger, "bridge/enable"), Trigger.Request()).success
    probe.spin_until(lambda: any(m.startswith("active") for m in messages), 10.0, "the active state")


def test_sigint_damps_every_motor_for_the_shutdown_time_then_stops(start_node, probe, tmp_path: Path) -> None:
    """The emulated motors are served in this process, so every frame the bridge sends is
    seen: after SIGINT an active bridge sends only damping commands (Kp = 0, Kd =
    damping_kd) for shutdown_damping_time, then nothing; it exits 0 without a traceback."""
    from motor_bridge import codec

    hold = 0.6  # s, shutdown_damping_time for this test
    config = private_motor_config(tmp_path, shutdown_damping_time=hold)
    motors = InTestMotors(config)
    try:
        bridge = start_node("motor_bridge", "motor_bridge",
                            ros_args=["--params-file", str(config), "-p", f"config_file:={config}"])
        _enable(probe, [], motors)
        sigint = time.monotonic()
        bridge.proc.send_signal(signal.SIGINT)
        assert bridge.proc.wait(timeout=10.0) == 0, bridge.log()
        time.sleep(0.1)  # frames still in flight
    finally:
        motors.close()
    after = [(t - sigint, i, d) for t, i, d in motors.seen if t > sigint + 0.01]  # past the cycle in flight
    assert after, "no frame after SIGINT"
    commands = [codec.decode_command(d, motors.mmap.motors[i].ranges) for _, i, d in after
                if codec.special_kind(d) is None]
    assert commands and all(c.kp == 0.0 and c.kd == pytest.approx(1.0, abs=2e-3) for c in commands)
    assert after[-1][0] == pytest.approx(hold, abs=0.25), f"last frame {after[-1][0]:.3f} s after SIGINT"
    log = bridge.log()
    assert "damping every motor for 0.6 s" in log and "Traceback" not in log, log


def test_a_motor_losing_replies_is_named_in_the_timing_report(start_node, probe, tmp_path: Path) -> None:
    """Every second reply of motor 3 lost (not enough silence for the motor_timeout fault):
    the 1 Hz timing report warns and names that joint with its loss; the others are not named."""
    config = private_motor_config(tmp_path)
    motors = InTestMotors(config, drop=lambda i, k: i == 3 and k % 2 == 0)
    joint = motors.mmap.motors[3].joint
    messages: list[str] = []
    try:
        start_node("motor_bridge", "motor_bridge",
                   ros_args=["--params-file", str(config), "-p", f"config_file:={config}"])
        _enable(probe, messages, motors)

        def named_alone() -> bool:  # a second in which a scheduling hiccup also cost the others is not it
            lost = [m.split("replies lost: ")[1] for m in messages if "replies lost" in m]
            return any(x.startswith(f"{joint} ") and "," not in x and 40 <= int(x.split()[1]) <= 60 for x in lost)

        probe.spin_until(named_alone, 15.0, f"a report naming {joint} alone at about 50 %; {messages[-3:]}")
    finally:
        motors.close()
