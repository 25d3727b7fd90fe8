"""The policy node: observation from the graph's topics -> joint_targets at 100 Hz.

    ros2 run rl_locomotion_policy policy --ros-args -p policy_path:=... -p autostart:=walk

Builds the observation with observation.build_observation (the training definition) and
runs the exported policy after checking its contract against config/robot.yaml. States
and safety live in runtime.PolicyRuntime; this node only moves messages. The velocity
command the planner should use is republished gated on `policy/cmd_vel` (zero unless
walking), and the graph remaps the planner's cmd_vel there.

One tick per control period: with trigger gait_phase (the graph's) a control thread wakes
on each gait_phase message, the last link of the chain sensors -> estimator -> planner,
and takes the newest sample of every other input (humanoid_common.control_path); it wakes
on odom too, one planner hop earlier, to convert the estimator's outputs while the planner
works, so a tick converts only the planner's two; with trigger timer, a 100 Hz timer
ticks. An input's age is its stamp's age on the node clock, and joint_targets carry the
stamp of the period's sensor sample (gait_phase's, which is its odom's, which is its IMU
sample's), so the bridge sees the whole loop's latency. A chain that stops (no gait_phase)
is caught by a watchdog that trips to damping naming the oldest input; before the first
targets go out, missing or old inputs are waited for and named in the log once a second.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import torch
from geometry_msgs.msg import Twist
from std_srvs.srv import Trigger

from humanoid_common import ros_io, wire
from humanoid_common.control_path import ControlPathNode, SampleReader, TriggerLoop, locked
from humanoid_common.publish_counts import PublishCounts, PublishReporter
from humanoid_common.robot import load_robot_config
from humanoid_common.throttle import KindThrottle
from rl_locomotion_policy import messages
from rl_locomotion_policy.committed import committed_policy
from rl_locomotion_policy.contract import PolicyContractError
from rl_locomotion_policy.export import load_policy
from rl_locomotion_policy.observation import RobotState, StepCommand
from rl_locomotion_policy.runtime import INPUTS, Inputs, Mode, PolicyRuntime, SafetyLimits

WARM_UP_CALLS = 20  # forward passes at load, before the node reports ready
MIN_IDLE_PERIOD = 0.01  # s: shortest wait for gait_phase before the stopped chain is looked at
WARN_PERIOD = 1.0  # s: least period between two warnings of one kind
GATED_CMD_PERIOD = 0.1  # s: policy/cmd_vel is republished this often (and on every change)
STEPS_WAIT = 0.005  # s: a gait_phase waits this long for the desired_steps of its stamp
# the estimator's outputs, published feet, joint state, odom (last) each period
STATE_INPUTS = ("feet", "joint_states", "odom")
STAMP_SLACK = 1e-6  # s: a header stamp this far before gait_phase's float stamp is the same instant


def default_policy_path() -> Path:
    """The committed walking policy (rl_locomotion_policy.committed)."""
    return committed_policy()


def with_stale_source(reason: str, topics: dict[str, str], publishers: Callable[[str], list[str]]) -> str:
    """A stale-input trip reason with the node(s) that publish that input now (the ROS graph,
    remaps included: topics maps the input to its resolved topic), or the news that none is
    left: so a dead estimator or planner is named in the policy's report."""
    match = re.match(r"stale input (\S+):", reason)
    if not match or match.group(1) not in topics:
        return reason
    topic = topics[match.group(1)]
    nodes = sorted(set(publishers(topic)))
    source = f"published by {', '.join(nodes)}" if nodes else "no publisher left: its node is gone"
    return f"{reason} [{topic}: {source}]"


# (name, default, description, lower bound or None) of each parameter (config/rl_locomotion_policy.yaml)
PARAMETERS: tuple[tuple[str, Any, str, float | None], ...] = (
    ("policy_path", "", "TorchScript policy file with its contract (empty: the committed walk policy)", None),
    ("autostart", "none", "mode entered at start-up: none | stand | walk (else services policy/stand, policy/walk)",
     None),
    ("trigger", "timer", "timer: step at 100 Hz on the node clock | gait_phase: one step per planner gait_phase",
     None),
    ("max_input_age", 0.05, "s: inputs older than this trip the policy to damping once targets flow", 0.0),
    ("max_stamp_lead", 0.02, "s: an input stamped further ahead of the node clock is refused (last valid kept)", 0.0),
    ("confirm_ticks", 50, "ticks in a row with every input fresh before the first targets (release the harness)", 1),
    ("cmd_timeout", 0.5, "s without cmd_vel before the command is zero (step in place)", 0.0),
    ("max_speed", 2.0, "m/s: faster cmd_vel commands are clamped to this speed", 0.0),
)


