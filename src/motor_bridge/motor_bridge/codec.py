"""MIT "mini cheetah" motor-controller CAN protocol: frames as pure bytes (no ROS, no I/O).

Protocol (B. Katz firmware, see shared/reference/motor_and_estimator_facts.md):

- A float x in [lo, hi] is sent as the unsigned integer u = int((x - lo) (2^bits - 1) / (hi - lo))
  (truncation). The firmware does not clamp, so this module clamps and rejects NaN/inf
  *before* encoding: a bad value raises ValueError naming the field and never becomes bytes.
- Command frame (host -> motor, DLC 8): p 16 bit, v 12, kp 12, kd 12, t_ff 12.
- Reply frame (motor -> host id CAN_MASTER): byte 0 motor id, p 16 bit, v 12, torque 12;
  6 bytes (legacy), 7 (v2: byte 6 voltage/headroom), 8 (vendors: byte 6 temperature,
  byte 7 error code). Extra bytes are returned raw, their scaling is vendor-specific.
- Special frames: FF x7 then FC enter motor mode, FD exit motor mode, FE set zero.

Units in this module are the protocol's: rad, rad/s, N m/rad, N m s/rad, N m, at the
motor's output shaft as the firmware reports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

P_BITS = 16
V_BITS = 12
KP_BITS = 12
KD_BITS = 12
T_BITS = 12

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
SPECIAL_FRAMES = {ENTER_MOTOR_MODE: "enter", EXIT_MOTOR_MODE: "exit", SET_ZERO: "zero"}

REPLY_LENGTHS = (6, 7, 8)
COMMAND_LENGTH = 8


class FrameError(ValueError):
    """A frame that cannot be decoded (wrong length, unknown content)."""


@dataclass(frozen=True)
class Range:
    """Closed interval [lo, hi] of one protocol field, in the field's unit."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(f"range needs finite lo < hi, got [{self.lo}, {self.hi}]")

    def step(self, bits: int) -> float:
        """One quantisation step of a `bits`-bit field over this range."""
        return (self.hi - self.lo) / ((1 << bits) - 1)


@dataclass(frozen=True)
class MotorRanges:
    """Per-motor-type field ranges; defaults are firmware v2's (torque: a 34 N m actuator)."""

    p: Range = Range(-12.5, 12.5)  # rad
    v: Range = Range(-65.0, 65.0)  # rad/s
    kp: Range = Range(0.0, 500.0)  # N m / rad
    kd: Range = Range(0.0, 5.0)  # N m s / rad
    t: Range = Range(-36.0, 36.0)  # N m (I_max Kt GR)


@dataclass(frozen=True)
class MotorCommand:
    """One PD command: tau = kp (p - theta) + kd (v - omega) + t_ff (motor side)."""

    p: float  # rad
    v: float  # rad/s
    kp: float  # N m / rad
    kd: float  # N m s / rad
    t_ff: float  # N m


@dataclass(frozen=True)
class MotorReply:
    """Decoded reply. voltage/temperature/error are raw bytes (None when the frame lacks them)."""

    motor_id: int
    p: float  # rad
    v: float  # rad/s
    t: float  # N m
    voltage_raw: int | None = None  # 7-byte replies, byte 6
    temperature_raw: int | None = None  # 8-byte replies, byte 6
    error_code: int | None = None  # 8-byte replies, byte 7


def float_to_uint(x: float, rng: Range, bits: int, name: str = "value") -> int:
    """Encode x as the firmware does after clamping to rng; ValueError on NaN/inf."""
    if not math.isfinite(x):
        raise ValueError(f"{name} is {x!r}: NaN/inf must never be encoded")
    lo, hi = rng.lo, rng.hi
    x = lo if x < lo else hi if x > hi else x  # clamp (comparisons: faster than min/max here)
    # int() truncates like the firmware's C cast; clamping keeps u inside [0, 2^bits - 1].
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, rng: Range, bits: int) -> float:
    """Decode an unsigned field back onto rng (inverse of float_to_uint up to one step)."""
    return u * (rng.hi - rng.lo) / ((1 << bits) - 1) + rng.lo


