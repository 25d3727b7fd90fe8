"""The footstep planner node (`ros2 run lip_footstep_planner footstep_planner`).

Subscribes cmd_vel, odom and feet (from the estimator) and, optionally, the latched
height_map; publishes desired_steps, gait_phase and planner/markers (in that order, so a
policy triggered by gait_phase sees the matching steps, and the markers wait until the
control path has what it needs) and diagnostics on every state change.

States: "waiting" (no valid odom+feet yet), "walking" (planning), "stale" (odom or feet
older than odom_timeout: nothing is published but diagnostics). The gait clock starts
(t' = 0, step 0) when walking starts and restarts after a stale period; t is the node's
clock, so use_sim_time works.

trigger = "odom" (the graph's): plan once per odom message, the chain sensors -> estimator
-> planner -> policy, at the instant of the odom stamp; a control thread wakes on odom and
takes the newest feet (humanoid_common.control_path), and reports stale inputs when odom
stops for odom_timeout. trigger = "timer": plan at `rate` Hz on the node clock. Outputs
carry the planning instant as their stamp; planner/markers go out at most MARKER_RATE Hz
and only while someone subscribes (RViz).

CoM: base position from odom plus a constant CoM offset (base frame, the model's CoM at
q_ref); velocity: odom's twist (odom frame, per the contract) plus omega x offset.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.time import Time
from std_msgs.msg import Float32MultiArray

from humanoid_common import contract, wire
from humanoid_common.control_path import ControlPathNode, SampleReader, TriggerLoop, locked
from humanoid_common.publish_counts import PublishCounts, PublishReporter
from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import (
    Diagnostics,
    check_ranges,
    declare_table,
    make_publisher,
    make_subscription,
    run_node,
    stamp_to_sec,
)
from humanoid_common.throttle import KindThrottle
from lip_footstep_planner import ros_convert, speed_feedback
from lip_footstep_planner.command import CommandFilter, CommandLimits
from lip_footstep_planner.gait import GaitState, gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig, StepPlan
from lip_footstep_planner.terrain import Terrain, TerrainConfig, place_on_terrain

REPLAN_MODES = ("step_start", "every_tick")
TRIGGERS = ("timer", "odom")
WARN_PERIOD = 1.0  # s, throttle of repeated warnings of one kind
MARKER_RATE = 10.0  # Hz: planner/markers are for a person watching, not for the control loop

# name: default (the YAML in config/ repeats these; the declared type follows the default)
PARAMETERS: dict[str, Any] = {
    "replan_mode": "every_tick", "offset_timing": "step_start",
    "measured_height": True, "nominal_com_height": 0.58, "min_com_height": 0.3, "max_com_height": 1.0,
    "min_speed": 0.2, "max_speed": 2.0, "reject_speed": 10.0, "min_separation": 0.2, "max_step_length": 1.0,
    "cmd_timeout": 0.5, "cmd_deceleration": 4.0, "odom_timeout": 0.2, "trigger": "timer", "rate": 100.0,
    "frame_id": contract.FRAME_ODOM,
    "use_height_map": True, "foot_radius": 0.08, "max_height_difference": 0.05, "max_terrain_shift": 0.4,
    "max_height_map_cells": 1_000_000, "max_stamp_lead": 0.02,
    **speed_feedback.PARAMETERS,
}
# name: (description, lower bound or None) of each of PARAMETERS, for its ParameterDescriptor
# (config/lip_footstep_planner.yaml says why); no upper bounds: the validation sets none
DESCRIPTIONS: dict[str, tuple[str, float | None]] = {
    "replan_mode": ("every_tick: replan each tick (rough terrain, hardware) | step_start: once per step (training)",
                    None),
    "offset_timing": ("b_x, b_y of eq. 9 at dT = T_s (step_start) or at the current dT (remaining)", None),
    "measured_height": ("true: z_0 = measured CoM height above the support foot; false: nominal_com_height", None),
    "nominal_com_height": ("m, CoM height z_0 of omega_0 = sqrt(g / z_0) when measured_height is false", 0.0),
    "min_com_height": ("m, lower clamp of the measured z_0", 0.0),
    "max_com_height": ("m, upper clamp of the measured z_0", 0.0),
    "min_speed": ("m/s: slower commands step in place", 0.0),
    "max_speed": ("m/s: faster commands are clamped to this speed", 0.0),
    "reject_speed": ("m/s: faster commands are absurd and rejected (the previous command stays)", 0.0),
    "min_separation": ("m, least horizontal distance of the swing target from the stance foot", 0.0),
    "max_step_length": ("m, largest horizontal distance of the swing target from the stance foot", 0.0),
    "cmd_timeout": ("s without cmd_vel before the command decays to zero", 0.0),
    "cmd_deceleration": ("m/s^2, decay rate of the command after cmd_timeout", 0.0),
    "odom_timeout": ("s: odom or feet older than this stop the desired steps", 0.0),
    "trigger": ("odom: plan once per odom message (the chain) | timer: plan at rate Hz", None),
    "rate": ("Hz, planning rate of trigger timer", 0.0),
    "frame_id": ("frame of odom, feet and everything published", None),
    "use_height_map": ("place targets on the height_map topic's terrain (false: flat ground)", None),
    "foot_radius": ("m, radius of the footprint disc checked for flatness", 0.0),
    "max_height_difference": ("m, largest max - min height over the footprint of a flat cell", 0.0),
    "max_terrain_shift": ("m, farthest a target moves to the nearest flat cell", 0.0),
    "max_height_map_cells": ("cells: a larger height_map is refused with a logged reason", 1),
    "max_stamp_lead": ("s: odom or feet stamped further ahead of the node clock are refused", 0.0),
    "speed_integral_gain": ("1/s, gain k_i of the integral speed feedback (0: off, the paper's planner)", 0.0),
    "speed_max_error": ("m/s, clip of the speed error the feedback integrates", 0.0),
    "speed_max_correction": ("m/s, largest |correction| added to the planned speed", 0.0),
    "speed_reset_change": ("m/s: a command this far from the one the correction was built for restarts it", 0.0),
    "speed_settle_time": ("s a command is held before its speed error is integrated", 0.0),
}


class PlannerNode(ControlPathNode):
    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (cli_args, context, parameter_overrides): the
        single-process graph and in-process tests."""
        super().__init__("footstep_planner", **node_options)
        p = declare_table(self, PARAMETERS, DESCRIPTIONS)
        self._validate(p)
        self.frame_id: str = p["frame_id"]
        robot = load_robot_config()  # T_s and w_hat: one definition, the robot's, that the policy was trained for
        self.planner_config = PlannerConfig(
            step_duration=robot.step_duration, step_width=robot.step_width, nominal_com_height=p["nominal_com_height"],
            measured_height=p["measured_height"], min_com_height=p["min_com_height"],
            max_com_height=p["max_com_height"], min_speed=p["min_speed"], max_speed=p["max_speed"],
            min_separation=p["min_separation"], max_step_length=p["max_step_length"],
            replan=p["replan_mode"] == "every_tick", offset_timing=p["offset_timing"],
            speed_feedback=speed_feedback.config_from_parameters(p),
        )
        self.terrain_config = TerrainConfig(p["foot_radius"], p["max_height_difference"], p["max_terrain_shift"])
        self.command = CommandFilter(CommandLimits(p["max_speed"], p["reject_speed"], p["cmd_timeout"],
                                                   p["cmd_deceleration"]))
        check_ranges(self)  # after the validation above, whose messages say why
        self.com_offset = robot.com_offset  # the CoM of eq. 2-7 is the base origin plus this, rotated
        self.odom_timeout: float = p["odom_timeout"]
        self.max_stamp_lead: float = p["max_stamp_lead"]  # s: odom and feet stamped later are refused
        self.refused_ahead: dict[str, int] = {}
        self.planner: FootstepPlanner | None = None
        self.terrain: Terrain | None = None
        self.base: ros_convert.BaseState | None = None
        self.feet: tuple[np.ndarray, np.ndarray] | None = None
        self.odom_time = self.feet_time = -np.inf
        self.start_time = 0.0
        self.state = "waiting"
        self._warnings = KindThrottle(WARN_PERIOD)
        self.diagnostics = Diagnostics(self, "planner")
        self.pub_steps = make_publisher(self, "desired_steps")
        self.pub_markers = make_publisher(self, "planner/markers")
        self.pub_phase = make_publisher(self, "gait_phase")
        self._steps_encoder = wire.pose_array_encoder(len(contract.FEET), self.frame_id)
        self._phase_encoder = wire.gait_phase_encoder()
        self.trigger: str = p["trigger"]
        self.lock = threading.Lock()
        # what a bag of the run is checked against: the publisher's own count (publish_counts)
        self.published = PublishReporter(self, PublishCounts(("desired_steps", "gait_phase")), self.lock)
        self._next_markers = -np.inf
        self._odom_reader = SampleReader(self, "odom")
        self._feet_reader = SampleReader(self, "feet")
        self._converted: dict[str, Any] = {}
        make_subscription(self, "cmd_vel", locked(self.lock, self._on_cmd_vel))
        if p["use_height_map"]:
            make_subscription(self, "height_map", self._on_height_map)
        self.control_loop: TriggerLoop | None = None
        if self.trigger == "timer":
            self.create_timer(1.0 / p["rate"], locked(self.lock, self.tick))
        else:
            self.control_loop = TriggerLoop(self, [(self._odom_reader, self._on_odom)], self.lock, "planner",
                                     on_idle=self._watchdog, idle_period=self.odom_timeout)
        self.diagnostics.report("ok", f"waiting for odom and feet (trigger {self.trigger}, {p['replan_mode']})")
        if self.control_loop is not None:
            self.control_loop.start()

    @staticmethod
    def _validate(p: dict[str, Any]) -> None:
        """ValueError naming the first bad parameter (the dataclasses check the rest)."""
        if p["replan_mode"] not in REPLAN_MODES:
            raise ValueError(f"replan_mode {p['replan_mode']!r} not in {REPLAN_MODES}")
        if p["trigger"] not in TRIGGERS:
            raise ValueError(f"trigger {p['trigger']!r} not in {TRIGGERS}")
        for name in ("nominal_com_height", "rate", "odom_timeout", "max_step_length",
                     "max_height_map_cells"):
            if not (np.isfinite(p[name]) and p[name] > 0.0):
                raise ValueError(f"parameter {name} must be positive, got {p[name]}")
        if not 0.0 <= p["min_speed"] < p["max_speed"]:
            raise ValueError("need 0 <= min_speed < max_speed")
        if not 0.0 <= p["min_separation"] < p["max_step_length"]:
            raise ValueError("need 0 <= min_separation < max_step_length")
        if not p["frame_id"]:
            raise ValueError("frame_id must not be empty")
        if not (np.isfinite(p["max_stamp_lead"]) and p["max_stamp_lead"] > 0.0):
            raise ValueError(f"parameter max_stamp_lead must be positive, got {p['max_stamp_lead']}")

    # --- inputs ----------------------------------------------------------------------------
    def now(self) -> float:
        """Node clock time, s (sim time under use_sim_time)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, key: str, message: str) -> None:
        """A warning and diagnostics entry, at most once per WARN_PERIOD per key."""
        if self._warnings.due(key, time.monotonic()):
            self.diagnostics.report("warn", message)

    def _on_cmd_vel(self, msg: Twist) -> None:
        values = (msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z)
        reason = self.command.receive(values, self.now())
        if reason is not None:
            self._warn(f"cmd_vel {reason.split()[0]}", f"cmd_vel rejected: {reason}")  # throttled per kind

    def _on_odom(self, msg: Odometry) -> None:
        """Control thread: one odom message, one tick at its stamp (feet of it were sent first);
        an odom stamped ahead of the clock is refused (never planned at, never converted)."""
        stamp = stamp_to_sec(msg.header.stamp)
        if self._ahead("odom", stamp):
            self._converted["odom"] = msg
            return
        self.tick(stamp)

    def _ahead(self, name: str, stamp: float) -> bool:
        """Is a sample stamped more than max_stamp_lead ahead of the node clock? (warned)"""
        lead = stamp - self.now()
        if lead <= self.max_stamp_lead:
            return False
        self.refused_ahead[name] = self.refused_ahead.get(name, 0) + 1
        self._warn(f"{name} ahead", f"{name} rejected: stamped {lead:.3f} s ahead of the clock "
                                    f"(max_stamp_lead {self.max_stamp_lead:g} s; {self.refused_ahead[name]} so far)")
        return True

    def _refresh_inputs(self) -> None:
        """Convert the newest odom and feet once each; a rejected one keeps the last valid."""
        for name, reader in (("odom", self._odom_reader), ("feet", self._feet_reader)):
            msg = reader.latest()
            if msg is None or msg is self._converted.get(name):
                continue
            self._converted[name] = msg
            if self._ahead(name, stamp_to_sec(msg.header.stamp)):
                continue
            try:
                if name == "odom":
                    self.base = ros_convert.base_state(msg, self.com_offset, self.frame_id)
                else:
                    self.feet = ros_convert.feet_state(msg, self.frame_id)
            except ValueError as err:
                self._warn(name, f"{name} rejected: {err}")
                continue
            if name == "odom":
                self.odom_time = stamp_to_sec(msg.header.stamp)
            else:
                self.feet_time = stamp_to_sec(msg.header.stamp)

    def _on_height_map(self, msg: Float32MultiArray) -> None:
        """Executor thread: the map is analysed outside the lock, so the control thread plans on;
        a map of more than max_height_map_cells cells is refused before any work (the analysis
        grows with the cells, and this process's control thread shares its interpreter)."""
        cells = math.prod(d.size for d in msg.layout.dim) if msg.layout.dim else len(msg.data)
        limit = int(self.get_parameter("max_height_map_cells").value)
        if cells > limit or len(msg.data) > limit + msg.layout.data_offset:
            with self.lock:
                self._warn("height_map", f"height_map rejected (previous map kept): {cells} cells, "
                                         f"{len(msg.data)} values; max_height_map_cells is {limit}")
            return
        try:
            terrain = Terrain(ros_convert.height_map(msg), self.terrain_config)
        except ValueError as err:
            with self.lock:
                self._warn("height_map", f"height_map rejected (previous map kept): {err}")
            return
        with self.lock:
            self._set_terrain(terrain)

    def _set_terrain(self, terrain: Terrain) -> None:
        self.terrain = terrain
        self.diagnostics.report("ok", "height map received", rows=terrain.map.shape[0], cols=terrain.map.shape[1],
                                resolution=terrain.map.resolution, flat_cells=int(terrain.flat.sum()))

    # --- state -----------------------------------------------------------------------------
    def _stale_reason(self, now: float) -> str | None:
        for what, stamp in (("odom", self.odom_time), ("feet", self.feet_time)):
            if now - stamp > self.odom_timeout:
                return f"{what} missing" if not np.isfinite(stamp) else f"{what} stale ({now - stamp:.3f} s old)"
        return None

    def _watchdog(self) -> None:
        self._refresh_inputs()
        reason = self._stale_reason(self.now())
        if reason is not None and self.state == "walking":
            self.state = "stale"
            self.diagnostics.report("error", f"{reason}: desired steps stopped", timeout=self.odom_timeout)

    def _start_walking(self, now: float) -> None:
        assert self.base is not None and self.feet is not None
        self.planner = FootstepPlanner(self.planner_config, batch=1)
        feet, feet_yaw = self.feet
        # targets start at the feet (the first stance foot's desired step is where it stands);
        # stepping in place keeps the robot's heading
        self.planner.reset(np.ones(1, bool), feet[None], feet_yaw[None], self.base.yaw)
        self.start_time = now
        self.state = "walking"
        self.diagnostics.report("ok", "walking: gait clock started", start_time=now)

    # --- planning --------------------------------------------------------------------------
    def tick(self, at: float | None = None) -> None:
        """One planner update at time `at` (s; the node clock when None) and its messages,
        or a stale report."""
        self._refresh_inputs()
        now = self.now() if at is None else at
        if self._stale_reason(now) is not None:
            self._watchdog()
            return
        if self.state != "walking":
            self._start_walking(now)
        assert self.base is not None and self.feet is not None and self.planner is not None
        gait = gait_state(np.array([now - self.start_time]), self.planner_config.step_duration)
        feet = self.feet[0]
        command = self.command.value(now)
        plan = self.planner.update(gait, self.base.com[None], self.base.com_vel[None], feet[None], command[None])
        plan, _ = place_on_terrain(plan, gait.swing_foot, self.terrain)
        self._publish(now, gait, plan, command)

    def _publish(self, now: float, gait: GaitState, plan: StepPlan, command: np.ndarray) -> None:
        """desired_steps, then gait_phase (the policy's trigger), stamped now (s); then the markers."""
        targets, headings = plan.targets[0], plan.headings[0]
        poses = (wire.yaw_pose(targets[k], float(headings[k])) for k in range(len(contract.FEET)))
        stamp = wire.stamp_fields(now)
        stamp_ns = stamp[0] * 1_000_000_000 + stamp[1]
        self.pub_steps.publish(self._steps_encoder.encode(*stamp, *poses))
        self.published.counts.add("desired_steps", stamp_ns)
        swing = int(gait.swing_foot[0])
        stance = gait.stance_mask[0]
        values = {
            "stamp": now, "phase": gait.phase[0], "contact_schedule": gait.contact[0], "swing_foot": swing,
            "step_index": gait.step_index[0], "remaining_time": gait.remaining[0],
            "step_duration": gait.step_duration, "right_stance": stance[0], "left_stance": stance[1],
        }
        self.pub_phase.publish(self._phase_encoder.encode(contract.encode_gait_phase(values)))
        self.published.counts.add("gait_phase", stamp_ns)
        self._publish_markers(now, plan, swing, command)  # after the policy's trigger: off the control path

    def _publish_markers(self, now: float, plan: StepPlan, swing: int, command: np.ndarray) -> None:
        """RViz markers at MARKER_RATE, only while someone subscribes."""
        if now < self._next_markers or self.pub_markers.get_subscription_count() == 0:
            return
        assert self.base is not None
        self._next_markers = now + 1.0 / MARKER_RATE
        targets, headings = plan.targets[0], plan.headings[0]
        marks = ros_convert.markers(targets, headings, swing, plan.final_icp[0], float(targets[1 - swing, 2]),
                                    self.base.com, command)
        stamp = Time(nanoseconds=round(now * 1e9)).to_msg()
        for m in marks.markers:
            m.header.stamp, m.header.frame_id = stamp, self.frame_id
        self.pub_markers.publish(marks)

    def close(self) -> None:
        """Stop the control thread, then log the final counts (nothing is published after it)."""
        super().close()
        self.published.log_final()


def main(args: list[str] | None = None) -> None:
    run_node(PlannerNode, args)


if __name__ == "__main__":
    main()
