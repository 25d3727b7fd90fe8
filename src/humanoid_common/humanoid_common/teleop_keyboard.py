"""Keyboard teleop: drive the humanoid from a terminal, publishing cmd_vel (geometry_msgs/Twist).

    teleop_keyboard [--ros-args -p speed:=0.5 -p repeat_rate:=10.0 ...]

Key layout: teleop_twist_keyboard's (see humanoid_common.teleop_keys and docs/teleop.md).
Parameters (ROS, validated at start):
    speed        0.5   initial linear speed, m/s per key direction
    turn         1.0   initial angular speed, rad/s (angular.z; ignored by this robot)
    speed_limit  1.5   the speed keys never raise speed above this, m/s
    turn_limit   2.0   the speed keys never raise turn above this, rad/s
    repeat_rate  10.0  Hz at which the current command is re-published (0: only on a key);
                       the planner treats a silent cmd_vel as stale, so keep it on
    key_timeout  0.0   s without a key press after which the command drops to zero (0: never)
    stock_bindings false  publish teleop_twist_keyboard's exact values (j/l turn only)

Needs a terminal: with stdin not a tty it says so and exits with status 1. Ctrl-C or
Ctrl-D publishes a zero command, restores the terminal and exits 0.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from humanoid_common import teleop_keys
from humanoid_common.teleop_terminal import NotATerminalError, raw_terminal, read_key

NOT_A_TTY_MESSAGE = (
    "teleop_keyboard: stdin is not a terminal; run it in an interactive terminal "
    "(for example its own tab, or `tmux`), not from a launcher or a pipe"
)


class SettingsError(ValueError):
    """A parameter value the teleop refuses, with the parameter's name in the message."""


def validate_settings(speed: float, turn: float, limits: teleop_keys.Limits,
                      repeat_rate: float, key_timeout: float) -> None:
    """Raise SettingsError naming the first bad parameter."""
    checks = (
        ("speed_limit", limits.speed, limits.speed > 0.0),
        ("turn_limit", limits.turn, limits.turn > 0.0),
        ("speed", speed, 0.0 < speed <= limits.speed),
        ("turn", turn, 0.0 < turn <= limits.turn),
        ("repeat_rate", repeat_rate, 0.0 <= repeat_rate <= 1000.0),
        ("key_timeout", key_timeout, key_timeout >= 0.0),
    )
    for name, value, ok in checks:
        if not (math.isfinite(value) and ok):
            raise SettingsError(f"parameter {name}={value!r} is out of range (see teleop_keyboard --help)")


# (name, default, description, lower bound, upper bound) of each parameter (the module docstring)
PARAMETERS: tuple[tuple[str, float | bool, str, float | None, float | None], ...] = (
    ("speed", 0.5, "m/s, initial linear speed per key direction (at most speed_limit)", 0.0, None),
    ("turn", 1.0, "rad/s, initial angular speed (angular.z; ignored by this robot; at most turn_limit)", 0.0, None),
    ("speed_limit", 1.5, "m/s: the speed keys never raise speed above this", 0.0, None),
    ("turn_limit", 2.0, "rad/s: the speed keys never raise turn above this", 0.0, None),
    ("repeat_rate", 10.0, "Hz at which the current command is re-published (0: only on a key)", 0.0, 1000.0),
    ("key_timeout", 0.0, "s without a key press after which the command drops to zero (0: never)", 0.0, None),
    ("stock_bindings", False, "publish teleop_twist_keyboard's exact values (j/l turn only)", None, None),
)


