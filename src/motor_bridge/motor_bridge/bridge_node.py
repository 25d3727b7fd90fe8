"""`ros2 run motor_bridge motor_bridge`: joint_targets -> MIT-protocol CAN frames -> joint_states.

Thin node: parameters, one python-can bus per channel, a CAN thread running
runner.BridgeLoop at `rate`, the four Trigger services and diagnostics. The logic lives
in state_machine.BridgeCore (pure); the core is only touched under its lock.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import can
import numpy as np
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from humanoid_common import contract, wire
from humanoid_common.control_path import SampleReader
from humanoid_common.paths import config_file
from humanoid_common.ros_io import (
    Diagnostics,
    check_ranges,
    declare,
    joint_vector,
    make_publisher,
    run_node,
)
from motor_bridge.motor_map import MotorMap, load_motor_map
from motor_bridge.runner import BridgeLoop
from motor_bridge.state_machine import BridgeCore, BridgeSettings, Event
from motor_bridge.transport import open_bus

EVENT_PERIOD = 0.02  # s, how often state changes are forwarded to diagnostics
THROTTLE = 1.0  # s, at most one report per kind of bad input in this time
# share of bus cycles with every reply in time below which the timing report warns (a cycle
# without its replies leaves the joint state that cycle old: the estimator's input ages)
COMPLETE_SHARE_OK = 0.99
# share of one motor's frames in the last second without a reply in their cycle above which
# the timing report names it (a motor silent for motor_timeout faults the bridge)
REPLY_LOSS_WARN = 0.05


# name: (description, lower bound or None) of each BridgeSettings parameter (config/motor_bridge.yaml);
# no upper bounds: the validation sets none
PARAMETERS: dict[str, tuple[str, float | None]] = {
    "rate": ("Hz of the bus cycle: one command per motor per cycle (firmware watchdog: 25 ms)", 0.0),
    "target_timeout": ("s without joint_targets (once they flowed) before damping", 0.0),
    "motor_timeout": ("s without a reply from a motor (not disabled) before a fault", 0.0),
    "enable_ramp_time": ("s, enabling ramps from the measured pose to q_ref", 0.0),
    "damping_kd": ("N m s / rad per motor in damping and fault (Kp = 0)", 0.0),
    "shutdown_damping_time": ("s of damping sent on SIGINT/SIGTERM if the motors are in motor mode", 0.0),
    "temperature_offset": ("deg C = reply byte 6 - temperature_offset (8-byte replies; the vendor's scale)", None),
    "temperature_warn": ("deg C: a motor this hot is warned about on diagnostics", 0.0),
    "temperature_fault": ("deg C: a motor this hot faults the bridge (every motor damping) in motor mode", 0.0),
    "frozen_encoder_time": ("s of bit-identical position and velocity replies at frozen_encoder_torque_share: fault",
                            0.0),
    "frozen_encoder_torque_share": ("share of the motor's torque_limit from which an unchanged encoder is frozen",
                                    0.0),
}


def declare_config_file(node: Node) -> Path:
    """The `config_file` parameter ('' = config/motor_bridge.yaml), shared with the emulator."""
    name = declare(node, "config_file", "", "motor map and bus file (empty: config/motor_bridge.yaml)")
    return Path(name) if name else config_file("motor_bridge.yaml")


class MotorBridgeNode(Node):
    """See the module docstring; raises SystemExit with a message on bad configuration."""

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (cli_args, context, parameter_overrides): the
        single-process graph and in-process tests."""
        super().__init__("motor_bridge", **node_options)
        path = declare_config_file(self)
        defaults = BridgeSettings()
        values = {k: float(declare(self, k, float(getattr(defaults, k)), description, lo=lo))
                  for k, (description, lo) in PARAMETERS.items()}
        try:
            self.mmap: MotorMap = load_motor_map(path)
            settings = BridgeSettings(**values)
            check_ranges(self)  # after the validation above, whose messages say why
            self.buses = {name: open_bus(spec) for name, spec in self.mmap.buses.items()}
        except (ValueError, OSError, can.CanError) as err:
            self.get_logger().fatal(f"motor_bridge cannot start: {err}")
            raise SystemExit(2) from err
        self.core = BridgeCore(self.mmap, settings, time.monotonic())
        self.loop = BridgeLoop(self.core, self.buses)
        self._index = {n: i for i, n in enumerate(self.mmap.joint_names)}
        self._diag = Diagnostics(self, "motors")
        self._last_report: dict[str, float] = {}
        self._last_bad: dict[str, int] | None = None
        self._state_pub = make_publisher(self, "joint_states")
        self._state_encoder = wire.joint_state_encoder(self.mmap.joint_names, ("position", "velocity", "effort"))
        # taken by the CAN thread before each cycle: no executor wake-up and no rclpy
        # conversion per message; every queued message is judged in order (a refused one is
        # reported, the newest valid one is the cycle's), none replaced unseen by its successor
        self._targets = SampleReader(self, "joint_targets", depth=contract.RELIABLE_WRITER_DEPTH)
        for what in ("enable", "damp", "disable", "zero"):
            name = f"bridge/{what}"
            assert name in contract.SERVICES
            self.create_service(Trigger, name, lambda req, res, w=what: self._on_request(w, res))
        # wall-clock timers: the bridge is a hardware driver (its core runs on time.monotonic);
        # on a graph's /clock (lockstep hardware in the loop) sim-time timers would stall
        # with the simulation, and with them the state changes on diagnostics
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(EVENT_PERIOD, self._forward_events, clock=wall)
        self.create_timer(1.0 / contract.DIAGNOSTICS_RATE, self._report_counters, clock=wall)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run_can, name="can_loop", daemon=True)
        self._diag.report("ok", "disabled: motor_bridge started", rate=settings.rate,
                          buses=", ".join(f"{b.name}={b.interface}:{b.channel}" for b in self.mmap.buses.values()))
        self._thread.start()

    # --- CAN thread ------------------------------------------------------------------------
    def _run_can(self) -> None:
        try:
            self.loop.run(self._stop, after_cycle=self._publish_state, before_cycle=self._take_targets)
        except Exception as err:  # a bug must not leave the motors commanded by a dead loop unnoticed
            self.get_logger().fatal(f"CAN loop stopped: {err!r}; the motor firmware goes limp in 25 ms")
            raise
        finally:
            self._stop.set()  # nothing sends any more: close() need not wait

    def _publish_state(self) -> None:
        with self.loop.lock:
            state = self.core.joint_state()
        if state is None:
            return
        if not self.context.ok():  # shutting down: close() damps the motors on this thread, no more messages
            return
        stamp = self.get_clock().now().to_msg()
        try:
            self._state_pub.publish(self._state_encoder.encode(stamp.sec, stamp.nanosec, *state))
        except RCLError:  # the context went away between the check and the publish
            pass

    def _take_targets(self) -> None:
        for msg in self._targets.take_all():
            self._on_targets(msg)

    def _on_targets(self, msg: Any) -> None:
        now = time.monotonic()
        try:
            q = joint_vector(msg, "position", self._index, len(self._index))
        except ValueError as err:
            with self.loop.lock:
                self.core.reject_targets(str(err), now)
            return
        with self.loop.lock:
            self.core.set_targets(np.asarray(q), now)

    def _on_request(self, what: str, response: Trigger.Response) -> Trigger.Response:
        with self.loop.lock:
            response.success, response.message = self.core.request(what, time.monotonic())
        if not response.success:
            self.get_logger().warning(f"bridge/{what} refused: {response.message}")
        return response

    def _forward_events(self) -> None:
        with self.loop.lock:
            events = self.core.drain_events()
            state = self.core.state.value
        for event in events:
            self._report(event, state)

    def _report(self, event: Event, state: str) -> None:
        """State changes always; repeated bad input at most once per THROTTLE per kind."""
        now = time.monotonic()
        if event.key not in ("state", "silent"):  # transitions are never throttled
            if now - self._last_report.get(event.key, -1e9) < THROTTLE:
                return
            self._last_report[event.key] = now
        self._diag.report(event.level, event.message, state=state)

    def _report_counters(self) -> None:
        """Once a second: the bus timing of the last second (warn below COMPLETE_SHARE_OK of
        cycles complete while the motors are driven) and, if a bad-input counter moved, the
        counters."""
        with self.loop.lock:
            counters = dict(self.core.counters.values)
            state = self.core.state.value
            window = self.loop.stats.window()
        stats = self.loop.stats
        share = window.complete_share
        driven = state in ("enabling", "active", "damping")
        late = driven and not share >= COMPLETE_SHARE_OK
        ms = 1e3 * np.array(window.latencies) if window.latencies else np.full(1, np.nan)
        lossy = {m.joint: loss for m, loss in zip(self.mmap.motors, window.loss(), strict=False)
                 if loss > REPLY_LOSS_WARN}
        text = f"{state}: {100 * share:.1f} % of {window.cycles} cycles complete in the last second"
        if driven and lossy:
            text += "; replies lost: " + ", ".join(f"{j} {100 * v:.0f} %" for j, v in lossy.items())
        self._diag.report("warn" if late or (driven and lossy) else "ok", text,
                          cycles_complete_share=f"{share:.4f}", cycles=window.cycles, cycles_total=stats.cycles,
                          cycles_complete_total=stats.complete, overruns=stats.overruns,
                          reply_latency_median_ms=f"{np.median(ms):.3f}",
                          reply_latency_p99_ms=f"{np.percentile(ms, 99):.3f}")
        bad = {k: v for k, v in counters.items() if k not in ("frames_sent", "replies")}
        if bad == self._last_bad:
            return
        self._last_bad = bad
        self._diag.report("error" if state == "fault" else "warn" if any(bad.values()) else "ok",
                          f"{state}: cycles {stats.cycles}, complete {stats.complete}",
                          overruns=stats.overruns, **counters)

    def close(self) -> None:
        """Shutdown (SIGINT, SIGTERM, the graph stopping): motors in motor mode are damped for
        shutdown_damping_time (the CAN thread keeps sending damping commands), then the CAN
        thread stops and the buses close; the firmware's 25 ms watchdog then leaves the
        motors limp (it cannot hold damping without commands). Motors at rest stay at rest."""
        with self.loop.lock:
            damping = self._thread.is_alive() and self.core.damp_for_shutdown(time.monotonic())
            hold = self.core.settings.shutdown_damping_time
        if damping:
            self.get_logger().warning(f"shutting down: damping every motor for {hold:g} s")
            self._stop.wait(hold)  # set early only if the CAN thread dies
        self._stop.set()
        self._thread.join(timeout=1.0)
        for bus in self.buses.values():
            bus.shutdown()


def main(args: list[str] | None = None) -> None:
    run_node(MotorBridgeNode, args)


if __name__ == "__main__":
    main()
