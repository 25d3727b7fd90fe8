"""`ros2 run mujoco_sim_bridge sim_bridge`: the simulator behind the bridge interface (thin node).

Timing modes (parameter timing_mode):
  realtime  a physics thread steps to match the wall clock and publishes the sensors at
            sensor_rate, stamped with the system clock as a hardware driver does (the
            graph runs on wall time: no /clock); it takes the newest joint_targets before
            each physics batch; the real-time factor is reported once a second.
  fast      a loop steps as fast as it can, publishing every 1/sensor_rate of sim time and
            serving callbacks every policy period.
  lockstep  each joint_targets message advances one policy period (10 physics steps) and
            the sensors are published at its end; when no message comes for
            lockstep_timeout wall seconds the simulation carries on one period per timer
            tick (the watchdog puts it into damping), so a dead policy never freezes it.
            While the robot is held (no target yet) it advances one period per
            lockstep_timeout, so the graph can start however slow the machine is.

Actuation (parameter actuation):
  internal_pd   the MJCF's actuators run the joint PD from joint_targets (the default).
  can_emulator  hardware in the loop (motor_coupling.py): emulated motor controllers on
                the emulator side of the motor map's CAN buses compute the torques and a
                thread steps physics: at 1 kHz of wall time (realtime, sensors stamped
                with the system clock like a hardware driver's), or per command cycle of
                the bus (lockstep: one bridge period of physics per cycle, held at the
                policy's last joint_targets stamp plus one period; sim-time stamps). No
                joint_states and no bridge/damp: motor_bridge owns those, as on the
                robot; joint_targets are read (lockstep) only for their stamps. The
                harness lets go on sim/release.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
import threading
import time
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common import contract, ros_io
from humanoid_common.control_path import SampleReader
from humanoid_common.robot import load_robot_config
from humanoid_common.scheduling import raise_process_priority
from humanoid_common.throttle import KindThrottle
from mujoco_sim_bridge import messages
from mujoco_sim_bridge.config import PARAMETER_DEFAULTS, PARAMETER_DESCRIPTIONS, NodeConfig, node_config_from_params
from mujoco_sim_bridge.recording import save_recording
from mujoco_sim_bridge.simulator import ModelLoadError, SimState, Simulator, TargetError

_LEVEL = {SimState.HELD: "ok", SimState.RUNNING: "ok", SimState.DAMPING: "warn", SimState.FALLEN: "error"}
_WARN_PERIOD = 1.0  # s between repeated warnings about bad input
_MAX_CATCH_UP = 0.05  # s of sim time one realtime tick may step before it gives up catching up
_MIN_SLEEP = 0.0002  # s the physics thread sleeps per sensor period even when behind
_FAST_SPIN_PERIOD = 0.005  # s of wall time between executor passes in fast mode
_RECORD_PERIOD = 1.0 / 30.0  # s of sim time between recorded frames


class SimBridgeNode(Node):
    """Owns one Simulator; publishes its state, takes targets and commands."""

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (cli_args, context, parameter_overrides): the
        single-process graph and in-process tests."""
        super().__init__("sim_bridge", **node_options)
        self.cfg: NodeConfig = node_config_from_params(self._declare_parameters())
        self.robot = load_robot_config()
        self.sim = Simulator(self.robot, self.cfg.sim)
        ros_io.check_ranges(self)  # after the validation above, whose messages say why
        self._index = {n: i for i, n in enumerate(self.robot.joint_names)}
        # can_emulator: the emulator thread steps the simulation; everything else touching
        # self.sim (services, pushes, viewer) holds its lock. internal_pd: one thread, no lock.
        self._hil: Any = None
        self._sim_lock: AbstractContextManager[Any] = contextlib.nullcontext()
        self._hil_steps = 0
        self._last_target_stamp = -1.0  # s of sim time (lockstep hardware in the loop: pacing)
        self._last_target_wall = time.monotonic()
        self._physics_thread: threading.Thread | None = None
        self._target_ages: list[float] = []  # s, realtime: receipt - stamp of each joint_targets
        self._target_reader: SampleReader | None = None
        if self.cfg.actuation == "can_emulator":
            self._hil = self._make_hil()
            self._sim_lock = self._hil.lock
        elif self.cfg.timing_mode == "realtime":
            self._sim_lock = threading.Lock()  # the physics thread steps; services and pushes wait
        outputs = ["joint_states", "imu/data", "ground_truth/odom", "ground_truth/feet",
                   "ground_truth/contacts", "height_map"]
        if self.cfg.timing_mode != "realtime":
            outputs.append("clock")  # simulated time differs from the wall clock only here
        if self._hil is not None:
            outputs.remove("joint_states")  # motor_bridge publishes them (only one node may)
        self._pubs = {name: ros_io.make_publisher(self, name) for name in outputs}
        self.diag = ros_io.Diagnostics(self, "simulation")
        self._warnings = KindThrottle(_WARN_PERIOD)
        self._reported: tuple[SimState, str] | None = None
        self._next_gt = 0.0
        self._next_record = 0.0
        self._recorded: list[tuple[float, np.ndarray]] = []
        self._viewer: Any = None
        # encoded to bytes: rclpy's conversion of a message costs more than a physics step
        self._sensor_encoders = messages.SensorEncoders(self.robot.joint_names)

        if self._hil is None and self.cfg.timing_mode == "realtime":
            self._target_reader = SampleReader(self, "joint_targets")  # taken by the physics thread
        elif self._hil is None:
            # lockstep: every message is handled, in order (each valid one advances a period, each
            # refused one is logged): with a queue of one, a target arriving while physics steps
            # would replace the one before it unseen, a refused one too
            ros_io.make_subscription(self, "joint_targets", self._on_targets, depth=contract.RELIABLE_WRITER_DEPTH)
        elif self.cfg.timing_mode == "lockstep":
            ros_io.make_subscription(self, "joint_targets", self._on_hil_target)
        ros_io.make_subscription(self, "sim/push", self._on_push)
        self.create_service(Trigger, "sim/release", self._srv(self.sim.release, "released"))
        self.create_service(Trigger, "sim/reset",
                            self._srv(self.sim.reset, "reset to the harness at q_ref, held until sim/release"))
        if self._hil is None:
            self.create_service(Trigger, "bridge/damp", self._srv(self.sim.damp, "damping (until sim/reset)"))

        self._pubs["height_map"].publish(messages.height_map_msg(self.sim.terrain))
        self._report_state()
        self._start_timing()
        self._start_viewer()
        self.publish_sensors()
        if self._hil is not None:
            self._hil.start()  # after the first publish: from here on only its thread steps the sim
        if self._physics_thread is not None:
            self._physics_thread.start()

    def _make_hil(self) -> Any:
        """The coupled motor emulator on the emulator side of the motor map's buses (not started)."""
        from motor_bridge.motor_map import bridge_rate, load_motor_map
        from motor_bridge.runner import Pacing
        from mujoco_sim_bridge.motor_coupling import HilLoop, check_emulated_buses

        path = Path(self.cfg.motor_config_file) if self.cfg.motor_config_file else None
        mmap = load_motor_map(path, self.robot)
        check_emulated_buses(mmap)
        pacing = None
        if self.cfg.timing_mode == "lockstep":
            rate = bridge_rate(path)
            pacing = Pacing(steps_per_cycle=max(1, round(1.0 / (rate * self.robot.physics_dt))),
                            frames_per_cycle=len(mmap.motors), may_step=self._hil_may_step,
                            idle_timeout=self.cfg.lockstep_timeout, idle_steps=self.sim.steps_per_policy)
        try:
            hil = HilLoop(self.sim, mmap, after_step=self._after_hil_step, pacing=pacing)
        except Exception as err:  # can.CanError or OSError: a port taken, an interface missing
            raise ValueError(f"cannot open the emulator side of the CAN buses {sorted(mmap.buses)}: {err}") from err
        self.get_logger().info(
            f"actuation can_emulator: {len(mmap.motors)} emulated motors on "
            + ", ".join(f"{b.name}={b.interface}:{b.channel} (mirrored)" for b in mmap.buses.values()))
        return hil

    # --- parameters -------------------------------------------------------------------
    def _declare_parameters(self) -> dict[str, Any]:
        # dynamic typing: `-p sensor_rate:=1000` (an int) is fine; node_config_from_params
        # converts and validates every value and names the bad one (a range applies to a value
        # of its default's type: an int rate is checked by the validation alone)
        return ros_io.declare_table(self, PARAMETER_DEFAULTS, PARAMETER_DESCRIPTIONS, dynamic_typing=True)

    # --- timing -----------------------------------------------------------------------
    def _start_timing(self) -> None:
        # The bridge makes sim time, so its timers run on the wall clock: with use_sim_time
        # (as the graph launches every node) a sim-time timer would wait for the /clock it
        # is supposed to produce.
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        mode = self.cfg.timing_mode
        self._wall0, self._sim0 = time.monotonic(), self.sim.time
        self._rtf_wall, self._rtf_sim = self._wall0, self.sim.time
        self._steps_per_publish = max(1, round(1.0 / (self.cfg.sensor_rate * self.robot.physics_dt)))
        if self._hil is not None:  # the emulator thread paces physics; only the rate report here
            self.create_timer(1.0 / contract.DIAGNOSTICS_RATE, self._report_rate, clock=self._wall)
        elif mode == "realtime":
            self._physics_thread = threading.Thread(target=self._realtime_loop, name="physics", daemon=True)
            self.create_timer(1.0 / contract.DIAGNOSTICS_RATE, self._report_rate, clock=self._wall)
        elif mode == "lockstep":
            self._last_target_wall = time.monotonic()
            self.create_timer(self.robot.policy_dt, self._lockstep_watch, clock=self._wall)
        self.get_logger().info(f"timing mode {mode}, terrain {self.cfg.sim.terrain.kind}, robot held in the harness")

    def _realtime_loop(self) -> None:
        """Physics thread: every sensor period of wall time, the newest target, then physics
        up to the wall clock and the sensors. Sleeping in a thread costs a fraction of what an
        executor timer does at 500 Hz."""
        period = 1.0 / self.cfg.sensor_rate
        deadline = time.monotonic()
        try:
            while rclpy.ok(context=self.context) and self._physics_thread is not None:
                deadline += period
                delay = deadline - time.monotonic()
                if delay < -_MAX_CATCH_UP:
                    deadline = time.monotonic()  # fell far behind: catch up from now, not in a burst
                # always some sleep: a physics thread that is behind must not starve the
                # graph's other nodes (they run at the same raised priority)
                time.sleep(max(delay, _MIN_SLEEP))
                with self._sim_lock:
                    self._take_targets()
                    self._realtime_tick()
        except Exception:
            if rclpy.ok(context=self.context):
                raise
            # SIGINT/SIGTERM shut the context down under this thread: a normal stop

    def _take_targets(self) -> None:
        assert self._target_reader is not None
        msg = None
        while (newer := self._target_reader.take()) is not None:
            msg = newer
            # targets carry the stamp of their period's sensor sample: the whole loop's latency
            self._target_ages.append(self.get_clock().now().nanoseconds * 1e-9 - ros_io.stamp_to_sec(msg.header.stamp))
        if msg is not None:
            self._on_targets(msg)

    def _realtime_tick(self) -> None:
        target = self._sim0 + (time.monotonic() - self._wall0)
        steps = int((target - self.sim.time) / self.robot.physics_dt + 1e-9)
        max_steps = int(_MAX_CATCH_UP / self.robot.physics_dt)
        if steps > max_steps:
            # too slow to keep up: run behind rather than spiral (the RTF report shows it)
            self._wall0 += (steps - max_steps) * self.robot.physics_dt
            steps = max_steps
        if steps > 0:
            self.advance(steps)

    def _report_rate(self) -> None:
        now = time.monotonic()
        rtf = (self.sim.time - self._rtf_sim) / max(now - self._rtf_wall, 1e-9)
        self._rtf_wall, self._rtf_sim = now, self.sim.time
        extra: dict[str, Any] = {} if self._hil is None else {
            "actuation": "can_emulator", "frames_served": self._hil.loop.frames,
            "dropped_steps": self._hil.loop.dropped_steps, "reply_send_errors": self._hil.loop.send_errors}
        with self._sim_lock:
            ages, self._target_ages = self._target_ages, []
        if ages:
            ms = 1e3 * np.array(ages)
            extra.update(targets_received=len(ages), target_age_median_ms=f"{np.median(ms):.2f}",
                         target_age_p99_ms=f"{np.percentile(ms, 99):.2f}", target_age_max_ms=f"{ms.max():.2f}")
        self.diag.report(_LEVEL[self.sim.state], f"{self.sim.state.value}, real-time factor {rtf:.2f}",
                         state=self.sim.state.value, sim_time=f"{self.sim.time:.3f}", real_time_factor=f"{rtf:.3f}",
                         **extra)

    def _lockstep_watch(self) -> None:
        # no joint_targets for lockstep_timeout: carry on at one period per tick (about real time)
        if time.monotonic() - self._last_target_wall < self.cfg.lockstep_timeout:
            return
        if self.sim.state is SimState.HELD:
            # Nobody drives the robot yet: one period per timeout, not per tick. At real-time
            # pace a loaded machine lets /clock run ahead of the estimator -> planner chain,
            # and the policy's first tick would find its inputs stale (50 ms) and trip.
            self._last_target_wall = time.monotonic()
        self.advance(self.sim.steps_per_policy)

    def run_fast(self, executor: SingleThreadedExecutor, duration: float | None = None) -> None:
        """As fast as possible, for duration wall seconds or until shutdown.

        Callbacks (targets, services) are served every policy period of sim time, but at
        most every _FAST_SPIN_PERIOD of wall time: one executor pass costs as much as
        several physics steps on this machine.
        """
        end = time.monotonic() + duration if duration is not None else float("inf")
        last_spin = 0.0
        while rclpy.ok(context=self.context):
            now = time.monotonic()
            if now >= end:
                return
            if now - last_spin >= _FAST_SPIN_PERIOD:
                executor.spin_once(timeout_sec=0.0)
                last_spin = now
            for _ in range(max(1, self.sim.steps_per_policy // self._steps_per_publish)):
                self.advance(self._steps_per_publish)

    def _after_hil_step(self) -> None:
        """Emulator thread, under the sim lock, after each physics step: publish at sensor_rate."""
        self._hil_steps += 1
        if self._hil_steps % self._steps_per_publish == 0:
            try:
                self.publish_sensors()
                self._report_state()
            except Exception:
                if rclpy.ok(context=self.context):
                    raise
                # SIGINT/SIGTERM shut the context down under this thread: a normal stop

    def _on_hil_target(self, msg: JointState) -> None:
        """Lockstep hardware in the loop: a target's stamp lets physics run one period past it."""
        self._last_target_stamp = max(self._last_target_stamp, msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        self._last_target_wall = time.monotonic()

    def _hil_may_step(self) -> bool:
        """Emulator thread: may a command cycle advance physics? Not past the policy's last
        target plus one period; after lockstep_timeout of silence from a released robot's
        policy, yes (a dead policy must not freeze the simulation, as in lockstep)."""
        if self.sim.time + 1e-9 < self._last_target_stamp + self.robot.policy_dt:
            return True
        silent = time.monotonic() - self._last_target_wall >= self.cfg.lockstep_timeout
        return silent and self.sim.state is not SimState.HELD

    def _wall_stamp(self) -> Any:
        """System time (what the node clock gives without use_sim_time, as the can graph runs)."""
        return self.get_clock().now().to_msg()

    def advance(self, steps: int) -> None:
        """Step physics, publish, report state changes."""
        self.sim.step(steps)
        self.publish_sensors()
        self._report_state()

    # --- publishing -------------------------------------------------------------------
    def publish_sensors(self) -> None:
        t = self.sim.time
        stamp = messages.sim_stamp(t)
        if "clock" in self._pubs:
            self._pubs["clock"].publish(messages.clock_msg(stamp))
        else:
            # real time runs on wall time like the robot: stamp the sensors the way a hardware
            # driver does (the estimator checks imu against joint_states stamps)
            stamp = self._wall_stamp()
        if "joint_states" in self._pubs:  # not with can_emulator: motor_bridge publishes them
            self._pubs["joint_states"].publish(self._sensor_encoders.joint_state(self.sim.joint_state(), stamp))
        self._pubs["imu/data"].publish(self._sensor_encoders.imu(self.sim.imu(), stamp))
        if t + 1e-9 >= self._next_gt and self._ground_truth_wanted():
            self._next_gt = t + 1.0 / self.cfg.ground_truth_rate
            gt = self.sim.ground_truth()
            self._pubs["ground_truth/odom"].publish(messages.odom_msg(gt, stamp))
            self._pubs["ground_truth/feet"].publish(messages.feet_msg(gt, stamp))
            self._pubs["ground_truth/contacts"].publish(messages.contacts_msg(gt, stamp))
        if self.cfg.record_path and t + 1e-9 >= self._next_record:
            self._next_record = t + _RECORD_PERIOD
            self._recorded.append((t, self.sim.data.qpos.copy()))

    def _ground_truth_wanted(self) -> bool:
        """Ground truth costs three messages per period: only when someone listens."""
        return any(self._pubs[name].get_subscription_count() > 0
                   for name in ("ground_truth/odom", "ground_truth/feet", "ground_truth/contacts"))

    def _report_state(self) -> None:
        now = (self.sim.state, self.sim.reason)
        if now != self._reported:
            self._reported = now
            self.diag.report(_LEVEL[now[0]], f"{now[0].value}: {now[1]}", state=now[0].value,
                             reason=now[1], sim_time=f"{self.sim.time:.3f}")

    def _warn(self, kind: str, message: str) -> None:
        """Throttled warning plus a diagnostics entry, at most once per _WARN_PERIOD per kind."""
        if self._warnings.due(kind, time.monotonic()):
            self.diag.report("warn", message, input=kind)

    # --- inputs -----------------------------------------------------------------------
    def _on_targets(self, msg: JointState) -> None:
        try:
            q = ros_io.joint_vector(msg, "position", self._index, self.robot.num_joints)
            self.sim.set_targets(q)
        except (ValueError, TypeError, TargetError) as err:
            # a refused target is no command: in lockstep it advances no physics either
            self._warn("joint_targets", f"joint_targets rejected, keeping the last valid: {err}")
            return
        self._report_state()
        if self.cfg.timing_mode == "lockstep":
            self._last_target_wall = time.monotonic()
            self.advance(self.sim.steps_per_policy)

    def _on_push(self, msg: Any) -> None:
        try:
            with self._sim_lock:
                self.sim.push([msg.x, msg.y, msg.z])
            self.get_logger().info(f"push: base velocity change ({msg.x:.2f}, {msg.y:.2f}, {msg.z:.2f}) m/s")
        except ValueError as err:
            self._warn("sim/push", f"sim/push rejected: {err}")

    def _srv(self, action: Any, what: str) -> Any:
        def handle(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            with self._sim_lock:
                action()
                self._report_state()
            response.success, response.message = True, f"{what}; state {self.sim.state.value}"
            return response

        return handle

    # --- viewing and shutdown ---------------------------------------------------------
    def _start_viewer(self) -> None:
        if not self.cfg.viewer:
            return
        if not os.environ.get("DISPLAY"):
            self.get_logger().warning("viewer requested but no DISPLAY: running headless")
            return
        import mujoco.viewer

        self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
        self.create_timer(1.0 / 30.0, self._sync_viewer, clock=self._wall)

    def _sync_viewer(self) -> None:
        # the window may have been closed by the user; the simulation carries on headless
        if self._viewer is not None and self._viewer.is_running():
            with self._sim_lock:
                self._viewer.sync()

    def close(self) -> None:
        thread, self._physics_thread = self._physics_thread, None
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            thread.join(timeout=1.0)
        if self._hil is not None:
            self._hil.close()
        if self._viewer is not None:
            self._viewer.close()
        if self.cfg.record_path and self._recorded:
            times, qpos = zip(*self._recorded, strict=True)
            save_recording(self.cfg.record_path, np.array(times), np.array(qpos), self.cfg.sim.terrain)
            self.get_logger().info(f"recorded {len(times)} frames to {self.cfg.record_path}")


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    try:
        node = SimBridgeNode()
        priority_problem = raise_process_priority()  # every thread the node started; later ones inherit it
    except (ModelLoadError, *ros_io.CONFIGURATION_ERRORS) as err:  # say which, exit non-zero
        print(f"sim_bridge: cannot start: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)  # as ros_io.run_node
    ros_io.refuse_parameter_changes(node)
    ros_io.log_scheduling(node, priority_problem)
    gc.freeze()  # as ros_io.run_node: no full collection over the start-up heap mid-run
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if node.cfg.timing_mode == "fast":
            node.run_fast(executor)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # SIGTERM shut the context down while a callback was publishing: a normal stop
    finally:
        node.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
