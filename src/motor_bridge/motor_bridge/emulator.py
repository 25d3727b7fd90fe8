"""Emulated MIT motor controllers (pure core, no ROS): firmware behaviour plus a shaft model.

Firmware behaviour reproduced (shared/reference/motor_and_estimator_facts.md):
- every frame addressed to a motor's CAN id gets exactly one reply, in any mode;
- special frames switch rest <-> motor mode and set the zero;
- in motor mode the last command's PD law runs: tau = kp (p - theta) + kd (v - omega) + t_ff,
  clamped to the motor's torque range; in rest mode the torque is zero;
- without a command for 25 ms all gains are zeroed: the motor goes limp (not damped);
- commands and replies go through the codec, so both see the protocol's quantisation.

Where the shaft state comes from is a `ShaftSource`: `RotorDynamics` (independent rotors,
used alone) here; a MuJoCo-coupled source (hardware-in-the-loop: read the simulated joint
state through the motor map, apply J^T tau to the simulation) implements the same three
methods. Units are the protocol's (rad, rad/s, N m), arrays in motor order, shape (n,).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from motor_bridge import codec
from motor_bridge.codec import MotorCommand, MotorRanges
from motor_bridge.motor_map import MotorMap, joint_to_raw_positions

FIRMWARE_TIMEOUT = 0.025  # s without a command before the firmware zeroes the gains
MASTER_ID = 0  # CAN id the replies are sent to


class ShaftSource(Protocol):
    """Shaft state of every motor, and where the motors' torques go (protocol units)."""

    def positions(self) -> np.ndarray:
        """Shaft angles, rad, shape (n,)."""
        ...

    def velocities(self) -> np.ndarray:
        """Shaft velocities, rad/s, shape (n,)."""
        ...

    def advance(self, torques: np.ndarray, dt: float) -> None:
        """Apply motor torques (N m, shape (n,)) for dt seconds."""
        ...


@dataclass
class RotorDynamics:
    """Independent rotors: I dw/dt = tau - b w (semi-implicit Euler, stable at dt = 1 ms)."""

    theta: np.ndarray  # rad
    omega: np.ndarray  # rad/s
    inertia: float = 0.05  # kg m^2, reflected to the output, a leg segment's order of magnitude
    friction: float = 0.2  # N m s / rad, viscous

    def positions(self) -> np.ndarray:
        return self.theta.copy()

    def velocities(self) -> np.ndarray:
        return self.omega.copy()

    def advance(self, torques: np.ndarray, dt: float) -> None:
        self.omega = self.omega + dt * (np.asarray(torques) - self.friction * self.omega) / self.inertia
        self.theta = self.theta + dt * self.omega


@dataclass
class FirmwareMotor:
    """One motor controller's protocol state."""

    can_id: int
    ranges: MotorRanges
    reply_length: int = 6
    motor_mode: bool = False
    zero: float = 0.0  # rad, shaft angle that reads as p = 0 (set by SET_ZERO)
    command: MotorCommand = field(default_factory=lambda: MotorCommand(0.0, 0.0, 0.0, 0.0, 0.0))
    last_command: float = -1e9  # s
    frames: int = 0

    def handle(self, data: bytes, now: float, theta: float, omega: float) -> bytes:
        """Process one frame addressed to this motor; return its reply (always exactly one)."""
        self.frames += 1
        kind = codec.special_kind(data)
        if kind == "enter":
            self.motor_mode, self.last_command = True, now
            self.command = MotorCommand(0.0, 0.0, 0.0, 0.0, 0.0)  # the firmware starts with zero gains
        elif kind == "exit":
            self.motor_mode = False
        elif kind == "zero":
            self.zero = theta
        elif len(data) == codec.COMMAND_LENGTH:
            self.command, self.last_command = codec.decode_command(data, self.ranges), now
        # A short frame is not a command; the firmware still answers it.
        return self.reply(now, theta, omega)

    def torque(self, now: float, theta: float, omega: float) -> float:
        """The PD law's torque (N m) at this instant; 0 in rest mode or after the watchdog."""
        if not self.motor_mode or now - self.last_command > FIRMWARE_TIMEOUT:
            return 0.0  # limp: gains zeroed, no damping either
        c = self.command
        tau = c.kp * (c.p - (theta - self.zero)) + c.kd * (c.v - omega) + c.t_ff
        lo, hi = self.ranges.t.lo, self.ranges.t.hi
        return lo if tau < lo else hi if tau > hi else tau  # scalar clamp; np.clip costs ~10x more

    def reply(self, now: float, theta: float, omega: float) -> bytes:
        tau = self.torque(now, theta, omega)
        extra = b"\x00" * (self.reply_length - 6)  # voltage / temperature, error code 0
        return codec.encode_reply(self.can_id, theta - self.zero, omega, tau, self.ranges, extra)


class MotorEmulator:
    """All motors of a motor map on their buses, driven by one ShaftSource."""

    def __init__(self, mmap: MotorMap, source: ShaftSource, reply_length: int = 6) -> None:
        if reply_length not in codec.REPLY_LENGTHS:
            raise ValueError(f"reply_length {reply_length} not in {codec.REPLY_LENGTHS}")
        self.mmap = mmap
        self.source = source
        self.motors = [FirmwareMotor(m.can_id, m.ranges, reply_length) for m in mmap.motors]
        self._index = mmap.motor_index()

    @classmethod
    def with_rotors(cls, mmap: MotorMap, q0: np.ndarray | None = None, reply_length: int = 6) -> MotorEmulator:
        """Emulator on its own rotor dynamics, shafts starting at joint pose q0 (default zeros)."""
        q0 = np.zeros(len(mmap.motors)) if q0 is None else np.asarray(q0, dtype=float)
        theta = joint_to_raw_positions(mmap, q0)
        return cls(mmap, RotorDynamics(theta, np.zeros_like(theta)), reply_length)

    def on_frame(self, bus: str, arbitration_id: int, data: bytes, now: float) -> bytes | None:
        """A frame seen on `bus`; the addressed motor's reply, or None if no motor has that id."""
        i = self._index.get((bus, arbitration_id))
        if i is None:
            return None
        theta, omega = self.source.positions(), self.source.velocities()
        return self.motors[i].handle(bytes(data), now, float(theta[i]), float(omega[i]))

    def torques(self, now: float) -> np.ndarray:
        theta, omega = self.source.positions().tolist(), self.source.velocities().tolist()
        return np.array([m.torque(now, t, w) for m, t, w in zip(self.motors, theta, omega, strict=True)])

    def step(self, now: float, dt: float) -> None:
        """Advance the shafts by dt (s) under the torques the firmware computes at `now`."""
        self.source.advance(self.torques(now), dt)
