"""`state` (sensor_msgs/JointState): the generalised coordinates q [m or rad] and their rates, by name.

Layout (the suite's contract, README 'The node suite'): `name` = RitzSystem.state_names() (node
positions 'm0_mid_x' ... first, shear and twist entries after them), `position` = q, `velocity` = q_dot,
`effort` zeros of the same length
(an empty effort ends the CDR bytes in alignment padding that rosbags' deserialize_cdr refuses as a
size mismatch, so recorded states would not read back);
header.stamp = the (sim) time of the state, frame_id = the base frame. Readers pick entries by name,
so a node that needs only the node positions works against either kinematic form.
"""

from __future__ import annotations

import array
from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from msg_bridges.validation import Array, BridgeError, finite_values


def joint_state(names: Sequence[str], q: Array, v: Array, header: Header) -> JointState:
    """A new JointState naming every entry of q and v, with zero effort."""
    msg = JointState(header=header, name=list(names))
    fill_joint_state(msg, q, v)
    return msg


def fill_joint_state(msg: JointState, q: Array, v: Array) -> None:
    """Overwrite position and velocity of a pre-allocated JointState with float64 q and v (buffer copies).

    effort becomes zeros of q's length when its length differs (once for a pre-allocated message).
    """
    msg.position = array.array('d', q.tobytes())
    msg.velocity = array.array('d', v.tobytes())
    if len(msg.effort) != len(msg.position):
        msg.effort = array.array('d', bytes(8 * len(msg.position)))


class StateReader:
    """Picks the entries a node needs, by name, out of `state` messages.

    Args:
        names: the entries wanted, in the order the node wants them.

    The index map is built on the first message and rebuilt only when a message's names change.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self._seen: list[str] | None = None
        self._index: Array | None = None

    def _indices(self, msg_names: list[str]) -> Array:
        if self._index is None or msg_names != self._seen:
            where = {name: i for i, name in enumerate(msg_names)}
            missing = [n for n in self.names if n not in where]
            if missing:
                text = f'state lacks entries {missing[:6]}{" ..." if len(missing) > 6 else ""} (has {len(msg_names)})'
                raise BridgeError(text)
            self._seen = list(msg_names)
            self._index = np.array([where[n] for n in self.names], dtype=np.intp)
        return self._index

    def read(self, msg: JointState) -> tuple[Array, Array]:
        """(q, v) of the wanted names; v is zeros when the message carries no velocity.

        Raises:
            BridgeError: a wanted name is missing, position/velocity lengths disagree with name, or NaN/inf.
        """
        n = len(msg.name)
        position = finite_values(msg.position, 'state position', n)
        velocity = finite_values(msg.velocity, 'state velocity', n) if len(msg.velocity) else np.zeros(n)
        index = self._indices(list(msg.name))
        return position[index], velocity[index]
