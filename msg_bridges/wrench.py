"""Wrenches (geometry_msgs/WrenchStamped): tip force [N] and torque [N m] in `flop_base`.

Used by `external_wrench` (the load applied to the tip), `applied_wrench`, `wrench_setpoint` and
`estimated_wrench`.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from std_msgs.msg import Header

from msg_bridges.validation import Array, BridgeError, check_frame, finite_values


def wrench_msg(force: Array, torque: Array, header: Header) -> WrenchStamped:
    """A new WrenchStamped of force [N] and torque [N m]."""
    msg = WrenchStamped(header=header, wrench=Wrench(force=Vector3(), torque=Vector3()))
    fill_wrench(msg, force, torque)
    return msg


def fill_wrench(msg: WrenchStamped, force: Array, torque: Array) -> None:
    """Overwrite the wrench of a pre-allocated WrenchStamped."""
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = float(force[0]), float(force[1]), float(force[2])
    t.x, t.y, t.z = float(torque[0]), float(torque[1]), float(torque[2])


def wrench_from_msg(msg: WrenchStamped, base_frame: str, force_max: float = math.inf,
                    torque_max: float = math.inf) -> tuple[Array, Array]:
    """Validated (force [N], torque [N m]) of a wrench in the base frame.

    Raises:
        BridgeError: another frame, a non-finite entry, |force| > force_max or |torque| > torque_max.
    """
    check_frame(msg.header.frame_id, base_frame, 'wrench')
    f, t = msg.wrench.force, msg.wrench.torque
    force = finite_values((f.x, f.y, f.z), 'wrench force')
    torque = finite_values((t.x, t.y, t.z), 'wrench torque')
    if math.hypot(f.x, f.y, f.z) > force_max:
        text = f'wrench force {force.tolist()} N exceeds {force_max:g} N'
        raise BridgeError(text)
    if math.hypot(t.x, t.y, t.z) > torque_max:
        text = f'wrench torque {torque.tolist()} N m exceeds {torque_max:g} N m'
        raise BridgeError(text)
    return force, torque
