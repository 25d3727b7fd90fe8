"""Control-path messages on the wire: rosbags' CDR codec in place of rclpy's conversion.

Why: rclpy turns a message into C structures and back field by field, creating a Python
object per field. On this 2-core machine that was most of what a small message cost the
control chain: in a warm loop, taking an Odometry cost 66 us (rosbags decodes the same
bytes in 12 us) and publishing one 60 us, of which a serialised publish leaves 6 us;
right after a thread wakes, each costs two to three times as much. The bytes are the
standard CDR the middleware carries, so every other reader and writer (ros2 topic echo,
bags, rclpy nodes) sees ordinary messages.

A decoded message is a rosbags dataclass with the ROS field names (`msg.header.stamp.sec`,
`msg.pose.pose.position.x`); sequences and arrays of numbers are numpy arrays (read-only
views of the received bytes), strings are `str`. `message()` builds one with every field
at its ROS default, ready to fill and `encode()`.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

_NUMPY_TYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
    "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
}


# the non-zero defaults the message definitions declare (rosbags' classes carry none)
_ENCAPSULATIONS = (b"\x00\x00", b"\x00\x01")  # CDR big-endian, little-endian
_IDL_DEFAULTS: dict[str, dict[str, Any]] = {"geometry_msgs/msg/Quaternion": {"w": 1.0}}


class MalformedMessageError(ValueError):
    """Bytes that are not a CDR message of the expected type."""


def decode(raw: bytes | memoryview, type_name: str) -> Any:
    """CDR bytes -> a message of `type_name` ("sensor_msgs/msg/JointState"); raises
    MalformedMessageError (never another error) for bytes that are not one."""
    if len(raw) < 4 or bytes(raw[:2]) not in _ENCAPSULATIONS:
        raise MalformedMessageError(f"not a {type_name}: no CDR encapsulation header")
    definition = TYPESTORE.get_msgdef(type_name)
    decoder = definition.deserialize_cdr_le if raw[1] else definition.deserialize_cdr_be
    try:
        # bytes after the message are ignored, as rclpy's deserialisation does: serialisers
        # differ in their trailing padding (rmw_serialize pads a JointState with empty
        # trailing sequences by 8 bytes, which rosbags' own size check refuses)
        message, _ = decoder(memoryview(raw)[4:], 0, definition.cls, TYPESTORE)
    except (SerdeError, struct.error, UnicodeDecodeError, ValueError, IndexError, TypeError, OverflowError) as err:
        raise MalformedMessageError(f"not a {type_name}: {err}") from err
    return message


def encode(msg: Any) -> bytes:
    """A message built by `message()` (or decoded) -> its CDR bytes, for Publisher.publish."""
    return bytes(TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def message(type_name: str, **fields: Any) -> Any:
    """A message of `type_name` with every field at its ROS default (0, "", empty
    sequences, zero arrays; a quaternion's w 1), then the given fields set."""
    values = {name: _default(kind) for name, kind in TYPESTORE.fielddefs[type_name][1]}
    values.update(_IDL_DEFAULTS.get(type_name, {}))
    values.update(fields)
    return TYPESTORE.types[type_name](**values)


def float64_array(values: Any) -> np.ndarray:
    """A float64[] field's value: a contiguous float64 array (what encode() writes)."""
    return np.ascontiguousarray(values, dtype=np.float64)


def _default(kind: tuple[Any, Any]) -> Any:
    node_type, detail = kind
    if node_type == Nodetype.BASE:
        name = detail[0]
        return "" if name == "string" else _NUMPY_TYPES[name](0).item()
    if node_type == Nodetype.NAME:
        return message(detail)
    element, length = detail
    if element[0] == Nodetype.BASE and element[1][0] != "string":
        return np.zeros(length if node_type == Nodetype.ARRAY else 0, dtype=_NUMPY_TYPES[element[1][0]])
    if node_type == Nodetype.ARRAY:
        return [_default(element) for _ in range(length)]
    return []
