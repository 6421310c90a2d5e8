"""`pressure_command` / `applied_pressure` (std_msgs/Float64MultiArray [Pa]) and the lockstep tag.

Layout: `data` = flattened gauge pressures `[m0_p1, m0_p2, m0_p3, m1_p1, ...]` [Pa] (DESIGN.md section 2).
Lockstep tag (README 'Time: real time, sim time, lockstep'): a command that answers the `state` stamped t carries one
`layout.dim` entry whose label is `lockstep:<t in integer ns>`; a command without it is an ordinary
command. The tag rides in the standard layout field, so any Float64MultiArray tool still reads `data`.
`applied_pressure` carries the same tag with the stamp of the control period whose pressures it holds
(in every timing mode), so a reader pairs it with that period's `tip_pose`/`state` by stamp
(`applied_pressure_stamp`).
"""

from __future__ import annotations

import array
from collections.abc import Sequence

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from msg_bridges.validation import Array, BridgeError, finite_values

LOCKSTEP_PREFIX = 'lockstep:'


def pressures_from_msg(msg: Float64MultiArray, n_inputs: int, pressure_max: float) -> Array:
    """Validated pressures [Pa] from a `pressure_command` message.

    Args:
        msg: flattened `[m0_p1, m0_p2, m0_p3, m1_p1, ...]` gauge pressures [Pa].
        n_inputs: expected length, 3 per module.
        pressure_max: upper bound of the allowed range [0, pressure_max] [Pa].

    Returns:
        The pressures as a new array, shape (n_inputs,).

    Raises:
        BridgeError: wrong length, a non-finite entry, or an entry outside [0, pressure_max].
    """
    data = finite_values(msg.data, 'pressure command', n_inputs)
    if min(msg.data) < 0.0 or max(msg.data) > pressure_max:
        text = f'pressure command outside [0, {pressure_max:g}] Pa: {data.tolist()}'
        raise BridgeError(text)
    return data


def pressure_msg(pressures: Sequence[float] | Array, lockstep_ns: int | None = None) -> Float64MultiArray:
    """A new Float64MultiArray of pressures [Pa], tagged as the answer to the state stamped lockstep_ns if given."""
    msg = Float64MultiArray()
    msg.data = array.array('d', [float(p) for p in pressures])
    if lockstep_ns is not None:
        set_lockstep_tag(msg, lockstep_ns)
    return msg


def fill_pressure_msg(msg: Float64MultiArray, pressures: Array, lockstep_ns: int | None = None) -> None:
    """Overwrite `data` of a pre-allocated message with float64 pressures (one buffer copy).

    With lockstep_ns, also rewrite the tag of a message built tagged (pressure_msg(..., lockstep_ns)).
    """
    msg.data = array.array('d', pressures.tobytes())
    if lockstep_ns is not None:
        msg.layout.dim[0].label = lockstep_label(lockstep_ns)


def lockstep_label(t_ns: int) -> str:
    """The label that tags a command as the answer to the state stamped t_ns [ns]."""
    return f'{LOCKSTEP_PREFIX}{int(t_ns)}'


def set_lockstep_tag(msg: Float64MultiArray, t_ns: int) -> None:
    """Tag msg (in place) as the answer to the state stamped t_ns [ns]."""
    msg.layout.dim = [MultiArrayDimension(label=lockstep_label(t_ns), size=len(msg.data), stride=len(msg.data))]


def lockstep_stamp(msg: Float64MultiArray) -> int | None:
    """The state stamp [ns] a command answers, or None for an untagged command.

    Raises:
        BridgeError: a label with the lockstep prefix but no integer after it.
    """
    dims = msg.layout.dim
    if not dims or not dims[0].label.startswith(LOCKSTEP_PREFIX):
        return None
    text = dims[0].label[len(LOCKSTEP_PREFIX):]
    try:
        return int(text)
    except ValueError:
        msg_text = f"lockstep label '{dims[0].label}' does not end in integer nanoseconds"
        raise BridgeError(msg_text) from None


def applied_pressure_stamp(msg: Float64MultiArray) -> int:
    """The stamp [ns] of the control period an `applied_pressure` message belongs to.

    Raises:
        BridgeError: the message carries no tag (it does not come from this suite's driver) or a bad one.
    """
    t_ns = lockstep_stamp(msg)
    if t_ns is None:
        text = 'applied_pressure without a period stamp (layout.dim[0].label "lockstep:<ns>")'
        raise BridgeError(text)
    return t_ns
