"""Control-path messages on the wire: rosbags' CDR codec in place of rclpy's conversion.

Why: rclpy turns a message into C structures and back field by field, creating a Python
object per field. On this 2-core machine that was most of what a small message cost the
control chain: in a warm loop, taking an Odometry cost 57-66 us (rosbags decodes the same
bytes in 12-25 us) and publishing one about 60 us, of which a publish of ready bytes leaves
6 us; right after a thread wakes, each costs two to five times as much. The bytes are the
standard CDR the middleware carries, so every other reader and writer (ros2 topic echo,
bags, rclpy nodes) sees ordinary messages.

A decoded message is a rosbags dataclass with the ROS field names (`msg.header.stamp.sec`,
`msg.pose.pose.position.x`); sequences and arrays of numbers are numpy arrays (read-only
views of the received bytes), strings are `str`. `message()` builds one with every field
at its ROS default, ready to fill and `encode()`.

The control chain's publishers use `FixedEncoder`: a publisher's frame ids, joint names
and sequence lengths never change, so its bytes are built once and each publish writes
only the numbers (2-3 us for an Odometry, against 60 us for rclpy's publish of the message
object). The encoders of the chain's shapes are at the end of this module.
"""

from __future__ import annotations

import itertools
import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

from humanoid_common import contract

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

_NUMPY_TYPES = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "octet": np.uint8,
    "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
    "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64,
    "float32": np.float32, "float64": np.float64,
}


_ENCAPSULATIONS = (b"\x00\x00", b"\x00\x01")  # CDR big-endian, little-endian
# the non-zero defaults the message definitions declare (rosbags' classes carry none)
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
    unknown = sorted(set(fields) - set(values))
    if unknown:
        raise ValueError(f"{type_name} has no field {unknown}")
    values.update(_IDL_DEFAULTS.get(type_name, {}))
    values.update(fields)
    return TYPESTORE.types[type_name](**values)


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


# --- a fast encoder for one message shape ----------------------------------------------------
Slot = tuple[int, str, int]  # (offset in the payload, primitive type, count)


class FixedEncoder:
    """Encodes messages of one shape: a publisher's strings (names, frame ids) and sequence
    lengths never change, so the bytes of `template` are kept and each encode writes only
    the numbers of `fields` into them at offsets found once (CDR alignment, as Fast DDS and
    rosbags lay them out).

    fields: paths into the message, "header.stamp.sec", "position" (a whole numeric
    sequence or array), "pose.pose" or "poses.1" (a message whose fields are all float64,
    as one block: a Pose is position x, y, z then orientation x, y, z, w). `encode(*values)`
    takes one value per field in that order: a number, or an array of the slot's length
    (another length raises ValueError). The offsets are checked when the encoder is built:
    distinct values written through them must decode, by rosbags, to the same fields.

    Why: rclpy's publish converts the message field by field (about 60 us for an Odometry
    in a warm loop, 80 us more right after a wake-up); this is one copy per field.
    """

    def __init__(self, template: Any, fields: tuple[str, ...]) -> None:
        self.type_name = template.__msgtype__
        self.fields = fields
        layout: dict[str, Slot] = {}
        _layout(template, self.type_name, 0, "", layout)
        missing = [f for f in fields if f not in layout]
        if missing:
            raise ValueError(f"{self.type_name} has no numeric field or float64 block {missing}")
        self._buffer = bytearray(encode(template))
        self._views = [np.frombuffer(self._buffer, _NUMPY_TYPES[prim], count, 4 + offset)
                       for offset, prim, count in (layout[f] for f in fields)]
        self._check()

    def encode(self, *values: Any) -> bytes:
        """The message's bytes with `values` (one per field) written in."""
        for view, value in zip(self._views, values, strict=True):
            view[:] = value
        return bytes(self._buffer)

    def _check(self) -> None:
        """Write distinct values through every slot, decode with rosbags, compare."""
        probes = [np.arange(1, len(v) + 1, dtype=v.dtype) + 10 * k for k, v in enumerate(self._views)]
        decoded = decode(self.encode(*probes), self.type_name)
        for path, probe in zip(self.fields, probes, strict=True):
            got = np.atleast_1d(_numbers(_resolve(decoded, path))).astype(probe.dtype)
            if not np.array_equal(got, probe):
                raise AssertionError(f"FixedEncoder offsets wrong for {self.type_name}.{path}: {got} != {probe}")


def _align(pos: int, size: int) -> int:
    return pos + (-pos % size)


