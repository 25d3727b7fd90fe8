"""UDP-loopback python-can bus: frames survive the trip, bad datagrams are dropped, nothing leaves 127.0.0.1."""

from __future__ import annotations

import select
import socket

import can
import pytest

from motor_bridge.motor_map import BusSpec
from motor_bridge.transport import (
    LOOPBACK,
    UdpLoopbackBus,
    mirror_channel,
    open_bus,
    pack_frame,
    parse_channel,
    send_frames,
    unpack_frame,
    unpack_frames,
)


def test_pack_unpack_round_trip() -> None:
    msg = can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(range(8)))
    back = unpack_frame(pack_frame(msg), 1.0)
    assert back is not None and back.arbitration_id == 0x7FF and bytes(back.data) == bytes(range(8))
    assert not back.is_extended_id and back.dlc == 8


@pytest.mark.parametrize("datagram", [b"", b"\x01\x00", pack_frame(can.Message(data=b"\x01\x02"))[:-1],
                                      b"\x01\x00\x00\x00\x00\x09" + bytes(9)])
def test_malformed_datagrams_are_not_frames(datagram: bytes) -> None:
    assert unpack_frame(datagram, 0.0) is None


def test_a_batch_is_its_frames_in_order_or_nothing() -> None:
    msgs = [can.Message(arbitration_id=i, is_extended_id=False, data=bytes([i] * i)) for i in (1, 2, 8)]
    datagram = b"".join(pack_frame(m) for m in msgs)
    assert len(datagram) == 3 * 6 + 1 + 2 + 8
    back = unpack_frames(datagram, 2.0)
    assert back is not None
    assert [(m.arbitration_id, bytes(m.data), m.timestamp) for m in back] == [
        (1, b"\x01", 2.0), (2, b"\x02\x02", 2.0), (8, bytes([8] * 8), 2.0)]
    assert unpack_frame(datagram, 0.0) is None  # one frame expected, three given
    assert unpack_frames(datagram[:-1], 0.0) is None  # the last frame cut short: the whole datagram goes
    assert unpack_frames(datagram + b"\x01", 0.0) is None  # trailing bytes that are no frame
    assert unpack_frames(b"", 0.0) is None


def test_a_batch_crosses_the_bus_as_one_datagram_and_is_read_frame_by_frame() -> None:
    a = UdpLoopbackBus("0:1")
    port_a = a.local_port
    a.shutdown()
    b = UdpLoopbackBus(f"0:{port_a}")
    a = UdpLoopbackBus(f"{port_a}:{b.local_port}")
    try:
        msgs = [can.Message(arbitration_id=i, is_extended_id=False, data=bytes([i])) for i in range(1, 6)]
        send_frames(a, msgs)
        assert _readable(b) and len(b._sock.recv(4096, socket.MSG_PEEK)) == 5 * 7  # one datagram
        got = [b.recv(timeout=1.0) for _ in range(5)]
        assert [m.arbitration_id for m in got if m is not None] == [1, 2, 3, 4, 5]
        assert b.recv(timeout=0.0) is None
        a._sock.send(pack_frame(msgs[0]) + b"\x01\x02")  # one good frame, then garbage: dropped whole
        assert b.recv(timeout=0.2) is None and b.dropped == 1
    finally:
        a.shutdown()
        b.shutdown()


def _readable(bus: UdpLoopbackBus) -> bool:
    return bool(select.select([bus.fileno()], [], [], 1.0)[0])


def test_channels() -> None:
    assert parse_channel("47100:47101") == (47100, 47101)
    assert mirror_channel("udp_loopback", "47100:47101") == "47101:47100"
    assert mirror_channel("socketcan", "can0") == "can0"
    with pytest.raises(ValueError, match="LOCAL_PORT:REMOTE_PORT"):
        parse_channel("can0")


def test_two_processes_worth_of_buses_talk_over_loopback_only() -> None:
    a = UdpLoopbackBus("0:1")  # bind an ephemeral port first, then point the pair at each other
    port_a = a.local_port
    a.shutdown()
    b = open_bus(BusSpec("can0", "udp_loopback", f"0:{port_a}"))
    a = open_bus(BusSpec("can0", "udp_loopback", f"{port_a}:{b.local_port}"))
    try:
        assert a._sock.getsockname()[0] == LOOPBACK and a._dest[0] == LOOPBACK
        a.send(can.Message(arbitration_id=3, is_extended_id=False, data=b"\x01\x02\x03"))
        msg = b.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == 3 and bytes(msg.data) == b"\x01\x02\x03"
        # garbage from the peer is dropped and counted, not delivered
        a._sock.send(b"\xff")
        assert b.recv(timeout=0.2) is None and b.dropped == 1
        # another local process's frames, well formed or not, never reach the bus
        forged = pack_frame(can.Message(arbitration_id=3, is_extended_id=False, data=b"\x09"))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
            for _ in range(100):
                stranger.sendto(forged, (LOOPBACK, b.local_port))
            stranger.sendto(b"\xff", (LOOPBACK, b.local_port))
        assert b.recv(timeout=0.2) is None and b.dropped == 1
        a.send(can.Message(arbitration_id=4, is_extended_id=False, data=b"\x04"))  # the peer still gets through
        msg = b.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == 4
    finally:
        a.shutdown()
        b.shutdown()


def test_port_in_use_is_an_initialisation_error() -> None:
    a = UdpLoopbackBus("0:1")
    try:
        with pytest.raises(can.CanInitializationError, match="cannot bind"):
            UdpLoopbackBus(f"{a.local_port}:1")
    finally:
        a.shutdown()
