"""The motor map (config/motor_bridge.yaml) as frozen dataclasses, and joint <-> protocol units.

Three spaces, all arrays in the robot's joint order (motor i drives joint i's row of J):
- joint space q (rad), what joint_targets and joint_states carry;
- motor space m = J q (rad, transmission.Transmission), where the PD runs (Kp 30, Kd 1);
- protocol space p = direction * gear_ratio * m + zero_offset, what the CAN frames carry.
Torques go the other way: tau_raw = direction * tau_m / gear_ratio, gains kp_raw = kp / GR^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from humanoid_common.parameter_file import read_parameter_file
from humanoid_common.paths import config_file
from humanoid_common.robot import RobotConfig, load_robot_config
from motor_bridge.codec import MotorRanges, Range
from motor_bridge.transmission import Transmission


@dataclass(frozen=True)
class BusSpec:
    """One CAN bus: python-can interface name and channel string (see transport.open_bus)."""

    name: str
    interface: str
    channel: str


@dataclass(frozen=True)
class MotorSpec:
    """One motor: where it is on the bus, how its angle relates to m, its gains and limits."""

    joint: str
    can_id: int
    bus: str
    direction: float  # +1 or -1
    zero_offset: float  # rad, protocol position at m = 0
    gear_ratio: float  # protocol units per motor-space unit (1: firmware reports the output)
    kp: float  # N m / rad, motor-space PD stiffness
    kd: float  # N m s / rad, motor-space PD damping
    torque_limit: float  # N m, motor-space |tau_m| bound
    ranges: MotorRanges

    def to_raw_position(self, m: float) -> float:
        """Motor-space angle (rad) -> protocol position (rad)."""
        return self.direction * self.gear_ratio * m + self.zero_offset

    def from_raw_position(self, p: float) -> float:
        """Protocol position -> motor-space angle (direction is +/-1, its own inverse)."""
        return self.direction * (p - self.zero_offset) / self.gear_ratio

    def to_raw_velocity(self, dm: float) -> float:
        return self.direction * self.gear_ratio * dm

    def from_raw_velocity(self, v: float) -> float:
        return self.direction * v / self.gear_ratio

    def to_raw_torque(self, tau_m: float) -> float:
        return self.direction * tau_m / self.gear_ratio

    def from_raw_torque(self, t: float) -> float:
        return self.direction * t * self.gear_ratio

    def to_raw_gain(self, gain: float) -> float:
        """kp or kd in motor space -> protocol units (scales with 1 / GR^2)."""
        return gain / self.gear_ratio**2


@dataclass(frozen=True)
class MotorMap:
    """All motors in joint order, the buses, and the knee-ankle transmission."""

    motors: tuple[MotorSpec, ...]
    buses: dict[str, BusSpec]
    transmission: Transmission
    robot: RobotConfig

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(m.joint for m in self.motors)

    def motor_index(self) -> dict[tuple[str, int], int]:
        """(bus name, CAN id) -> motor index, for routing replies."""
        return {(m.bus, m.can_id): i for i, m in enumerate(self.motors)}

    def motors_on(self, bus: str) -> list[int]:
        return [i for i, m in enumerate(self.motors) if m.bus == bus]

    def vector(self, field: str) -> np.ndarray:
        """A per-motor float field as an array in joint order, e.g. vector('torque_limit')."""
        return np.array([float(getattr(m, field)) for m in self.motors])


def read_parameters(path: Path | None = None) -> dict[str, Any]:
    """The parameters motor_bridge gets from its parameter file (nested: buses, motors)."""
    return read_parameter_file(path or config_file("motor_bridge.yaml"), "motor_bridge")


def _range(entry: dict[str, Any], key: str, where: str) -> Range:
    value = entry.get(key)
    if not (isinstance(value, list) and len(value) == 2):
        raise ValueError(f"{where}: {key} must be [lo, hi], got {value!r}")
    try:
        return Range(float(value[0]), float(value[1]))
    except ValueError as err:
        raise ValueError(f"{where}: {key}: {err}") from err


# The robot's, not the wiring's: robot.yaml's kp, kd and effort column (one robot truth).
ROBOT_FIELDS = ("kp", "kd", "torque_limit")


def _robot_values(joint: str, robot: RobotConfig) -> dict[str, float]:
    """The motor's PD gains and torque limit, from robot.yaml (PD per motor, Sec. IV-B)."""
    return {"kp": robot.kp, "kd": robot.kd, "torque_limit": float(robot.effort_limit[robot.joint_names.index(joint)])}


