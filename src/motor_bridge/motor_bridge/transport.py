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

Datagram layout (little endian): uint32 arbitration id, uint8 flags (bit 0 extended id,
bit 1 remote frame, bit 2 error frame), uint8 DLC, then DLC data bytes (0..8).
"""

from __future__ import annotations

import select
import socket
import struct
import time
from typing import Any

import can

from motor_bridge.motor_map import BusSpec

LOOPBACK = "127.0.0.1"
UDP_LOOPBACK = "udp_loopback"
_HEADER = struct.Struct("<IBB")
_FLAG_EXTENDED, _FLAG_REMOTE, _FLAG_ERROR = 1, 2, 4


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
    """Datagram -> CAN frame, or None when it is not a well-formed frame (dropped, like a bad CRC)."""
    if len(datagram) < _HEADER.size:
        return None
    arb_id, flags, dlc = _HEADER.unpack_from(datagram)
    data = datagram[_HEADER.size:]
    if dlc > 8 or len(data) != dlc:
        return None
    return can.Message(
        timestamp=timestamp, arbitration_id=arb_id, is_extended_id=bool(flags & _FLAG_EXTENDED),
        is_remote_frame=bool(flags & _FLAG_REMOTE), is_error_frame=bool(flags & _FLAG_ERROR),
        dlc=dlc, data=data,
    )


class UdpLoopbackBus(can.BusABC):
    """python-can bus over UDP on 127.0.0.1 between two processes (see module docstring)."""

    def __init__(self, channel: str, can_filters: Any = None, **kwargs: Any) -> None:
        local, remote = parse_channel(channel)
        self.channel_info = f"udp_loopback {LOOPBACK}:{local} -> {LOOPBACK}:{remote}"
        self.dropped = 0  # datagrams that were not well-formed frames
        self._dest = (LOOPBACK, remote)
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
        try:
            self._sock.send(pack_frame(msg))
        except ConnectionRefusedError:
            return  # the peer is not up (yet): the frame is lost, as on a bus nobody acknowledges
        except BlockingIOError as err:
            raise can.CanOperationError(f"{self.channel_info}: transmit buffer full") from err
        except OSError as err:
            raise can.CanOperationError(f"{self.channel_info}: send failed: {err}") from err

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        while True:
            try:
                datagram = self._sock.recv(64)
            except BlockingIOError:
                if timeout == 0 or not select.select([self._sock], [], [], timeout)[0]:
                    return None, False
                continue
            except ConnectionRefusedError:
                # Linux reports an earlier datagram to a closed port here; the peer is not up yet.
                continue
            msg = unpack_frame(datagram, time.time())
            if msg is None:
                self.dropped += 1
                continue
            return msg, False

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
