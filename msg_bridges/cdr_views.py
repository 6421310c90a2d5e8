"""Readers of serialized (CDR) `backbone` (nav_msgs/Path) and wrench (geometry_msgs/WrenchStamped) messages.

For raw subscriptions of the viewers, as `msg_bridges.cdr` reads `tip_pose` and `applied_pressure`:
rclpy's conversion of a 21-point Path builds 21 PoseStamped, 21 Headers and 63 small objects
(about 1 ms here), for a few hundred floats. These read the numbers straight from the bytes and check
them as `points_from_path` / `wrench_from_msg` do, with the same errors.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from msg_bridges.cdr import _POSE, _Reader
from msg_bridges.timing import NS_PER_S
from msg_bridges.validation import Array, BridgeError, check_frame, finite_values

_STAMP = struct.Struct('<iI')
_WRENCH = struct.Struct('<6d')


def _header(reader: _Reader, base_frame: str, what: str) -> int:
    """Read a std_msgs/Header, check its frame; its stamp [ns]."""
    reader.align(4)
    sec, nanosec = _STAMP.unpack_from(reader.data, reader.need(8))
    check_frame(reader.string(), base_frame, what)
    return int(sec) * NS_PER_S + int(nanosec)


def points_from_path_cdr(data: bytes, base_frame: str) -> tuple[int, Array]:
    """(header stamp [ns], the poses' positions (n, 3) [m]) of a serialized nav_msgs/Path in base_frame.

    Raises:
        BridgeError: malformed bytes, a frame (of the path or of a pose) other than base_frame, a
            non-finite position, or fewer than 2 poses.
    """
    reader = _Reader(data, 'path')
    stamp = _header(reader, base_frame, 'path')
    count = reader.u32()
    points = np.empty((count, 3))
    for i in range(count):
        _header(reader, base_frame, 'path pose')
        reader.align(8)
        points[i] = _POSE.unpack_from(data, reader.need(_POSE.size))[:3]
    if count < 2:
        text = f'path has {count} poses, need at least 2'
        raise BridgeError(text)
    if not np.all(np.isfinite(points)):
        text = 'path has non-finite positions'
        raise BridgeError(text)
    return stamp, points


def wrench_from_cdr(data: bytes, base_frame: str, force_max: float = math.inf) -> tuple[int, Array, Array]:
    """(header stamp [ns], force [N], torque [N m]) of a serialized geometry_msgs/WrenchStamped in base_frame.

    Raises:
        BridgeError: malformed bytes, another frame, a non-finite entry or |force| > force_max.
    """
    reader = _Reader(data, 'wrench')
    stamp = _header(reader, base_frame, 'wrench')
    reader.align(8)
    values = _WRENCH.unpack_from(data, reader.need(_WRENCH.size))
    force = finite_values(values[:3], 'wrench force')
    torque = finite_values(values[3:], 'wrench torque')
    if math.hypot(*values[:3]) > force_max:
        text = f'wrench force {force.tolist()} N exceeds {force_max:g} N'
        raise BridgeError(text)
    return stamp, force, torque