def _layout(msg: Any, type_name: str, pos: int, prefix: str, out: dict[str, Slot]) -> int:
    """Record the slot of every numeric field of msg (and float64 blocks); return the end."""
    for name, (node_type, detail) in TYPESTORE.fielddefs[type_name][1]:
        path, value = prefix + name, getattr(msg, name)
        if node_type == Nodetype.BASE:
            pos = _primitive(detail[0], pos, path, 1, value, out)
        elif node_type == Nodetype.NAME:
            pos = _nested(value, detail, pos, path, out)
        else:
            element, _ = detail
            if node_type == Nodetype.SEQUENCE:
                pos = _align(pos, 4) + 4  # the element count
            if element[0] == Nodetype.BASE and element[1][0] != "string":
                pos = _primitive(element[1][0], pos, path, len(value), value, out)
            else:
                for k, item in enumerate(value):
                    if element[0] == Nodetype.NAME:
                        pos = _nested(item, element[1], pos, f"{path}.{k}", out)
                    else:
                        pos = _primitive("string", pos, f"{path}.{k}", 1, item, out)
    return pos


def _primitive(prim: str, pos: int, path: str, count: int, value: Any, out: dict[str, Slot]) -> int:
    if prim == "string":
        return _align(pos, 4) + 4 + len(value.encode()) + 1  # length, characters, NUL
    if count == 0:
        return pos
    size = np.dtype(_NUMPY_TYPES[prim]).itemsize
    pos = _align(pos, size)
    out[path] = (pos, prim, count)
    return pos + size * count


def _nested(msg: Any, type_name: str, pos: int, path: str, out: dict[str, Slot]) -> int:
    """A nested message; if its fields are all float64 and contiguous, also one block."""
    before = set(out)
    end = _layout(msg, type_name, pos, path + ".", out)
    new = set(out) - before
    slots = sorted(out[p] for p in new if not any(q.startswith(p + ".") for q in new))  # leaves, not blocks
    contiguous = all(a[0] + 8 * a[2] == b[0] for a, b in itertools.pairwise(slots))
    if slots and contiguous and all(s[1] == "float64" for s in slots):
        out[path] = (slots[0][0], "float64", sum(s[2] for s in slots))
    return end


def _resolve(msg: Any, path: str) -> Any:
    for part in path.split("."):
        msg = msg[int(part)] if part.isdigit() else getattr(msg, part)
    return msg


def _numbers(value: Any) -> Any:
    """A field's numbers in field order (a message's float64 leaves, flattened)."""
    if hasattr(value, "__msgtype__"):
        return np.concatenate([np.atleast_1d(_numbers(getattr(value, name)))
                               for name, _ in TYPESTORE.fielddefs[value.__msgtype__][1]])
    return value


# --- encoders of the control chain's message shapes ----------------------------------------------
STAMP = ("header.stamp.sec", "header.stamp.nanosec")


def stamp_to_sec(stamp: Any) -> float:
    """A builtin_interfaces/Time (any object with sec and nanosec) in seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def stamp_fields(seconds: float) -> tuple[int, int]:
    """A time in seconds as a stamp's (sec, nanosec)."""
    ns = round(seconds * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def joint_state_encoder(names: Sequence[str], fields: Sequence[str]) -> FixedEncoder:
    """sensor_msgs/JointState for `names` with the float64 sequences `fields` filled (the
    others empty); encode(sec, nanosec, *arrays in the order of fields)."""
    values = {f: np.zeros(len(names)) for f in fields}
    return FixedEncoder(message("sensor_msgs/msg/JointState", name=list(names), **values), (*STAMP, *fields))


def pose_array_encoder(count: int, frame_id: str) -> FixedEncoder:
    """geometry_msgs/PoseArray of `count` poses; encode(sec, nanosec, *poses), each pose
    (x, y, z, qx, qy, qz, qw)."""
    template = message("geometry_msgs/msg/PoseArray", poses=[message("geometry_msgs/msg/Pose") for _ in range(count)])
    template.header.frame_id = frame_id
    return FixedEncoder(template, (*STAMP, *(f"poses.{k}" for k in range(count))))


def yaw_pose(position: Any, yaw: float) -> np.ndarray:
    """(x, y, z, qx, qy, qz, qw) of a pose at `position` turned by `yaw` about z."""
    return np.array([position[0], position[1], position[2], 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])


def gait_phase_encoder() -> FixedEncoder:
    """The contract's gait_phase (std_msgs/Float64MultiArray, one dimension labelled with
    the field names); encode(values in contract.GAIT_PHASE_FIELDS order)."""
    n = len(contract.GAIT_PHASE_FIELDS)
    dim = message("std_msgs/msg/MultiArrayDimension", label=contract.GAIT_PHASE_LABEL, size=n, stride=n)
    layout = message("std_msgs/msg/MultiArrayLayout", dim=[dim])
    return FixedEncoder(message("std_msgs/msg/Float64MultiArray", layout=layout, data=np.zeros(n)), ("data",))