class TeleopLoop:
    """The node side: parameters, the cmd_vel publisher and the read-publish loop."""

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (context, parameter_overrides), for in-process tests."""
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from humanoid_common import ros_io

        self.node = Node("teleop_keyboard", **node_options)
        p = {name: ros_io.declare(self.node, name, default, description, lo=lo, hi=hi)
             for name, default, description, lo, hi in PARAMETERS}
        self.limits = teleop_keys.Limits(speed=float(p["speed_limit"]), turn=float(p["turn_limit"]))
        self.repeat_rate = float(p["repeat_rate"])
        self.key_timeout = float(p["key_timeout"])
        self.stock = bool(p["stock_bindings"])
        validate_settings(float(p["speed"]), float(p["turn"]), self.limits, self.repeat_rate, self.key_timeout)
        try:
            ros_io.check_ranges(self.node)  # after validate_settings, whose messages say why
        except ValueError as err:
            raise SettingsError(str(err)) from None
        self.state = teleop_keys.TeleopState(speed=float(p["speed"]), turn=float(p["turn"]))
        self.publisher = ros_io.make_publisher(self.node, "cmd_vel")
        self.executor = SingleThreadedExecutor(context=self.node.context)
        self.executor.add_node(self.node)

    def publish(self) -> None:
        from geometry_msgs.msg import Twist

        cmd = teleop_keys.command(self.state)
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.linear.z = cmd.linear_x, cmd.linear_y, cmd.linear_z
        msg.angular.z = cmd.angular_z
        self.publisher.publish(msg)

    def _say(self, line: str) -> None:
        # Raw mode keeps OPOST, so a plain newline still returns the carriage.
        print(line, flush=True)

    def run(self, fd: int) -> None:
        """Read keys until quit; publish on every change and at repeat_rate."""
        import rclpy

        period = 1.0 / self.repeat_rate if self.repeat_rate > 0.0 else 0.1
        next_repeat = time.monotonic() + period
        last_key = time.monotonic()
        self._say(teleop_keys.HELP + teleop_keys.speed_line(self.state))
        while rclpy.ok(context=self.node.context):
            key = read_key(fd, timeout=max(0.0, next_repeat - time.monotonic()))
            now = time.monotonic()
            if key is not None:
                last_key = now
                if not self._handle(key):
                    break
            if self.key_timeout > 0.0 and now - last_key > self.key_timeout and self._moving():
                # No key for key_timeout: stop, as teleop_twist_keyboard's key_timeout does.
                self.state = teleop_keys.apply_key(self.state, "k").state
                self._say("key timeout: stop")
                self.publish()
            if now >= next_repeat:
                next_repeat = now + period
                if self.repeat_rate > 0.0:
                    self.publish()
            self.executor.spin_once(timeout_sec=0.0)  # parameter services and the like

    def _moving(self) -> bool:
        s = self.state
        return (s.x, s.y, s.z, s.th) != (0, 0, 0, 0)

    def _handle(self, key: str) -> bool:
        """Apply one key; False when the key means quit."""
        result = teleop_keys.apply_key(self.state, key, self.limits, self.stock)
        self._say(result.message)
        if result.kind == "quit":
            return False
        if result.kind != "unknown":
            self.state = result.state
            self.publish()
        return True

    def stop_robot(self) -> None:
        """Zero command on the way out, so the robot does not keep walking without us.

        The process exits right after: wait (briefly) until the reliable subscribers have
        acknowledged it, or the last message can die with the process unsent.
        """
        from rclpy.duration import Duration

        self.state = teleop_keys.apply_key(self.state, "k").state
        self.publish()
        self.publisher.wait_for_all_acked(Duration(seconds=1.0))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv if argv is None else argv
    if any(a in ("-h", "--help") for a in args[1:]):
        print(__doc__)
        return 0
    if not sys.stdin.isatty():
        # Checked before ROS starts: a launcher-started teleop would only hang or spin.
        print(NOT_A_TTY_MESSAGE, file=sys.stderr)
        return 1
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    try:
        loop = TeleopLoop()
    except (SettingsError, InvalidParameterTypeException, InvalidParameterValueException) as err:
        print(f"teleop_keyboard: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        with raw_terminal(sys.stdin) as fd:
            loop.run(fd)
    except NotATerminalError:
        print(NOT_A_TTY_MESSAGE, file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if rclpy.ok():
            loop.stop_robot()
        loop.close()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
