"""The policy node: observation from the graph's topics -> joint_targets at 100 Hz.

    ros2 run rl_locomotion_policy policy --ros-args -p policy_path:=... -p autostart:=walk

Builds the observation with observation.build_observation (the training definition) and
runs the exported policy after checking its contract against config/robot.yaml. States
and safety live in runtime.PolicyRuntime; this node only moves messages. The velocity
command the planner should use is republished gated on `policy/cmd_vel` (zero unless
walking), and the graph remaps the planner's cmd_vel there.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common import ros_io
from humanoid_common.robot import load_robot_config
from rl_locomotion_policy import messages
from rl_locomotion_policy.contract import PolicyContractError
from rl_locomotion_policy.export import load_policy
from rl_locomotion_policy.observation import RobotState, StepCommand
from rl_locomotion_policy.runtime import INPUTS, Inputs, Mode, PolicyRuntime, SafetyLimits

DEFAULT_POLICY = Path(__file__).resolve().parents[1] / "policies" / "walk" / "policy.pt"


def default_policy_path() -> Path:
    """The committed policy: in the source tree, or installed under share/rl_locomotion_policy."""
    if DEFAULT_POLICY.is_file():
        return DEFAULT_POLICY
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("rl_locomotion_policy")) / "policies" / "walk" / "policy.pt"
    except (ImportError, LookupError, ValueError):
        return DEFAULT_POLICY


class PolicyNode(Node):
    def __init__(self) -> None:
        super().__init__("policy")
        self.robot = load_robot_config()
        self.declare_parameter("policy_path", "")
        self.declare_parameter("autostart", "none")  # none | stand | walk
        self.declare_parameter("trigger", "timer")  # timer (100 Hz) | gait_phase (lockstep)
        self.declare_parameter("max_input_age", 0.05)
        self.declare_parameter("cmd_timeout", 0.5)
        self.declare_parameter("max_speed", 2.0)
        self.diag = ros_io.Diagnostics(self, "policy")
        self.runtime: PolicyRuntime | None = None
        self._load_policy()
        self._params_ok = self._validate_parameters()
        self.inputs = Inputs(received={})
        self._joint_index = {n: i for i, n in enumerate(self.robot.joint_names)}
        self._latest: dict[str, Any] = {}
        self._command = np.zeros(2)
        self._command_time = -np.inf
        self._rejected = 0
        self._last_warn = 0.0
        self.pub_targets = ros_io.make_publisher(self, "joint_targets")
        self.pub_gated_cmd = self.create_publisher(Twist, "policy/cmd_vel", ros_io.topic_qos("cmd_vel"))
        for topic in (*INPUTS, "cmd_vel"):
            ros_io.make_subscription(self, topic, lambda msg, t=topic: self._on_message(t, msg))
        for name in ("stand", "walk", "damp", "reset"):
            self.create_service(Trigger, f"policy/{name}", lambda req, res, n=name: self._on_request(n, res))
        self._damp_client = self.create_client(Trigger, "bridge/damp")
        if self.get_parameter("trigger").value == "timer":
            self.create_timer(self.robot.policy_dt, self._tick)
        autostart = self.get_parameter("autostart").value
        if self.runtime and self._params_ok and autostart in ("stand", "walk"):
            self._change(*self.runtime.request(autostart))

    # --- set-up ---------------------------------------------------------------------------

    def _load_policy(self) -> None:
        path = Path(self.get_parameter("policy_path").value or default_policy_path())
        try:
            policy = load_policy(path, self.robot)
        except (PolicyContractError, FileNotFoundError) as err:
            self.diag.report("error", f"no policy loaded, staying idle and publishing nothing: {err}")
            return
        limits = SafetyLimits(max_input_age=float(self.get_parameter("max_input_age").value))
        self.runtime = PolicyRuntime(policy, self.robot, limits)
        self.diag.report("ok", f"loaded policy {path} (commit {policy.contract.training_commit})")

    def _validate_parameters(self) -> bool:
        problems = []
        if self.get_parameter("autostart").value not in ("none", "stand", "walk"):
            problems.append("autostart must be none, stand or walk")
        if self.get_parameter("trigger").value not in ("timer", "gait_phase"):
            problems.append("trigger must be timer or gait_phase")
        for name in ("max_input_age", "cmd_timeout", "max_speed"):
            if not float(self.get_parameter(name).value) > 0.0:
                problems.append(f"{name} must be positive")
        if problems:
            self.diag.report("error", "invalid parameters, staying idle: " + "; ".join(problems))
        return not problems

    # --- inputs -------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, text: str) -> None:
        self._rejected += 1
        if time.monotonic() - self._last_warn > 1.0:
            self._last_warn = time.monotonic()
            self.get_logger().warning(f"{text} (rejected so far: {self._rejected})")

    def _on_message(self, topic: str, msg: Any) -> None:
        try:
            value = self._convert(topic, msg)
        except (ValueError, KeyError, IndexError) as err:
            self._warn(f"rejected {topic}: {err}")
            return
        if topic == "cmd_vel":
            self._command, self._command_time = value, self._now()
            return
        self._latest[topic] = value
        self.inputs.received[topic] = self._now()
        if topic == "gait_phase" and self.get_parameter("trigger").value == "gait_phase":
            self._tick()

    def _convert(self, topic: str, msg: Any) -> Any:
        if topic == "joint_states":
            size = self.robot.num_joints
            return (ros_io.joint_vector(msg, "position", self._joint_index, size),
                    ros_io.joint_vector(msg, "velocity", self._joint_index, size))
        if topic == "imu/data":
            return messages.imu_angular_velocity(msg)
        if topic == "odom":
            return messages.odom_arrays(msg)
        if topic in ("feet", "desired_steps"):
            return messages.pose_pair(msg, topic)
        if topic == "gait_phase":
            return messages.gait_phase_value(msg)
        return messages.planar_command(msg, float(self.get_parameter("max_speed").value))

    def _assemble(self) -> None:
        if not all(k in self._latest for k in INPUTS):
            return
        (q, qd), gyro = self._latest["joint_states"], self._latest["imu/data"]
        pos, quat, vel = self._latest["odom"]
        feet, feet_yaw = self._latest["feet"]
        steps, steps_yaw = self._latest["desired_steps"]
        self.inputs.state = RobotState(
            base_pos=pos[None], base_quat=quat[None], base_lin_vel=vel[None], base_ang_vel=gyro[None],
            joint_pos=q[None], joint_vel=qd[None], feet_pos=feet[None], feet_yaw=feet_yaw[None],
        )
        self.inputs.command = StepCommand(steps[None], steps_yaw[None], self._current_command()[None],
                                          np.array([self._latest["gait_phase"]]))

    def _current_command(self) -> np.ndarray:
        if self._now() - self._command_time > float(self.get_parameter("cmd_timeout").value):
            return np.zeros(2)  # no cmd_vel lately: step in place
        return self._command

    # --- control ----------------------------------------------------------------------------------

    def _tick(self) -> None:
        if self.runtime is None:
            return
        walking = self.runtime.mode is Mode.WALKING
        gated = Twist()
        gated.linear.x, gated.linear.y = (float(v) for v in (self._current_command() if walking else np.zeros(2)))
        self.pub_gated_cmd.publish(gated)
        self._assemble()
        decision = self.runtime.step(self.inputs, self._now())
        if decision.transition:
            old, new, reason = decision.transition
            self._report_transition(old, new, reason)
        if decision.q_des is not None:
            msg = JointState(name=list(self.robot.joint_names), position=[float(v) for v in decision.q_des])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub_targets.publish(msg)

    def _change(self, ok: bool, text: str, change: tuple[Mode, Mode] | None) -> None:
        if ok and change:
            self._report_transition(change[0], change[1], "requested")

    def _report_transition(self, old: Mode, new: Mode, reason: str) -> None:
        level = "error" if new is Mode.DAMPING and reason != "requested" else "ok"
        self.diag.report(level, f"{old.value} -> {new.value}: {reason}", state=new.value)
        if new is Mode.DAMPING and self._damp_client.service_is_ready():
            self._damp_client.call_async(Trigger.Request())

    def _on_request(self, name: str, response: Trigger.Response) -> Trigger.Response:
        if self.runtime is None:
            response.success, response.message = False, "no policy loaded"
            return response
        ok, text, change = self.runtime.request(name)
        self._change(ok, text, change)
        response.success, response.message = ok, text
        return response


def main(args: list[str] | None = None) -> None:
    ros_io.run_node(PolicyNode, args)


if __name__ == "__main__":
    main()