def encode_command(cmd: MotorCommand, ranges: MotorRanges) -> bytes:
    """Pack a command into the 8-byte frame; values clamped to ranges, NaN/inf rejected."""
    p = float_to_uint(cmd.p, ranges.p, P_BITS, "p")
    v = float_to_uint(cmd.v, ranges.v, V_BITS, "v")
    kp = float_to_uint(cmd.kp, ranges.kp, KP_BITS, "kp")
    kd = float_to_uint(cmd.kd, ranges.kd, KD_BITS, "kd")
    t = float_to_uint(cmd.t_ff, ranges.t, T_BITS, "t_ff")
    return bytes((
        p >> 8, p & 0xFF,
        v >> 4, ((v & 0xF) << 4) | (kp >> 8), kp & 0xFF,
        kd >> 4, ((kd & 0xF) << 4) | (t >> 8), t & 0xFF,
    ))


def decode_command(data: bytes | bytearray, ranges: MotorRanges) -> MotorCommand:
    """Unpack an 8-byte command frame (what the firmware does); FrameError on length."""
    if len(data) != COMMAND_LENGTH:
        raise FrameError(f"command frame has {len(data)} bytes, expected {COMMAND_LENGTH}")
    p = (data[0] << 8) | data[1]
    v = (data[2] << 4) | (data[3] >> 4)
    kp = ((data[3] & 0xF) << 8) | data[4]
    kd = (data[5] << 4) | (data[6] >> 4)
    t = ((data[6] & 0xF) << 8) | data[7]
    return MotorCommand(
        p=uint_to_float(p, ranges.p, P_BITS),
        v=uint_to_float(v, ranges.v, V_BITS),
        kp=uint_to_float(kp, ranges.kp, KP_BITS),
        kd=uint_to_float(kd, ranges.kd, KD_BITS),
        t_ff=uint_to_float(t, ranges.t, T_BITS),
    )


def encode_reply(
    motor_id: int, p: float, v: float, t: float, ranges: MotorRanges, extra: bytes = b""
) -> bytes:
    """Pack a reply (the firmware's side; the emulator uses it). extra: 0-2 trailing bytes."""
    if not 0 <= motor_id <= 0xFF:
        raise ValueError(f"motor_id {motor_id} does not fit one byte")
    if len(extra) > 2:
        raise ValueError(f"extra has {len(extra)} bytes; replies are 6 to 8 bytes")
    pu = float_to_uint(p, ranges.p, P_BITS, "p")
    vu = float_to_uint(v, ranges.v, V_BITS, "v")
    tu = float_to_uint(t, ranges.t, T_BITS, "t")
    return bytes((motor_id, pu >> 8, pu & 0xFF, vu >> 4, ((vu & 0xF) << 4) | (tu >> 8), tu & 0xFF)) + bytes(extra)


def reply_motor_id(data: bytes | bytearray) -> int:
    """Motor id of a reply (byte 0) so the caller can pick the motor's ranges; FrameError if empty."""
    if len(data) not in REPLY_LENGTHS:
        raise FrameError(f"reply frame has {len(data)} bytes, expected one of {REPLY_LENGTHS}")
    return data[0]


def decode_reply(data: bytes | bytearray, ranges: MotorRanges) -> MotorReply:
    """Unpack a 6-, 7- or 8-byte reply; FrameError on any other length."""
    motor_id = reply_motor_id(data)
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    n = len(data)
    return MotorReply(
        motor_id=motor_id,
        p=uint_to_float(p, ranges.p, P_BITS),
        v=uint_to_float(v, ranges.v, V_BITS),
        t=uint_to_float(t, ranges.t, T_BITS),
        voltage_raw=data[6] if n == 7 else None,
        temperature_raw=data[6] if n == 8 else None,
        error_code=data[7] if n == 8 else None,
    )


def special_kind(data: bytes | bytearray) -> str | None:
    """'enter', 'exit' or 'zero' for a special frame, else None."""
    return SPECIAL_FRAMES.get(bytes(data))