class PolicyNode(ControlPathNode):
    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (cli_args, context, parameter_overrides): the
        single-process graph and in-process tests."""
        super().__init__("policy", **node_options)
        # one thread: a 52-256-10 MLP gains nothing from two, and idle OpenMP workers spin
        torch.set_num_threads(1)
        self.robot = load_robot_config()
        for name, default, description, lo in PARAMETERS:
            ros_io.declare(self, name, default, description, lo=lo)
        self.diag = ros_io.Diagnostics(self, "policy")
        self.lock = threading.Lock()
        self._validate_parameters()
        self.runtime = self._load_policy()  # or the node does not start
        self.inputs = Inputs(received={})
        self._joint_index = {n: i for i, n in enumerate(self.robot.joint_names)}
        self._latest: dict[str, Any] = {}  # converted inputs
        self._converted: dict[str, Any] = {}  # the message each conversion came from
        self._command = np.zeros(2)
        self._command_time = -np.inf
        self._gated: tuple[float, float] | None = None
        self._gated_time = -np.inf
        self._last_tick = -np.inf  # s, node clock
        self._rejected = 0
        self._warnings = KindThrottle(WARN_PERIOD)  # per kind: one kind's flood does not hide another's
        self._max_stamp_lead = float(self.get_parameter("max_stamp_lead").value)  # s, read once: per input per tick
        self.pub_targets = ros_io.make_publisher(self, "joint_targets")
        # what a bag of the run is checked against: the publisher's own count (publish_counts)
        self.published = PublishReporter(self, PublishCounts(("joint_targets",)), self.lock)
        self._targets_encoder = wire.joint_state_encoder(self.robot.joint_names, ("position",))
        self.pub_gated_cmd = self.create_publisher(Twist, "policy/cmd_vel", ros_io.writer_qos("cmd_vel"))
        self._readers = {topic: SampleReader(self, topic) for topic in INPUTS}
        ros_io.make_subscription(self, "cmd_vel", locked(self.lock, self._on_cmd_vel))
        for name in ("stand", "walk", "damp", "reset"):
            self.create_service(Trigger, f"policy/{name}",
                                locked(self.lock, lambda req, res, n=name: self._on_request(n, res)))
        self._damp_client = self.create_client(Trigger, "bridge/damp")
        self.control_loop: TriggerLoop | None = None
        if self.get_parameter("trigger").value == "timer":
            self.create_timer(self.robot.policy_dt, locked(self.lock, self._tick))  # trips on stale input itself
        else:
            # no gait_phase for max_input_age: the idle handler trips on the stale input
            idle = max(float(self.get_parameter("max_input_age").value), MIN_IDLE_PERIOD)
            triggers = [(self._readers["odom"], self._on_odom), (self._readers["gait_phase"], self._on_gait_phase)]
            self.control_loop = TriggerLoop(self, triggers, self.lock, "policy", on_idle=self._watchdog,
                                            idle_period=idle)
        autostart = self.get_parameter("autostart").value
        if autostart in ("stand", "walk"):
            self._change(*self.runtime.request(autostart))
        if self.control_loop is not None:
            self.control_loop.start()

    # --- set-up ---------------------------------------------------------------------------

    def _load_policy(self) -> PolicyRuntime:
        path = Path(self.get_parameter("policy_path").value or default_policy_path())
        try:
            policy = load_policy(path, self.robot)
        except (PolicyContractError, FileNotFoundError) as err:
            self._refuse_to_start(f"no policy loaded: {err}")
        forward = policy.warm_up(WARM_UP_CALLS)
        limits = SafetyLimits(max_input_age=float(self.get_parameter("max_input_age").value),
                              confirm_ticks=int(self.get_parameter("confirm_ticks").value))
        self.diag.report("ok", f"loaded policy {path} (commit {policy.contract.training_commit}); "
                               f"warmed up, forward pass ({policy.backend}) {1e3 * forward:.2f} ms")
        return PolicyRuntime(policy, self.robot, limits)

    def _refuse_to_start(self, reason: str) -> NoReturn:
        """A configuration error: say why (diagnostics, log) and exit with status 2, so
        launch_graph stops the graph and exits non-zero instead of walking without a policy."""
        self.diag.report("error", f"{reason}; the policy node does not start")
        raise SystemExit(2)

    def _validate_parameters(self) -> None:
        problems = []
        if self.get_parameter("autostart").value not in ("none", "stand", "walk"):
            problems.append("autostart must be none, stand or walk")
        if self.get_parameter("trigger").value not in ("timer", "gait_phase"):
            problems.append("trigger must be timer or gait_phase")
        for name in ("max_input_age", "max_stamp_lead", "cmd_timeout", "max_speed", "confirm_ticks"):
            if not float(self.get_parameter(name).value) > 0.0:
                problems.append(f"{name} must be positive")
        try:
            ros_io.check_ranges(self)  # after the checks above, whose messages say why
        except ValueError as err:
            problems.append(str(err))
        if problems:
            self._refuse_to_start("invalid parameters: " + "; ".join(problems))

    # --- inputs -------------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, kind: str, text: str) -> None:
        """A rejected input: counted always, said at most once a WARN_PERIOD per kind."""
        self._rejected += 1
        if self._warnings.due(kind, time.monotonic()):
            self.get_logger().warning(f"{text} (rejected so far: {self._rejected})")

    def _on_cmd_vel(self, msg: Twist) -> None:
        max_speed = float(self.get_parameter("max_speed").value)
        try:
            self._command = messages.planar_command(msg, max_speed)
        except ValueError as err:
            self._warn("cmd_vel", f"rejected cmd_vel: {err}")
            return
        self._command_time = self._now()
        asked = math.hypot(msg.linear.x, msg.linear.y)
        if asked > max_speed:  # the teleop should know what it got
            self.get_logger().warning(f"cmd_vel ({msg.linear.x:.3g}, {msg.linear.y:.3g}) m/s, {asked:.3g} m/s, "
                                      f"clamped to max_speed {max_speed:g} m/s", throttle_duration_sec=1.0)

    def _on_odom(self, _msg: Any) -> None:
        """Control thread: the estimator's output of a period, a planner hop before its
        gait_phase. The state inputs are converted now, while the planner works on the other
        core, so the tick converts only the planner's two. A planner that stopped leaves
        odom coming and gait_phase not: the watchdog is looked at here too."""
        for topic in STATE_INPUTS:
            self._refresh(topic)
        self._watchdog()

    def _on_gait_phase(self, _msg: Any) -> None:
        """Control thread: the planner's tick (the reader's newest); its desired_steps,
        published just before, may still be in transit: waited for up to STEPS_WAIT."""
        self._refresh("gait_phase")
        stamp = self.inputs.received.get("gait_phase")
        steps = self._readers["desired_steps"]
        if stamp is not None and not self._reached(steps.latest(), stamp) and steps.wait(STEPS_WAIT):
            steps.latest()
        self._tick()

    @staticmethod
    def _reached(msg: Any, stamp: float) -> bool:
        # gait_phase carries its stamp as a float64 of seconds: on the system clock (1.8e9 s)
        # that resolves about 0.24 us, so compare with a microsecond's slack
        return msg is not None and ros_io.stamp_to_sec(msg.header.stamp) >= stamp - STAMP_SLACK

    def _refresh(self, topic: str) -> None:
        """Convert the newest sample of an input once; a rejected one keeps the last valid."""
        msg = self._readers[topic].latest()
        if msg is None or msg is self._converted.get(topic):
            return
        self._converted[topic] = msg
        try:
            value, stamp = self._convert(topic, msg)
        except (ValueError, KeyError, IndexError) as err:
            self._warn(f"{topic} invalid", f"rejected {topic}: {err}")
            return
        lead = stamp - self._now()
        if lead > self._max_stamp_lead:  # a future sample would pass every age check: refused, the last valid kept
            self._warn(f"{topic} ahead", f"rejected {topic}: stamped {lead:.3f} s ahead of the clock "
                       f"(max_stamp_lead {self._max_stamp_lead:g} s)")
            return
        self._latest[topic] = value
        self.inputs.received[topic] = stamp

    def _convert(self, topic: str, msg: Any) -> tuple[Any, float]:
        """(converted value, stamp s) of an input message."""
        if topic == "gait_phase":
            stamp, phase = messages.gait_phase_sample(msg, self.robot.step_duration)
            return phase, stamp
        stamp = ros_io.stamp_to_sec(msg.header.stamp)
        if topic == "joint_states":
            size = self.robot.num_joints
            return (ros_io.joint_vector(msg, "position", self._joint_index, size),
                    ros_io.joint_vector(msg, "velocity", self._joint_index, size)), stamp
        if topic == "odom":
            return messages.odom_arrays(msg), stamp
        return messages.pose_pair(msg, topic), stamp  # feet, desired_steps

    def _assemble(self) -> None:
        for topic in INPUTS:
            self._refresh(topic)
        if not all(k in self._latest for k in INPUTS):
            return
        q, qd = self._latest["joint_states"]
        pos, quat, vel, gyro = self._latest["odom"]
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
        now = self._now()
        self._last_tick = now
        self._assemble()
        decision = self.runtime.step(self.inputs, now)
        if decision.transition:
            old, new, reason = decision.transition
            self._report_transition(old, new, self._with_source(reason))
        if decision.waiting_for:
            self.get_logger().info(f"{self.runtime.mode.value}: waiting for {', '.join(decision.waiting_for)}",
                                   throttle_duration_sec=1.0)
        if decision.held:
            self.get_logger().warning(f"{self.runtime.mode.value}: holding the last targets, {decision.held}",
                                      throttle_duration_sec=1.0)
        if decision.q_des is not None:
            # stamped with the control period's sensor instant (gait_phase <- odom <- IMU
            # sample): the bridge sees the whole loop's latency, and lockstep paces physics by it
            stamp = wire.stamp_fields(self.inputs.received["gait_phase"])
            self.pub_targets.publish(self._targets_encoder.encode(*stamp, decision.q_des))
            self.published.counts.add("joint_targets", stamp[0] * 1_000_000_000 + stamp[1])
        self._publish_gated_command(now)  # after the targets: off the control path, with this tick's mode

    def close(self) -> None:
        """Stop the control thread, then log the final count (nothing is published after it)."""
        super().close()
        self.published.log_final()

    def _with_source(self, reason: str) -> str:
        topics = {name: reader.subscription.topic_name for name, reader in self._readers.items()}
        return with_stale_source(reason, topics,
                                 lambda topic: [i.node_name for i in self.get_publishers_info_by_topic(topic)])

    def _publish_gated_command(self, now: float) -> None:
        """The planner's command: zero unless walking; on change and every GATED_CMD_PERIOD."""
        walking = self.runtime.mode is Mode.WALKING
        vx, vy = (float(v) for v in (self._current_command() if walking else np.zeros(2)))
        if (vx, vy) == self._gated and now - self._gated_time < GATED_CMD_PERIOD:
            return
        self._gated, self._gated_time = (vx, vy), now
        gated = Twist()
        gated.linear.x, gated.linear.y = vx, vy
        self.pub_gated_cmd.publish(gated)

    def _watchdog(self) -> None:
        """A chain that stopped ticking the policy: tick once, which trips on the stale input."""
        if self.runtime.mode not in (Mode.STANDING, Mode.WALKING):
            return
        limit = self.runtime.limits.max_input_age
        if self._now() - self._last_tick > limit and self.inputs.received:
            self._tick()

    def _change(self, ok: bool, text: str, change: tuple[Mode, Mode] | None) -> None:
        if ok and change:
            self._report_transition(change[0], change[1], "requested")

    def _report_transition(self, old: Mode, new: Mode, reason: str) -> None:
        level = "error" if new is Mode.DAMPING and reason != "requested" else "ok"
        self.diag.report(level, f"{old.value} -> {new.value}: {reason}", state=new.value)
        if new is Mode.DAMPING and self._damp_client.service_is_ready():
            self._damp_client.call_async(Trigger.Request())

    def _on_request(self, name: str, response: Trigger.Response) -> Trigger.Response:
        ok, text, change = self.runtime.request(name)
        self._change(ok, text, change)
        response.success, response.message = ok, text
        return response


def main(args: list[str] | None = None) -> None:
    ros_io.run_node(PolicyNode, args)


if __name__ == "__main__":
    main()
