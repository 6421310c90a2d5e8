"""Conversions for the pressure command, tip pose and backbone path (DESIGN.md section 4)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Path
from numpy.typing import NDArray
from std_msgs.msg import Float64MultiArray, Header

Array = NDArray[np.float64]


class BridgeError(ValueError):
    """A message does not carry what the contract says it must."""


def pressures_from_msg(msg: Float64MultiArray, n_inputs: int, pressure_max: float) -> Array:
    """Validated pressures [Pa] from a `pressure_command` message.

    Args:
        msg: flattened `[m0_p1, m0_p2, m0_p3, m1_p1, ...]` gauge pressures [Pa].
        n_inputs: expected length, 3 per module.
        pressure_max: upper bound of the allowed range [0, pressure_max] [Pa].

    Returns:
        The pressures, shape (n_inputs,).

    Raises:
        BridgeError: wrong length, a non-finite entry, or an entry outside [0, pressure_max].
    """
    data = np.asarray(msg.data, dtype=float)
    if data.shape != (n_inputs,):
        msg_text = f'pressure command has {data.size} entries, expected {n_inputs}'
        raise BridgeError(msg_text)
    if not np.all(np.isfinite(data)):
        msg_text = f'pressure command has non-finite entries: {data.tolist()}'
        raise BridgeError(msg_text)
    if np.any(data < 0.0) or np.any(data > pressure_max):
        msg_text = f'pressure command outside [0, {pressure_max:g}] Pa: {data.tolist()}'
        raise BridgeError(msg_text)
    return data


def pose_from_tip(position: Array, quaternion: Array, header: Header) -> PoseStamped:
    """PoseStamped of a tip position [m] and quaternion (x, y, z, w)."""
    x, y, z = (float(c) for c in position)
    qx, qy, qz, qw = (float(c) for c in quaternion)
    return PoseStamped(header=header, pose=Pose(position=Point(x=x, y=y, z=z),
                                                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)))


def path_from_points(points: Array, header: Header) -> Path:
    """nav_msgs/Path of backbone points [m], shape (n, 3); orientations are left as identity."""
    poses = [PoseStamped(header=header, pose=Pose(position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))))
             for p in np.asarray(points, dtype=float)]
    return Path(header=header, poses=poses)
