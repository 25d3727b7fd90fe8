"""Test support: a private copy of the motor map on free loopback UDP ports."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from humanoid_common.testing import free_udp_ports
from motor_bridge.motor_map import read_parameters


def private_motor_config(folder: Path, **overrides: Any) -> Path:
    """config/motor_bridge.yaml with its own loopback ports (tests and graphs may run side by
    side), a 0.3 s enable ramp and a lenient 0.5 s motor timeout (a starved emulator on this
    2-core machine must not fault the bridge mid-test; the silent-motor fault is covered in
    simulated time by test_state_machine), plus any overrides. Returns the new file."""
    params = read_parameters()
    ports = free_udp_ports(2 * len(params["buses"]))
    for k, bus in enumerate(params["buses"].values()):
        bus["channel"] = f"{ports[2 * k]}:{ports[2 * k + 1]}"
    params.update({"enable_ramp_time": 0.3, "motor_timeout": 0.5, **overrides})
    path = folder / "motor_bridge.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}), encoding="utf-8")
    return path
