"""`ros2 run motor_bridge motor_emulator`: emulated MIT motor controllers on the bridge's buses.

Opens the other end of every bus in the motor map (udp_loopback: mirrored ports on
127.0.0.1) and answers frames like the firmware, with its own rotor dynamics. Hardware
in the loop replaces RotorDynamics by a ShaftSource coupled to MuJoCo (see emulator.py).
"""

from __future__ import annotations

import threading
from typing import Any

import can
import numpy as np
from rclpy.node import Node

from humanoid_common.ros_io import Diagnostics, check_ranges, declare, run_node
from motor_bridge.bridge_node import declare_config_file
from motor_bridge.codec import REPLY_LENGTHS
from motor_bridge.emulator import MotorEmulator
from motor_bridge.motor_map import load_motor_map
from motor_bridge.runner import EmulatorLoop
from motor_bridge.transport import open_bus


class MotorEmulatorNode(Node):
    """Parameters: config_file, emulator_rate (Hz), reply_length (6, 7 or 8 bytes)."""

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (context, parameter_overrides), for in-process tests."""
        super().__init__("motor_emulator", **node_options)
        path = declare_config_file(self)
        rate = float(declare(self, "emulator_rate", 1000.0, "Hz, rotor dynamics step when not coupled to a simulation",
                             lo=0.0))
        reply_length = int(declare(self, "reply_length", 6, "bytes per reply frame: 6, 7 or 8 (8: byte 6 temperature, "
                                   "byte 7 error code)", lo=min(REPLY_LENGTHS), hi=max(REPLY_LENGTHS)))
        try:
            mmap = load_motor_map(path)
            if not rate > 0.0:
                raise ValueError(f"emulator_rate must be > 0, got {rate}")
            emulator = MotorEmulator.with_rotors(mmap, np.zeros(len(mmap.motors)), reply_length)
            check_ranges(self)  # after the validation above, whose messages say why
            self.buses = {name: open_bus(spec, mirrored=True) for name, spec in mmap.buses.items()}
        except (ValueError, OSError, can.CanError) as err:
            self.get_logger().fatal(f"motor_emulator cannot start: {err}")
            raise SystemExit(2) from err
        self.loop = EmulatorLoop(emulator, self.buses, dt=1.0 / rate)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.loop.run, args=(self._stop,), name="emulator", daemon=True)
        self._thread.start()
        Diagnostics(self, "emulator").report("ok", f"emulating {len(mmap.motors)} motors on {sorted(self.buses)}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for bus in self.buses.values():
            bus.shutdown()


def main(args: list[str] | None = None) -> None:
    run_node(MotorEmulatorNode, args)


if __name__ == "__main__":
    main()
