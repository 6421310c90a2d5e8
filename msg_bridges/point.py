"""`tip_setpoint` (geometry_msgs/PointStamped): a tip position [m] in `flop_base`."""

from __future__ import annotations

from geometry_msgs.msg import Point, PointStamped
from std_msgs.msg import Header

from msg_bridges.validation import Array, check_frame, finite_values


def point_from_msg(msg: PointStamped, base_frame: str) -> Array:
    """The point [m], shape (3,).

    Raises:
        BridgeError: another frame or a non-finite entry.
    """
    check_frame(msg.header.frame_id, base_frame, 'setpoint')
    p = msg.point
    return finite_values((p.x, p.y, p.z), 'setpoint')


def point_msg(position: Array, header: Header) -> PointStamped:
    """A new PointStamped of a position [m]."""
    return PointStamped(header=header, point=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])))
