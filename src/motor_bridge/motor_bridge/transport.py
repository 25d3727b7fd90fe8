"""CAN transport: which python-can bus to open, and a loopback-only UDP bus for this machine.

Why a custom bus: SocketCAN/vcan does not exist in this kernel, python-can's `virtual`
interface only connects buses inside one process, and `udp_multicast` routes out of the
network interface unless confined to a namespace. `UdpLoopbackBus` is a python-can
`BusABC` that sends each CAN frame as one UDP datagram from 127.0.0.1:LOCAL to
127.0.0.1:REMOTE. The address is fixed to loopback in code (not configurable), so no
frame can leave the machine. One bus connects exactly two endpoints (bridge and
emulator), which is all a point-to-point test bench needs. The socket is connected to its
peer, so the kernel delivers only the peer's datagrams: another local process cannot
inject a reply into the bridge or a command into the emulator, and a flood from it costs
neither side a wake-up (it is dropped before the socket, uncounted). A real CAN bus gives
no such guarantee: any node on it may send any id, and frames carry no sender; there the
bridge can only judge ids, lengths and timing.

Datagram layout (little endian), per frame: uint32 arbitration id, uint8 flags (bit 0
extended id, bit 1 remote frame, bit 2 error frame), uint8 DLC, then DLC data bytes (0..8).
A datagram holds one frame (`send`) or the frames of one bus cycle back to back
(`send_batch`): the bridge's commands of a cycle and the emulator's replies to them travel
as one datagram per bus, so each side wakes once per bus and cycle instead of once per
frame (docs/benchmarks/motor_bridge.md: a quarter less CPU on each side at 500 Hz). A
datagram with any malformed frame is dropped whole. The frames of a batch are delivered one by one by `recv`, in order.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import can

from motor_bridge.motor_map import BusSpec

LOOPBACK = "127.0.0.1"
UDP_LOOPBACK = "udp_loopback"
_HEADER = struct.Struct("<IBB")
_FLAG_EXTENDED, _FLAG_REMOTE, _FLAG_ERROR = 1, 2, 4
MAX_DATAGRAM = 4096  # bytes: 292 frames of 14 bytes, more than any bus of a robot carries


def parse_channel(channel: str) -> tuple[int, int]:
    """'LOCAL:REMOTE' -> (local port, remote port); ValueError naming the channel."""
    try:
        local, remote = (int(x) for x in channel.split(":"))
    except ValueError as err:
        raise ValueError(f"udp_loopback channel {channel!r} must be 'LOCAL_PORT:REMOTE_PORT'") from err
    if not (0 <= local <= 65535 and 1 <= remote <= 65535):
        raise ValueError(f"udp_loopback channel {channel!r}: ports out of range")
    return local, remote


def mirror_channel(interface: str, channel: str) -> str:
    """The channel the other end (emulator) opens: swapped ports for udp_loopback."""
    if interface == UDP_LOOPBACK:
        local, remote = parse_channel(channel)
        return f"{remote}:{local}"
    return channel


def pack_frame(msg: can.Message) -> bytes:
    """One CAN frame -> datagram bytes."""
    flags = (_FLAG_EXTENDED * msg.is_extended_id) | (_FLAG_REMOTE * msg.is_remote_frame) | (
        _FLAG_ERROR * msg.is_error_frame)
    data = bytes(msg.data)
    return _HEADER.pack(msg.arbitration_id, flags, len(data)) + data


def unpack_frame(datagram: bytes, timestamp: float) -> can.Message | None:
    """Datagram of one frame -> CAN frame, or None when it is not exactly one well-formed frame."""
    frames = unpack_frames(datagram, timestamp)
    return frames[0] if frames is not None and len(frames) == 1 else None


def unpack_frames(datagram: bytes, timestamp: float) -> list[can.Message] | None:
    """Datagram -> its CAN frames in order, or None when any of them is malformed (the
    datagram is dropped, like a frame with a bad CRC)."""
    frames = []
    offset = 0
    while offset < len(datagram):
        if len(datagram) - offset < _HEADER.size:
            return None
        arb_id, flags, dlc = _HEADER.unpack_from(datagram, offset)
        offset += _HEADER.size
        if dlc > 8 or len(datagram) - offset < dlc:
            return None
        frames.append(can.Message(
            timestamp=timestamp, arbitration_id=arb_id, is_extended_id=bool(flags & _FLAG_EXTENDED),
            is_remote_frame=bool(flags & _FLAG_REMOTE), is_error_frame=bool(flags & _FLAG_ERROR),
            dlc=dlc, data=datagram[offset:offset + dlc],
        ))
        offset += dlc
    return frames or None


class UdpLoopbackBus(can.BusABC):
    """python-can bus over UDP on 127.0.0.1 between two processes (see module docstring)."""

    def __init__(self, channel: str, can_filters: Any = None, **kwargs: Any) -> None:
        local, remote = parse_channel(channel)
        self.channel_info = f"udp_loopback {LOOPBACK}:{local} -> {LOOPBACK}:{remote}"
        self.dropped = 0  # datagrams that were not well-formed frames
        self._dest = (LOOPBACK, remote)
        self._received: deque[can.Message] = deque()  # the rest of the last batch, not yet taken
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((LOOPBACK, local))
            self._sock.connect(self._dest)  # only the peer's datagrams are received
        except OSError as err:
            self._sock.close()
            raise can.CanInitializationError(f"{self.channel_info}: cannot bind: {err}") from err
        self._sock.setblocking(False)
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    @property
    def local_port(self) -> int:
        return int(self._sock.getsockname()[1])

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send one frame; CanOperationError when the socket buffer is full (a full tx queue)."""
        self._send_datagram(pack_frame(msg))

    def send_batch(self, msgs: Sequence[can.Message]) -> None:
        """Send several frames in one datagram (one bus cycle); errors as send()."""
        if msgs:
            self._send_datagram(b"".join(pack_frame(m) for m in msgs))

    def _send_datagram(self, datagram: bytes) -> None:
        try:
            self._sock.send(datagram)
        except ConnectionRefusedError:
            return  # the peer is not up (yet): the frame is lost, as on a bus nobody acknowledges
        except BlockingIOError as err:
            raise can.CanOperationError(f"{self.channel_info}: transmit buffer full") from err
        except OSError as err:
            raise can.CanOperationError(f"{self.channel_info}: send failed: {err}") from err

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._received:
            return self._received.popleft(), False
        while True:
            try:
                datagram = self._sock.recv(MAX_DATAGRAM)
            except BlockingIOError:
                if timeout == 0 or not select.select([self._sock], [], [], timeout)[0]:
                    return None, False
                continue
            except ConnectionRefusedError:
                # Linux reports an earlier datagram to a closed port here; the peer is not up yet.
                continue
            frames = unpack_frames(datagram, time.time())
            if frames is None:
                self.dropped += 1
                continue
            self._received.extend(frames[1:])
            return frames[0], False

    def fileno(self) -> int:
        return self._sock.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        self._sock.close()


