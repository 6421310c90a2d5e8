"""Readers of serialized (CDR) `tip_pose` and `applied_pressure` messages, for raw subscriptions.

A raw subscription (`create_subscription(..., raw=True)`) hands the callback the bytes the rmw
received, skipping rclpy's conversion into Python message objects (~17 us for a PoseStamped here,
more than the numbers it carries are worth at 250-1000 Hz). These functions read the few fields a
node needs straight from the bytes and validate them exactly as the message readers do
(`tip_from_pose`, `finite_values`, `lockstep_stamp`), with the same errors.

Layout: a 4-byte encapsulation header (0x00 0x01: little-endian plain CDR, what rmw_fastrtps and
rmw_cyclonedds write for these types), then the fields in order, each aligned to its size relative to
the end of the header; a string is a uint32 length (with its NUL) and its bytes, a sequence a uint32
count and its elements. Anything else (another encapsulation, a truncated message) is a BridgeError.
"""

from __future__ import annotations

import math
import struct

from msg_bridges.pressure import LOCKSTEP_PREFIX
from msg_bridges.timing import NS_PER_S
from msg_bridges.validation import Array, BridgeError, check_frame, finite_values

CDR_LE = b'\x00\x01'
_BODY = 4  # the encapsulation header's length: alignment counts from here
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')
_U32_PAIR = struct.Struct('<II')
_POSE = struct.Struct('<7d')


class _Reader:
    """A cursor over one CDR message body (little-endian, alignment relative to the body)."""

    def __init__(self, data: bytes, what: str) -> None:
        if data[:2] != CDR_LE:
            msg = f'{what}: not little-endian CDR (encapsulation {data[:2].hex() or "missing"})'
            raise BridgeError(msg)
        self.data, self.what, self.pos = data, what, _BODY

    def align(self, size: int) -> None:
        self.pos += -(self.pos - _BODY) % size

    def need(self, size: int) -> int:
        """The offset of the next `size` bytes (advancing past them); BridgeError when the message is shorter."""
        start = self.pos
        if start + size > len(self.data):
            msg = f'{self.what}: truncated serialized message ({len(self.data)} bytes)'
            raise BridgeError(msg)
        self.pos = start + size
        return start

    def u32(self) -> int:
        self.align(4)
        value: int = _U32.unpack_from(self.data, self.need(4))[0]
        return value

    def string(self) -> str:
        size = self.u32()
        start = self.need(size)
        if size == 0 or self.data[start + size - 1] != 0:
            msg = f'{self.what}: malformed string in the serialized message'
            raise BridgeError(msg)
        return self.data[start:start + size - 1].decode('utf-8', errors='replace')


def tip_from_pose_cdr(data: bytes, base_frame: str) -> tuple[int, Array]:
    """(header stamp [ns], tip position [m]) of a serialized geometry_msgs/PoseStamped.

    Checked as `tip_from_pose` checks the message: the frame, finite entries, a unit quaternion.

    Raises:
        BridgeError: malformed bytes, a frame other than base_frame, a non-finite entry, or a
            quaternion far from unit length.
    """
    reader = _Reader(data, 'tip pose')
    sec, nanosec = _STAMP.unpack_from(data, reader.need(8))
    check_frame(reader.string(), base_frame, 'tip pose')
    reader.align(8)
    values = _POSE.unpack_from(data, reader.need(_POSE.size))
    position = finite_values(values[:3], 'tip pose position')
    finite_values(values[3:], 'tip pose orientation')
    norm = math.sqrt(sum(v * v for v in values[3:]))
    if abs(norm - 1.0) > 1e-3:
        text = f'tip pose orientation is not a unit quaternion (norm {norm:.6g})'
        raise BridgeError(text)
    return sec * NS_PER_S + nanosec, position


def pressures_from_cdr(data: bytes, what: str, length: int,
                       pressure_max: float | None = None) -> tuple[int | None, Array]:
    """(lockstep stamp [ns] or None, values) of a serialized std_msgs/Float64MultiArray.

    The stamp is that of `lockstep_stamp` (the label `lockstep:<ns>` of layout.dim[0]; None without
    one), the values those of `finite_values(msg.data, what, length)`, within [0, pressure_max] when
    pressure_max is given.

    Raises:
        BridgeError: malformed bytes, a lockstep label without integer nanoseconds, the wrong number
            of entries, a non-finite entry or one outside [0, pressure_max].
    """
    reader = _Reader(data, what)
    labels = []
    for _ in range(reader.u32()):
        labels.append(reader.string())
        reader.align(4)
        reader.need(_U32_PAIR.size)  # size, stride
    reader.u32()  # data_offset
    count = reader.u32()
    reader.align(8)
    offset = reader.need(8 * count)
    values = finite_values(struct.unpack_from(f'<{count}d', data, offset), what, length)
    if pressure_max is not None and (values.min() < 0.0 or values.max() > pressure_max):
        text = f'{what} outside [0, {pressure_max:g}] Pa: {values.tolist()}'
        raise BridgeError(text)
    if not labels or not labels[0].startswith(LOCKSTEP_PREFIX):
        return None, values
    try:
        return int(labels[0][len(LOCKSTEP_PREFIX):]), values
    except ValueError:
        msg = f"lockstep label '{labels[0]}' does not end in integer nanoseconds"
        raise BridgeError(msg) from None
