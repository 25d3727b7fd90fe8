"""rosbag2 files through the rosbags library (no ROS import): storage choice, types, write, read.

rosbags 0.11.9 writes rosbag2 metadata version 9, the version Jazzy's rosbag2 writes, in
MCAP or sqlite3 storage; its message definitions and RIHS01 type hashes come from the
Jazzy typestore, so `ros2 bag info/play` and Foxglove open the result.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
DEFAULT_STORAGE = "mcap"  # what Jazzy's `ros2 bag record` writes by default


class BagError(ValueError):
    """A bag that cannot be written or read as asked; the message says why."""


def storage_plugin(name: str) -> StoragePlugin:
    """'mcap' or 'sqlite3' -> the rosbags plugin; BagError naming the choices otherwise."""
    try:
        return STORAGES[name]
    except KeyError:
        raise BagError(f"storage {name!r} is not one of {sorted(STORAGES)}") from None


def jazzy_typestore() -> Typestore:
    """Message definitions of ROS 2 Jazzy (all the standard messages the contract uses)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _msg_file(msgtype: str) -> Path | None:
    """share/<pkg>/msg/<Name>.msg of a type under AMENT_PREFIX_PATH, if installed."""
    package, kind, name = msgtype.split("/")
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        path = Path(prefix) / "share" / package / kind / f"{name}.msg"
        if path.is_file():
            return path
    return None


def ensure_type(typestore: Typestore, msgtype: str) -> bool:
    """True if the typestore knows msgtype, registering it from its installed .msg if needed.

    Only types outside the Jazzy store need this (a project's own messages); their fields
    must themselves be known types.
    """
    if msgtype in typestore.fielddefs:
        return True
    path = _msg_file(msgtype)
    if path is None:
        return False
    try:
        typestore.register(get_types_from_msg(path.read_text(encoding="utf-8"), msgtype))
        typestore.generate_msgdef(msgtype, ros_version=2)  # fails now if a field type is unknown
    except Exception:  # any parse failure means "cannot describe this type"
        return False
    return True


class BagWriter:
    """One rosbag2 being written: topics added as they are discovered, messages as received."""

    def __init__(self, path: Path, storage: str = DEFAULT_STORAGE, typestore: Typestore | None = None) -> None:
        plugin = storage_plugin(storage)
        if path.exists():
            raise BagError(f"output {path} exists already; choose a new name (rosbag2 never overwrites)")
        if not path.parent.is_dir():
            raise BagError(f"output directory {path.parent} does not exist")
        self.path = path
        self.typestore = typestore or jazzy_typestore()
        self._writer = Writer(path, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos]) -> bool:
        """Register a topic; False (nothing added) if its type cannot be described."""
        if topic in self._connections:
            return True
        if not ensure_type(self.typestore, msgtype):
            return False
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(offered_qos)
        )
        self.counts[topic] = 0
        return True

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized (CDR) message as received; the bytes are not touched."""
        self._writer.write(self._connections[topic], int(log_time_ns), data)
        self.counts[topic] += 1

    def flush(self) -> int:
        """Make everything written so far survive a crash of this process (SIGKILL): the
        pending MCAP chunk, with the schema and channel records it holds, goes to the file
        (bag_recover reads such a file back). The number of messages on disk. sqlite3 bags
        are left to the database (rosbags commits them at close).

        rosbags' MCAP writer buffers a chunk of 1 MB in memory and writes the summary at
        close; its storage object is not public API, so this uses the pinned rosbags
        (constraints.txt) as it is, and test_bag_recover checks it."""
        storage = getattr(self._writer, "storage", None)
        if hasattr(storage, "close_chunk") and storage.chunk.bio.tell() > 0:
            storage.close_chunk()
            storage.bio.flush()
        return sum(self.counts.values())

    def set_custom_data(self, key: str, value: str) -> None:
        """A key-value pair in the bag's metadata.yaml (rosbag2 custom_data)."""
        self._writer.set_custom_data(key, value)

    def close(self) -> None:
        """Finalise: index/summary and metadata.yaml; the bag is unreadable before this."""
        self._writer.close()


@dataclass(frozen=True)
class BagTopic:
    """A topic as a bag describes it."""

    name: str
    msgtype: str
    count: int
    offered_qos: tuple[Qos, ...]


def open_reader(path: Path) -> Reader:
    """An opened rosbags Reader; BagError saying what is wrong with the path otherwise. A bag
    whose recorder died before closing it is recovered first (bag_recover: a complete copy
    beside it, `<bag>.recovered`, holding every message up to the recorder's last flush)."""
    from humanoid_common.bag_recover import crashed_mcap, recover

    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    if path.is_dir() and crashed_mcap(path) is not None:
        path = recover(path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise BagError(f"{path} is not a rosbag2 directory (no metadata.yaml; was the recording finalised?)")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:  # rosbags raises several types; the user needs the reason
        raise BagError(f"cannot read bag {path}: {err}") from err
    return reader


def bag_topics(reader: Reader) -> dict[str, BagTopic]:
    """Topics of an open bag by name (first connection of a topic wins)."""
    out: dict[str, BagTopic] = {}
    for conn in reader.connections:
        qos = tuple(getattr(conn.ext, "offered_qos_profiles", ()) or ())
        if conn.topic not in out:
            out[conn.topic] = BagTopic(conn.topic, conn.msgtype, conn.msgcount, qos)
    return out


def read_messages(reader: Reader, topics: Sequence[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log time ns, serialized bytes) in log-time order, optionally for some topics."""
    conns = [c for c in reader.connections if topics is None or c.topic in topics]
    if not conns:
        return  # rosbags reads an empty connection list as "all connections"
    for conn, timestamp, data in reader.messages(connections=conns):
        yield conn.topic, timestamp, bytes(data)