def open_bus(spec: BusSpec, mirrored: bool = False) -> can.BusABC:
    """Open the python-can bus of a BusSpec; mirrored=True opens the other end (emulator side).

    udp_loopback is this module's bus; every other interface (socketcan on the robot,
    virtual in tests) goes through can.Bus.
    """
    channel = mirror_channel(spec.interface, spec.channel) if mirrored else spec.channel
    if spec.interface == UDP_LOOPBACK:
        return UdpLoopbackBus(channel)
    return can.Bus(interface=spec.interface, channel=channel)


def send_frames(bus: can.BusABC, msgs: Sequence[can.Message]) -> None:
    """The frames of one cycle onto a bus: one datagram where the bus batches, else frame by frame."""
    if isinstance(bus, UdpLoopbackBus):
        bus.send_batch(msgs)
        return
    for msg in msgs:
        bus.send(msg, timeout=0.0)


def wait_readable(buses: list[can.BusABC], timeout: float) -> None:
    """Block until a bus may have a frame or timeout (s) passes; select when buses have fds."""
    if timeout <= 0.0:
        return
    try:
        fds = [bus.fileno() for bus in buses]
    except (NotImplementedError, AttributeError, OSError):
        time.sleep(min(timeout, 2e-4))  # e.g. the virtual bus: no fd, poll briefly
        return
    select.select(fds, [], [], timeout)