def _motor(joint: str, entry: dict[str, Any], buses: dict[str, BusSpec], robot: RobotConfig,
           where: str) -> MotorSpec:
    missing = [k for k in ("can_id", "bus", "direction", "zero_offset", "gear_ratio") if k not in entry]
    if missing:
        raise ValueError(f"{where}: missing {missing}")
    values = _robot_values(joint, robot)
    for key in ROBOT_FIELDS:  # a copy here would be a second truth that can drift
        if key in entry:
            raise ValueError(f"{where}: {key} {entry[key]!r} belongs to robot.yaml (which says {values[key]:g}), "
                             "not to the motor map: remove it")
    ranges = MotorRanges(**{f: _range(entry, f"{f}_range", where) for f in ("p", "v", "kp", "kd", "t")})
    spec = MotorSpec(
        joint=joint, can_id=int(entry["can_id"]), bus=str(entry["bus"]),
        direction=float(entry["direction"]), zero_offset=float(entry["zero_offset"]),
        gear_ratio=float(entry["gear_ratio"]), ranges=ranges, **values,
    )
    _validate_motor(spec, buses, where)
    return spec


def _validate_motor(spec: MotorSpec, buses: dict[str, BusSpec], where: str) -> None:
    if not 1 <= spec.can_id <= 0x7FF:
        raise ValueError(f"{where}: can_id {spec.can_id} outside 1..2047 (0 is the host)")
    if spec.bus not in buses:
        raise ValueError(f"{where}: bus {spec.bus!r} not in buses {sorted(buses)}")
    if spec.direction not in (1.0, -1.0):
        raise ValueError(f"{where}: direction must be 1 or -1, got {spec.direction}")
    if spec.gear_ratio <= 0.0:
        raise ValueError(f"{where}: gear_ratio must be > 0, got {spec.gear_ratio}")
    if not 0.0 < spec.torque_limit <= spec.ranges.t.hi * spec.gear_ratio:
        raise ValueError(f"{where}: robot.yaml's torque limit {spec.torque_limit} must be in (0, t_range hi]")
    for gain, rng in (("kp", spec.ranges.kp), ("kd", spec.ranges.kd)):
        if not rng.lo <= spec.to_raw_gain(getattr(spec, gain)) <= rng.hi:
            raise ValueError(f"{where}: robot.yaml's {gain} {getattr(spec, gain):g} outside {gain}_range")


def load_motor_map(path: Path | None = None, robot: RobotConfig | None = None) -> MotorMap:
    """Read and validate the motor map; ValueError names the bad entry.

    The motors must be exactly robot.yaml's joints; they are returned in its joint order.
    """
    path = path or config_file("motor_bridge.yaml")
    robot = robot or load_robot_config()
    params = read_parameters(path)
    buses = {
        str(name): BusSpec(str(name), str(b["interface"]), str(b["channel"]))
        for name, b in (params.get("buses") or {}).items()
    }
    entries = params.get("motors") or {}
    if set(entries) != set(robot.joint_names):
        raise ValueError(f"{path}: motors {sorted(entries)} differ from robot joints {sorted(robot.joint_names)}")
    motors = tuple(_motor(j, entries[j], buses, robot, f"{path}: motors.{j}") for j in robot.joint_names)
    seen: dict[tuple[str, int], str] = {}
    for m in motors:
        key = (m.bus, m.can_id)
        if key in seen:
            raise ValueError(f"{path}: {m.joint} and {seen[key]} share CAN id {m.can_id} on {m.bus}")
        seen[key] = m.joint
    return MotorMap(motors, buses, Transmission(robot.motor_from_joint), robot)


def bridge_rate(path: Path | None = None) -> float:
    """The bridge's command rate (Hz, parameter `rate`) from the same file as the motor map:
    hardware in the loop in lockstep advances one bridge period of physics per cycle."""
    path = path or config_file("motor_bridge.yaml")
    rate = float(read_parameters(path).get("rate", 500.0))
    if not (np.isfinite(rate) and rate > 0.0):
        raise ValueError(f"{path}: rate must be > 0 Hz, got {rate}")
    return rate


def joint_to_raw_positions(mmap: MotorMap, q: np.ndarray) -> np.ndarray:
    """Joint angles (rad, joint order) -> protocol positions per motor."""
    m = mmap.transmission.to_motor(q)
    return np.array([spec.to_raw_position(float(x)) for spec, x in zip(mmap.motors, m, strict=True)])


def raw_to_joint_positions(mmap: MotorMap, p: np.ndarray) -> np.ndarray:
    """Protocol positions per motor -> joint angles (rad, joint order)."""
    m = np.array([spec.from_raw_position(float(x)) for spec, x in zip(mmap.motors, p, strict=True)])
    return mmap.transmission.to_joint(m)
