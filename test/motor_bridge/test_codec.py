"""Codec: byte-exact against hand-computed frames, round trips within one quantisation step."""

from __future__ import annotations

import math

import pytest

from motor_bridge import codec
from motor_bridge.codec import MotorCommand, MotorRanges, Range

R = MotorRanges()  # p +/-12.5, v +/-65, kp 0..500, kd 0..5, t +/-36


def test_command_frame_at_the_stance_gains_is_byte_exact() -> None:
    # p = 0:   (0 + 12.5) * 65535 / 25  = 32767.5 -> 32767 = 0x7FFF
    # v = 0:   (0 + 65) * 4095 / 130    = 2047.5  -> 2047  = 0x7FF
    # kp = 30: 30 * 4095 / 500          = 245.7   -> 245   = 0x0F5
    # kd = 1:  1 * 4095 / 5             = 819     -> 819   = 0x333
    # t = 0:   (0 + 36) * 4095 / 72     = 2047.5  -> 2047  = 0x7FF
    # bytes: 7F FF | 7F | F<<4|0 = F0 | F5 | 33 | 3<<4|7 = 37 | FF
    frame = codec.encode_command(MotorCommand(p=0.0, v=0.0, kp=30.0, kd=1.0, t_ff=0.0), R)
    assert frame == bytes.fromhex("7FFF7FF0F53337FF")


def test_command_frame_off_centre_is_byte_exact() -> None:
    # p = 1.0:  13.5 * 65535 / 25 = 35388.9 -> 35388 = 0x8A3C
    # v = -65:  0 -> 0x000;  kp = 500: 4095 = 0xFFF;  kd = 0: 0x000;  t = 36: 4095 = 0xFFF
    # bytes: 8A 3C | 00 | 0<<4|F = 0F | FF | 00 | 0<<4|F = 0F | FF
    frame = codec.encode_command(MotorCommand(p=1.0, v=-65.0, kp=500.0, kd=0.0, t_ff=36.0), R)
    assert frame == bytes.fromhex("8A3C000FFF000FFF")


def test_out_of_range_values_are_clamped_before_encoding() -> None:
    clamped = codec.encode_command(MotorCommand(p=100.0, v=-1e6, kp=9999.0, kd=-3.0, t_ff=1e3), R)
    at_limits = codec.encode_command(MotorCommand(p=12.5, v=-65.0, kp=500.0, kd=0.0, t_ff=36.0), R)
    assert clamped == at_limits == bytes.fromhex("FFFF000FFF000FFF")


@pytest.mark.parametrize("field", ["p", "v", "kp", "kd", "t_ff"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_rejected_naming_the_field(field: str, bad: float) -> None:
    values = {"p": 0.0, "v": 0.0, "kp": 0.0, "kd": 0.0, "t_ff": 0.0, field: bad}
    with pytest.raises(ValueError, match=field):
        codec.encode_command(MotorCommand(**values), R)


def test_reply_frames_of_six_seven_and_eight_bytes() -> None:
    # id 3; p = 0x7FFF -> 32767 * 25 / 65535 - 12.5 = -1.9074e-4 rad
    # v = 0x800 -> 2048 * 130 / 4095 - 65 = 0.015873 rad/s;  t = 0x000 -> -36 N m
    base = bytes.fromhex("037FFF800000")
    for data, extra in ((base, {}), (base + b"\x2a", {"voltage_raw": 42}),
                        (base + b"\x41\x07", {"temperature_raw": 65, "error_code": 7})):
        reply = codec.decode_reply(data, R)
        assert reply.motor_id == 3
        assert reply.p == pytest.approx(32767 * 25 / 65535 - 12.5)
        assert reply.v == pytest.approx(2048 * 130 / 4095 - 65)
        assert reply.t == pytest.approx(-36.0)
        for key in ("voltage_raw", "temperature_raw", "error_code"):
            assert getattr(reply, key) == extra.get(key)


@pytest.mark.parametrize("length", [0, 1, 5, 9])
def test_reply_of_wrong_length_raises_frame_error(length: int) -> None:
    with pytest.raises(codec.FrameError, match=f"{length} bytes"):
        codec.decode_reply(bytes(length), R)


def test_encode_reply_is_byte_exact() -> None:
    # p = 0 -> 0x7FFF; v = 0 -> 0x7FF; t = 0 -> 0x7FF: 05 7F FF 7F F7 FF
    assert codec.encode_reply(5, 0.0, 0.0, 0.0, R) == bytes.fromhex("057FFF7FF7FF")


def test_special_frames() -> None:
    assert codec.ENTER_MOTOR_MODE == bytes.fromhex("FFFFFFFFFFFFFFFC")
    assert codec.EXIT_MOTOR_MODE == bytes.fromhex("FFFFFFFFFFFFFFFD")
    assert codec.SET_ZERO == bytes.fromhex("FFFFFFFFFFFFFFFE")
    assert codec.special_kind(codec.ENTER_MOTOR_MODE) == "enter"
    assert codec.special_kind(bytes.fromhex("7FFF7FF0F53337FF")) is None


def test_command_round_trip_within_one_step() -> None:
    ranges = MotorRanges(t=Range(-144.0, 144.0), v=Range(-50.0, 50.0))
    for i in range(200):
        x = i / 199.0  # sweep each field over its range
        cmd = MotorCommand(
            p=ranges.p.lo + x * 25.0, v=ranges.v.lo + x * 100.0, kp=500.0 * x, kd=5.0 * (1 - x),
            t_ff=ranges.t.lo + x * 288.0,
        )
        back = codec.decode_command(codec.encode_command(cmd, ranges), ranges)
        for name, rng, bits in (("p", ranges.p, 16), ("v", ranges.v, 12), ("kp", ranges.kp, 12),
                                ("kd", ranges.kd, 12), ("t_ff", ranges.t, 12)):
            err = getattr(cmd, name) - getattr(back, name)
            # truncation: the decoded value is at most one step below, never above
            assert -1e-9 <= err <= rng.step(bits) + 1e-9, (name, err)


def test_reply_round_trip_within_one_step() -> None:
    for i in range(100):
        p, v, t = -12.5 + 0.25 * i, -65 + 1.3 * i, -36 + 0.72 * i
        reply = codec.decode_reply(codec.encode_reply(9, p, v, t, R), R)
        assert abs(reply.p - p) <= R.p.step(16) + 1e-9
        assert abs(reply.v - v) <= R.v.step(12) + 1e-9
        assert abs(reply.t - t) <= R.t.step(12) + 1e-9


def test_range_validation() -> None:
    with pytest.raises(ValueError, match="lo < hi"):
        Range(1.0, -1.0)
